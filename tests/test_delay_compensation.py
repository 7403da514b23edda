"""Delay compensation (controller parameter delay_compensation) in a Jacobi loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ehss.master import simulate_ssp
from ehss.results import loop_metrics

STOP = 4.0


@pytest.fixture(scope="module")
def packages(fmu_dir: Path) -> Path:
    from ehss.packages import build_packages

    build_packages(fmu_dir)
    return fmu_dir


def run(packages: Path, loop: str, order: str, compensate: int | None) -> dict[str, float]:
    overrides = {} if compensate is None else {"ctrl": {"delay_compensation": compensate}}
    result = simulate_ssp(
        packages / f"{loop}_slow.ssp", stop=STOP, order=order, overrides=overrides, quiet=True
    )
    assert result.complete and np.all(np.isfinite(result.values))
    metrics = loop_metrics(result)
    assert metrics is not None
    return metrics


def test_off_by_default(packages: Path) -> None:
    assert run(packages, "pid", "jacobi", None) == run(packages, "pid", "jacobi", 0)


def test_compensation_brings_the_arc_jacobi_error_back_to_its_gauss_seidel_level(
    packages: Path,
) -> None:
    gs = run(packages, "arc", "gs", None)
    jacobi = run(packages, "arc", "jacobi", None)
    compensated = run(packages, "arc", "jacobi", 1)
    assert jacobi["max_deg"] > 1.2 * gs["max_deg"]  # the delay costs the ARC
    # the start (the stick-slip through the Stribeck region, t = 0.16 s) is 12 % above Gauss-Seidel;
    # the reversals after it come out below it (docs/hosts.md)
    assert abs(compensated["max_deg"] / gs["max_deg"] - 1.0) < 0.15
    assert abs(compensated["mean_deg"] / gs["mean_deg"] - 1.0) < 0.25
    # the model-based prediction also removes the delay's chattering (20x without it)
    assert jacobi["chattering_v"] > 10.0 * gs["chattering_v"]
    assert compensated["chattering_v"] < 2.0 * gs["chattering_v"]


def test_compensation_removes_the_rbf_smc_jacobi_chattering(packages: Path) -> None:
    gs = run(packages, "rbf_smc", "gs", None)
    jacobi = run(packages, "rbf_smc", "jacobi", None)
    compensated = run(packages, "rbf_smc", "jacobi", 1)
    # its high-gain switching law has no margin for the delay: volts of chattering without
    assert jacobi["chattering_v"] > 10.0 * gs["chattering_v"]
    # predicted with its observers (run for the prediction alone): 1.10x here (0-4 s), 1.3-1.9x
    # over 10 s on both plants (docs/hosts.md)
    assert compensated["chattering_v"] < 2.0 * gs["chattering_v"]
    for name in ("max_deg", "mean_deg", "std_deg"):
        assert abs(compensated[name] / gs[name] - 1.0) < 0.05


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


@pytest.mark.parametrize("loop", ["eso_bc", "pid"])
def test_controllers_without_a_predictor_are_left_uncompensated(packages: Path, loop: str) -> None:
    assert run(packages, loop, "jacobi", 1) == run(packages, loop, "jacobi", 0)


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


def test_the_arc_look_ahead_copy_steps_like_a_deep_copy_and_leaves_the_core_alone() -> None:
    import copy

    from controller_fmu.arc import ArcController
    from controller_fmu.trajectories import SLOW

    h = 1e-3
    core, twin = ArcController(**SLOW), ArcController(**SLOW)
    for k in range(300):
        t = k * h
        theta, p_L = 0.01 * (1.0 - np.cos(3.0 * t)), 2e5 * np.sin(5.0 * t)
        assert core.step(t, theta, p_L) == twin.step(t, theta, p_L)
        ahead = core.copy_for_prediction().step(t + h, theta, p_L)
        assert ahead == copy.deepcopy(twin).step(t + h, theta, p_L)
    assert core.diagnostics() == twin.diagnostics()
