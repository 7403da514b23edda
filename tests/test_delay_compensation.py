"""Delay compensation (controller parameter delay_compensation) in a Jacobi loop whose readback
u_applied is not connected (with it connected, the controllers find the delay themselves:
tests/test_readback.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller_fmu.arc_parameters import PLAIN_VELOCITY_FORM, PRINTED_SURFACE
from ehss.cosim.master import simulate_ssp
from ehss.studies.results import loop_metrics

STOP = 4.0


READBACK = """
[[connections]]
from = "plant.u_applied"
to = "ctrl.u_applied"
"""


@pytest.fixture(scope="module")
def packages(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The SSP packages without the readback connection."""
    from ehss.components.packages import TABLE, build_packages

    out = tmp_path_factory.mktemp("unwired")
    text = TABLE.read_text()
    assert READBACK in text
    table = out / "packages.toml"
    table.write_text(text.replace(READBACK, ""))
    build_packages(fmu_dir, out, table)
    return out


# The ARC with the plain differentiator (27) (diff_known_input = 0, the plain estimator) on the
# printed surface (lambda 1000, k 150, phi = eta1/eta2): the configuration docs/hosts.md measured
# for Jacobi hosts that want the compensated loop at its Gauss-Seidel figures. The default's
# sharper estimator loses more to the predictor's errors.
# On the datasheet g2 (gain_memory = 0), as measured there.
PLAIN_ARC = {"arc": PLAIN_VELOCITY_FORM | PRINTED_SURFACE | {"gain_memory": 0.0}}


def run(
    packages: Path, loop: str, order: str, compensate: int | None, ctrl: dict | None = None
) -> dict[str, float]:
    settings = dict(ctrl or {})
    if compensate is not None:
        settings["delay_compensation"] = compensate
    overrides = {"ctrl": settings} if settings else {}
    result = simulate_ssp(
        packages / f"{loop}_slow.ssp", stop=STOP, order=order, overrides=overrides, quiet=True
    )
    assert result.complete and np.all(np.isfinite(result.values))
    metrics = loop_metrics(result)
    assert metrics is not None
    return metrics


def test_off_by_default(packages: Path) -> None:
    assert run(packages, "pid", "jacobi", None) == run(packages, "pid", "jacobi", 0)


@pytest.mark.parametrize("loop", ["arc", "rbf_smc", "eso_bc", "pid"])
def test_the_learned_predictor_brings_every_jacobi_loop_back_to_its_gauss_seidel_errors(
    packages: Path, loop: str
) -> None:
    ctrl = PLAIN_ARC.get(loop)
    gs = run(packages, loop, "gs", None, ctrl)
    jacobi = run(packages, loop, "jacobi", None, ctrl)
    compensated = run(packages, loop, "jacobi", 1, ctrl)
    # measured over these 4 s: within 4 % (ESO-BC M_e; the others within 1 %) but the plain ARC's
    # M_e, +12 %: the first break-away from stiction (t = 0.16 s), as with its own model (2)
    for name in ("max_deg", "mean_deg", "std_deg"):
        tolerance = 0.15 if (loop, name) == ("arc", "max_deg") else 0.10
        assert abs(compensated[name] / gs[name] - 1.0) < tolerance, name
    # less chattering than with the delay; 1.3-2.1 times Gauss-Seidel's (docs/hosts.md)
    assert compensated["chattering_v"] < jacobi["chattering_v"]
    assert compensated["chattering_v"] < 2.5 * gs["chattering_v"]


def test_the_default_arc_keeps_most_of_its_gain_through_the_learned_predictor(
    packages: Path,
) -> None:
    """The default ARC ((27) with its known input) in a Jacobi loop: without compensation its
    faster loop has no margin for the delay (degrees, volts); with delay_compensation = 1 it is
    within a factor 2 of its Gauss-Seidel mean error and below the plain-estimator ARC,
    compensated or not."""
    gs = run(packages, "arc", "gs", None)
    jacobi = run(packages, "arc", "jacobi", None)
    compensated = run(packages, "arc", "jacobi", 1)
    plain = run(packages, "arc", "jacobi", 1, PLAIN_ARC["arc"])
    assert jacobi["max_deg"] > 20.0 * gs["max_deg"] and jacobi["chattering_v"] > 1.0
    for name in ("max_deg", "mean_deg", "std_deg"):
        assert compensated[name] < plain[name], name
    # the mean; M_e and the spread are set by the break-aways from stiction (the start, the
    # reversals), which in Jacobi order are a draw over plants within 1 % of Table 1
    # (docs/deviations.md, "The ARC in Jacobi hosts"): 2.4x and 2.0x Gauss-Seidel's here
    assert compensated["mean_deg"] < 2.0 * gs["mean_deg"]
    assert compensated["chattering_v"] < 0.05 * jacobi["chattering_v"]


def test_the_arc_model_prediction_removes_the_delay_chattering(packages: Path) -> None:
    """delay_compensation = 2 with the plain estimator (with the default one it locks into the
    stick-slip cycle on this true-friction plant: docs/hosts.md)."""
    ctrl = PLAIN_ARC["arc"]
    gs = run(packages, "arc", "gs", None, ctrl)
    jacobi = run(packages, "arc", "jacobi", None, ctrl)
    compensated = run(packages, "arc", "jacobi", 2, ctrl)
    assert jacobi["max_deg"] > 1.2 * gs["max_deg"]  # the delay costs the ARC
    # the start (the first break-away from stiction) is above Gauss-Seidel (docs/hosts.md): 17 %
    # with the delay margin kept (kappa2 x c, c = 1.15; 15 % at c = 1.2 with kappa2 as Table 2's)
    assert abs(compensated["max_deg"] / gs["max_deg"] - 1.0) < 0.2
    assert abs(compensated["mean_deg"] / gs["mean_deg"] - 1.0) < 0.25
    assert jacobi["chattering_v"] > 10.0 * gs["chattering_v"]
    assert compensated["chattering_v"] < 2.0 * gs["chattering_v"]  # 1.05x


def test_the_rbf_smc_model_prediction_removes_the_delay_chattering(packages: Path) -> None:
    gs = run(packages, "rbf_smc", "gs", None)
    jacobi = run(packages, "rbf_smc", "jacobi", None)
    compensated = run(packages, "rbf_smc", "jacobi", 2)
    # its high-gain switching law has no margin for the delay: volts of chattering without
    assert jacobi["chattering_v"] > 10.0 * gs["chattering_v"]
    # predicted with its observers (run for the prediction alone): 1.10x here (0-4 s), 1.3-1.9x
    # over 10 s on both plants (docs/hosts.md)
    assert compensated["chattering_v"] < 2.0 * gs["chattering_v"]
    for name in ("max_deg", "mean_deg", "std_deg"):
        assert abs(compensated[name] / gs[name] - 1.0) < 0.05


@pytest.mark.parametrize("loop", ["eso_bc", "pid"])
def test_model_prediction_is_refused_for_a_controller_without_a_model(
    packages: Path, loop: str
) -> None:
    with pytest.raises(Exception, match="delay_predictor = 2 are for the ARC and the RBF-SMC"):
        run(packages, loop, "jacobi", 2)


def test_the_rbf_smc_law_does_not_read_the_observers_it_runs_for_prediction() -> None:
    from controller_fmu.arc import RbfSmcController
    from controller_fmu.trajectories import SLOW

    h = 1e-3
    core, twin = RbfSmcController(**SLOW), RbfSmcController(**SLOW)
    core.enable_prediction()
    with pytest.raises(RuntimeError, match="enable_prediction"):
        twin.predict_measurements(h, 0.0)
    for k in range(300):
        t = k * h
        theta, p_L = 0.01 * (1.0 - np.cos(3.0 * t)), 2e5 * np.sin(5.0 * t)
        assert core.step(t, theta, p_L) == twin.step(t, theta, p_L)
    assert core.diagnostics() == twin.diagnostics()
    assert core.dob1.d_hat != 0.0 and core.dob2.d_hat != 0.0  # they did run
    assert twin.dob1.d_hat == 0.0 and twin.dob2.d_hat == 0.0


def test_the_arc_prediction_is_closer_to_the_next_sample_than_the_held_one() -> None:
    from controller_fmu.arc import ArcController
    from controller_fmu.trajectories import SLOW
    from plant_fmu.model import EhssPlant

    h = 1e-3
    plant, core = EhssPlant(), ArcController(**SLOW)
    held, predicted = [], []
    for k in range(2000):
        t = k * h
        theta, p_L = plant.measurement(t)
        u = core.step(t, theta, p_L)
        theta_ahead, p_ahead = core.predict_measurements(h, u)
        plant.step(t, h, u)
        theta_next, p_next = plant.measurement(t + h)
        if k >= 100:  # after the differentiators' start-up
            held.append((abs(theta - theta_next), abs(p_L - p_next)))
            predicted.append((abs(theta_ahead - theta_next), abs(p_ahead - p_next)))
    held_err, predicted_err = np.median(held, axis=0), np.median(predicted, axis=0)
    assert predicted_err[0] < 0.02 * held_err[0]  # theta: measured 80 times closer
    # p_L: only slightly closer (its sample-to-sample change is mostly the hydraulic mode,
    # which the controller's model does not resolve; measured 0.86 of the held error)
    assert predicted_err[1] < held_err[1]


def test_the_arc_look_ahead_steps_like_a_deep_copy_and_leaves_the_core_alone() -> None:
    import copy

    from controller_fmu.arc import ArcController
    from controller_fmu.trajectories import SLOW

    h = 1e-3
    core, twin = ArcController(**SLOW), ArcController(**SLOW)
    for k in range(300):
        t = k * h
        theta, p_L = 0.01 * (1.0 - np.cos(3.0 * t)), 2e5 * np.sin(5.0 * t)
        assert core.step(t, theta, p_L) == twin.step(t, theta, p_L)
        ahead = core.step_ahead(t + h, theta, p_L)
        assert ahead == copy.deepcopy(twin).step(t + h, theta, p_L)
    assert core.diagnostics() == twin.diagnostics()


def _linear_loop(n: int, h: float = 1e-3) -> list[tuple[float, float, float, float]]:
    """Samples (theta, p_L, u over [t, t+h], u over [t-h, t]) of a system whose next increments
    are exactly linear in the predictor's regressor: a damped oil spring driven by u."""
    rng = np.random.default_rng(3)
    theta, dtheta, p = 0.0, 0.0, 0.0
    u_before = 0.0
    rows = []
    for _ in range(n):
        u = 5.0 * np.sin(0.01 * len(rows)) + 0.5 * rng.standard_normal()
        rows.append((theta, p, u, u_before))
        dtheta_next = 0.9 * dtheta + 2e-10 * p + 1e-5 * u_before
        p = 0.95 * p + 1e4 * u - 1e6 * dtheta + 50.0
        theta, dtheta, u_before = theta + dtheta_next, dtheta_next, u
    return rows


def test_the_learned_predictor_converges_to_the_exact_model_of_a_linear_system() -> None:
    from controller_fmu.delay import ArxPredictor

    rows = _linear_loop(3000)
    arx = ArxPredictor(0.999)
    errors = []
    for k in range(len(rows) - 1):
        theta, p, u_held, u_before = rows[k]
        theta_ahead, p_ahead = arx.predict(theta, p, u_held, u_before, 1e-3)
        errors.append((abs(theta_ahead - rows[k + 1][0]), abs(p_ahead - rows[k + 1][1])))
    errors = np.array(errors)
    step = np.abs(np.diff(np.array(rows)[:, :2], axis=0)).mean(axis=0)  # the held prediction's
    early, late = errors[100:300].max(axis=0), errors[1000:].max(axis=0)
    assert np.all(late < 0.01 * step)  # measured 8e-5 (theta) and 5e-3 (p_L) of a step's change
    assert np.all(late < 0.2 * early)  # and still improving


def test_the_learned_predictor_stays_bounded_without_excitation_and_restarts_on_a_new_step() -> (
    None
):
    from controller_fmu.delay import ArxPredictor

    arx = ArxPredictor(0.998)
    for _ in range(60):
        arx.predict(0.1, 1e5, 1.0, 1.0, 1e-3)
    for _ in range(200_000):  # a load at rest: forgetting alone would grow P by 0.998^-200000
        arx._learn(arx.phi, 0.0, 0.0)
    assert np.trace(arx.covariance) <= ArxPredictor.P0 * ArxPredictor.N_REGRESSORS * (1 + 1e-12)
    theta_ahead, p_ahead = arx.predict(0.1, 1e5, 1.0, 1.0, 1e-3)
    assert abs(theta_ahead - 0.1) < 1e-9 and abs(p_ahead - 1e5) < 1e-3
    arx.predict(0.1, 1e5, 1.0, 1.0, 1e-3 * (1.0 + 1e-12))  # the last bit of a snapped step
    assert arx.learned > 0
    arx.predict(0.1, 1e5, 1.0, 1.0, 2e-3)  # a new step size: learned again from nothing
    assert arx.learned == 0


def _rest_then_motion(n_rest: int, n: int) -> list[tuple[float, float, float, float]]:
    """As ``_linear_loop``, but held at rest (theta fixed: stiction) for the first n_rest
    samples, its pressure driven by u all along."""
    rng = np.random.default_rng(4)
    theta, dtheta, p, u_before = 0.0, 0.0, 0.0, 0.0
    rows = []
    for k in range(n):
        u = 5.0 * np.sin(0.01 * k) + 0.5 * rng.standard_normal()
        rows.append((theta, p, u, u_before))
        dtheta = 0.0 if k < n_rest else 0.9 * dtheta + 2e-10 * p + 1e-5 * u_before
        p = 0.95 * p + 1e4 * u - 1e6 * dtheta + 50.0
        theta, u_before = theta + dtheta, u
    return rows


def test_the_learned_predictor_extrapolates_where_its_weights_are_unknown() -> None:
    """A load at rest, then its first break-away: the weights learned at rest say nothing about
    theta (its increments were all 0), so the prediction there is the fallback, theta at its
    last increment; once the motion has been seen the learned model predicts (ArxPredictor)."""
    from controller_fmu.delay import ArxPredictor

    h = 1e-3
    rows = _rest_then_motion(300, 1500)
    arx = ArxPredictor(0.999)
    predictions = []
    for k in range(len(rows) - 1):
        theta, p, u_held, u_before = rows[k]
        predictions.append(arx.predict(theta, p, u_held, u_before, h)[0])
        if k == 299:  # at rest: the pressure part is learned, theta's is not
            assert arx.learned > 250
            assert predictions[-1] == theta
        if k == 301:  # the first increment seen: extrapolated, not the weights' guess
            assert arx.phi @ arx.covariance @ arx.phi > ArxPredictor.CONFIDENCE
            assert predictions[-1] == 2.0 * theta - rows[300][0]
    errors = np.abs(np.array(predictions) - np.array(rows)[1:, 0])
    step = np.abs(np.diff(np.array(rows)[300:, 0])).mean()
    assert arx.phi @ arx.covariance @ arx.phi < ArxPredictor.CONFIDENCE  # learned along theta
    assert errors[-200:].max() < 0.01 * step
