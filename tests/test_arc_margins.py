"""The default ARC's stability margins on short horizons (docs/deviations.md, "The ARC's stability
margins"; the 10 s and 20 s figures: scripts/arc_margins.py): the sampled loop's plant-gain range,
a plant of twice the bulk modulus, one sample of loop delay with the learned predictor, and
theta and p_L noise together. Each check is also run on the previous gains (lambda = 1000,
phi = eta1 / eta2, L_theta = 6e7, the datasheet g2 without the plant-gain estimate), which fail
it, so that it can fail."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from controller_fmu.arc import ArcController
from controller_fmu.levant import levant_gains
from controller_fmu.readback import ReadbackLoop
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import Compensated, run_closed_loop
from ehss.studies.metrics import tracking_metrics
from plant_fmu.model import EhssPlant

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import arc_adaptation  # noqa: E402
import arc_margins  # noqa: E402
import arc_noise_paths  # noqa: E402
from arc_margins import effective_reaching_gain, sampled_gain_range  # noqa: E402

PREVIOUS = {"lam": 1000.0, "phi": 4.0, "gain_memory": 0.0} | {
    f"zeta{i + 1}": g for i, g in enumerate(levant_gains(3, 6e7))
}
CHATTER_LIMIT_V = 0.02
STOP = 2.0
DELAY_STOP = 3.0  # past the start, whose chattering in Jacobi order is above the run's mean


def run(
    gains: dict,
    plant: dict,
    order: str = "gs",
    c_f: float = 0.0,
    stop: float = STOP,
    after: float = 0.0,
) -> dict[str, float]:
    """The slow trajectory's figures over [after, stop]."""
    core = ArcController(**(SCENARIOS["slow"] | gains))
    controller = Compensated(core, "arx") if order == "jacobi" else core
    record = run_closed_loop(EhssPlant(c_f=c_f, **plant), controller, stop, order=order)
    window = record["time"] >= after
    e1 = record["theta_true"] - record["theta_ref"]
    return tracking_metrics(e1[window], record["u"][window])


def test_the_sampled_loop_holds_twice_the_plant_gain_where_the_previous_gains_did_not() -> None:
    """The exact-state sampled loop (scripts/arc_margins.py, ``sampled_gain_range``): the default
    is stable up to beyond 2.1 times g2_hat (the plant's k_t and V_t put it at 1.03 times the
    datasheet g2 the core assumes), the previous gains only to 1.22; the range narrows as the
    direct x3 gain (lambda + k + eta2 + eta1/phi) T grows, and one sample of delay leaves none
    at g = 1 to either."""
    new, old = ArcController().params, ArcController(**PREVIOUS).params
    ranges = {}
    for name, p in (("new", new), ("old", old)):
        ranges[name] = sampled_gain_range(p["lam"], p["k"], effective_reaching_gain(p))
    assert ranges["new"][1] > 2.1 and ranges["new"][0] < 0.5
    assert 1.1 < ranges["old"][1] < 1.3
    assert sampled_gain_range(new["lam"], new["k"], effective_reaching_gain(new), 1) is None
    assert sampled_gain_range(1200.0, 150.0, 500.0)[1] < ranges["old"][1]
    assert sampled_gain_range(2000.0, 150.0, 500.0) is None


GAIN_STOP = 10.0  # s: the gain criterion's horizon (the start on beta_e x 2 chatters more)


def test_twice_the_bulk_modulus_does_not_make_the_default_chatter() -> None:
    """beta_e x 2 (4 beta_e / V_t, the plant-gain path that chatters first), over the gain
    criterion's 10 s: the default stays within the chattering limit and tracks (measured
    0.017 V, 0.060 deg; 0.023 V over the first 2 s); the previous gains chatter."""
    plant = {"beta_e": 1.4e9}
    new, old = run({}, plant, stop=GAIN_STOP), run(PREVIOUS, plant, stop=GAIN_STOP)
    assert new["chattering_v"] <= CHATTER_LIMIT_V
    assert new["max_deg"] <= 0.09
    assert old["chattering_v"] > CHATTER_LIMIT_V


# Jacobi / Gauss-Seidel M_e with the learned predictor and the delay margin, over 0-3 s with the
# start: the criterion's 1.5 (over 77 plants within 2 % of Table 1, the nominal one among them,
# 0.80-1.42 on c_f = 0 and 1.01-1.07 on c_f = 100; without the margin the slow true-friction
# start's first break-aways from stiction put 36 of the 77 above 1.5, up to 2.90:
# docs/deviations.md, "The ARC in Jacobi hosts")
DELAY_RATIO = 1.5


@pytest.mark.parametrize("c_f", [0.0, 100.0])
def test_one_sample_of_delay_with_the_learned_predictor_keeps_the_gauss_seidel_error(
    c_f: float,
) -> None:
    """Jacobi order with delay_compensation = 1: M_e within 1.5 times the Gauss-Seidel figure
    and no chattering, the start from rest included."""
    gs = run({}, {}, "gs", c_f, DELAY_STOP)
    jacobi = run({}, {}, "jacobi", c_f, DELAY_STOP)
    assert jacobi["max_deg"] <= DELAY_RATIO * gs["max_deg"]
    assert jacobi["chattering_v"] <= CHATTER_LIMIT_V


def test_without_the_delay_margin_the_slow_true_friction_start_loses_the_criterion(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Five plants within 2 % of Table 1's k_t (k_t x 0.98, 0.99, 1, 1.01, 1.02), slow c_f = 0:
    with the delay margin every one holds the 1.5 times Gauss-Seidel's M_e; with the law's
    nominal g2 as Table 2 gives it at one step of loop delay, the first break-aways from
    stiction take some of them beyond it (measured: 2 of the 5, at 2.04 and 1.96; of the 77
    near-nominal plants of ``scripts/arc_margins.py --only draws``, with the margin set to 1,
    36). Which plants fail is a draw of the start; that some do is the margin's reason."""
    k_t = arc_margins._PLANT_DEFAULTS["k_t"]
    plants = [{"k_t": k_t * f} for f in (0.98, 0.99, 1.0, 1.01, 1.02)]
    gs = [run({}, plant, "gs", 0.0, DELAY_STOP)["max_deg"] for plant in plants]

    def ratios() -> list[float]:
        jacobi = [run({}, plant, "jacobi", 0.0, DELAY_STOP)["max_deg"] for plant in plants]
        return [j / g for j, g in zip(jacobi, gs, strict=True)]

    assert max(ratios()) <= DELAY_RATIO
    monkeypatch.setattr(ArcController, "DELAY_GAIN_MARGIN", 1.0)
    assert max(ratios()) > DELAY_RATIO


def test_the_start_on_thirty_percent_more_friction_holds_through_the_readback() -> None:
    """The margins sweep's slow Jacobi cell friction (B, tau_c0, tau_s0) x 1.3 over its start
    (its maximum falls in 0-0.5 s: the first break-aways from stiction), in the FMUs' loop: the
    delay found from the readback, then the learned predictor and the delay margin. Within
    twice the nominal Gauss-Seidel 0.0396 deg, and no chattering over 0-3 s (the start alone
    is above the run's mean: 0.049 V over 0-0.5 s). With the gain estimate learning the margin
    away (its regressor on the law's c-times g2) and kappa2 as Table 2's it reached 0.184 deg."""
    core = ArcController(**SCENARIOS["slow"])
    plant = EhssPlant(c_f=0.0, **arc_margins.plant_variant("friction", 1.3))
    loop = ReadbackLoop(core, "arx")
    record = run_closed_loop(plant, loop, DELAY_STOP, order="jacobi", readback=True)
    m = tracking_metrics(record["theta_true"] - record["theta_ref"], record["u"])
    assert loop.delay == 1
    assert m["max_deg"] <= 2.0 * 0.0396
    assert m["chattering_v"] <= CHATTER_LIMIT_V


@pytest.mark.parametrize("c_f", [0.0, 100.0])
def test_theta_and_pressure_noise_stay_within_the_noise_limits(c_f: float) -> None:
    """theta noise 1e-6 rad and p_L noise 1e4 Pa together (the error on the true theta): M_e
    within 1.25 times the noise-free figure and a chattering index of at most 0.03 V; the
    previous gains carry more than 0.03 V of that noise into u."""
    noise = {"theta_noise": 1e-6, "p_L_noise": 1e4}
    clean, noisy = run({}, {}, c_f=c_f), run({}, noise, c_f=c_f)
    assert noisy["max_deg"] <= 1.25 * clean["max_deg"]
    assert noisy["chattering_v"] <= 0.03
    assert run(PREVIOUS, noise, c_f=c_f)["chattering_v"] > 0.03


def test_the_fast_trajectory_carries_more_noise_into_u_until_l_theta_bounds_its_residual() -> None:
    """Open loop (scripts/arc_noise_paths.py; docs/deviations.md, "The ARC under sensor noise"):
    at L_theta = 4e7 with 10 sub-steps the fast trajectory's command carries about 1.6 times the
    slow one's theta and p_L noise (its d1 residual outruns L, and (27) leaves its exact regime);
    at L_theta = 8e7 with 20 sub-steps both carry the same, and at the default 1e8 with 20."""
    noise = (1e-6, 1e4)
    lower = {f"zeta{i + 1}": g for i, g in enumerate(levant_gains(3, 4e7))}
    lower["diff_substeps"] = 10
    higher = {f"zeta{i + 1}": g for i, g in enumerate(levant_gains(3, 8e7))}
    higher["diff_substeps"] = 20
    ratio = {}
    for name, gains in (("lower", lower), ("higher", higher), ("default", {})):
        u = {
            s: arc_noise_paths.noise_paths(s, 0.0, gains, 1.0, noise)["u"] for s in ("slow", "fast")
        }
        ratio[name] = u["fast"] / u["slow"]
    assert ratio["lower"] > 1.3  # measured 1.59
    assert ratio["higher"] < 1.2  # measured 1.08
    assert ratio["default"] < 1.2


def test_the_study_scripts_run_on_a_tiny_horizon(capsys, tmp_path: Path) -> None:
    """scripts/arc_margins.py and scripts/arc_adaptation.py end to end on 0.05 s."""
    arc_margins.main(["--only", "analysis", "nominal", "--stop-nominal", "0.05", "--jobs", "1"])
    arc_margins.main(["--only", "draws", "--readback", "--stop", "0.05", "--jobs", "1"])
    gain = ["--only", "gain", "--readback", "--factors", "2", "--stop", "0.05", "--jobs", "1"]
    arc_margins.main(gain)
    png = tmp_path / "g2.png"
    arc_adaptation.main(["--stop", "0.05", "--factors", "2", "--jobs", "1", "--png", str(png)])
    out = capsys.readouterr().out
    assert "stable plant-gain factors" in out and "slow c_f=100" in out
    assert "Jacobi through the readback / Gauss-Seidel M_e on 17 plants k_t" in out
    assert "Jacobi through the readback, as the FMUs run them" in out
    assert "k_t x2, estimate, gamma_g2 0.1 (default)" in out and png.stat().st_size > 0
    arc_noise_paths.main(["--stop", "0.05"])
    assert "d1_rate" in capsys.readouterr().out
