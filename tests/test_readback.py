"""The valve readback u_applied: the plant's output, the delay each controller finds from it, and
the loop it then runs, in both orders (controller_fmu/readback.py, docs/hosts.md)."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from controller_fmu.arc import ArcController, RbfSmcController
from controller_fmu.delay import OneStepAhead
from controller_fmu.eso_bc import EsoBcController
from controller_fmu.pid import PidController
from controller_fmu.readback import DelayDetector, ReadbackLoop
from controller_fmu.trajectories import SLOW
from ehss.components.monolithic import run_closed_loop
from ehss.cosim.master import simulate_ssp
from ehss.studies.results import loop_metrics
from plant_fmu.model import EhssPlant

H = 1e-3


def _commands(n: int, seed: int = 1) -> list[float]:
    """A controller's outputs: a sine with noise, beyond +-8 V at its peaks."""
    rng = np.random.default_rng(seed)
    return [float(9.0 * np.sin(0.05 * k) + 0.1 * rng.standard_normal()) for k in range(n)]


def _detect(outputs: list[float], delay: int | None, limit: float = np.inf) -> list[int | None]:
    """Feed a detector the readback of a loop with that delay (None: unconnected, stays 0):
    the command held over the last step, clipped at the plant's ``limit``."""
    detector = DelayDetector()
    history = [0.0, 0.0, *outputs]  # two initial outputs of 0 V
    found = []
    for k in range(len(outputs)):
        y_prev, y_before = history[k + 1], history[k]
        if delay is None:
            r = 0.0
        else:
            held = y_prev if delay == 0 else y_before
            r = float(np.clip(held, -limit, limit))
        found.append(detector.update(r, y_prev, y_before))
    return found


@pytest.mark.parametrize("delay", [0, 1])
def test_the_detector_finds_the_delay_of_each_order(delay: int) -> None:
    found = _detect(_commands(400), delay)
    assert found[-1] == delay
    assert set(found[DelayDetector.CONFIRM + 1 :]) == {delay}  # from the first steps on


def test_an_unconnected_readback_leaves_the_delay_unknown() -> None:
    outputs = _commands(400)
    assert set(_detect(outputs, None)) == {None}
    # outputs of exactly 0 V at the start (a controller at rest) match a readback of 0 V
    assert set(_detect([0.0] * 5 + outputs, None)) == {None}


@pytest.mark.parametrize("delay", [0, 1])
def test_a_plant_limit_below_the_controllers_does_not_confuse_the_detector(delay: int) -> None:
    found = _detect(_commands(400), delay, limit=8.0)
    assert set(found[DelayDetector.CONFIRM + 1 :]) == {delay}


@pytest.mark.parametrize("delay", [0, 1])
def test_equal_consecutive_commands_keep_the_last_decision(delay: int) -> None:
    outputs = _commands(100) + [10.0] * 50 + _commands(100, seed=2)
    assert set(_detect(outputs, delay)[DelayDetector.CONFIRM + 1 :]) == {delay}


def test_the_detector_takes_a_readback_within_its_tolerance() -> None:
    detector = DelayDetector()
    y = _commands(50)
    found = [detector.update(y[k - 1] * (1 + 1e-12), y[k - 1], y[k - 2]) for k in range(2, 50)]
    assert found[-1] == 0
    assert detector.update(y[48] * (1 + 1e-6), y[48], y[47]) == 0  # outside: one vote, kept


def test_the_plant_outputs_the_saturated_command_it_held() -> None:
    plant = EhssPlant(u_max=5.0)
    assert plant.u_applied == 0.0  # before the first step
    plant.step(0.0, H, 7.0)
    assert plant.u_applied == 5.0
    plant.step(H, H, -2.5)
    assert plant.u_applied == -2.5


CORES = {
    "arc": ArcController,
    "rbf_smc": RbfSmcController,
    "eso_bc": EsoBcController,
    "pid": PidController,
}
PREDICTORS = {"arc": "arx", "rbf_smc": "model", "eso_bc": "arx", "pid": "arx"}  # the defaults


@pytest.mark.parametrize("controller", ["arc", "eso_bc", "pid"])
def test_in_gauss_seidel_order_the_readback_loop_is_the_bare_core_bit_for_bit(
    controller: str,
) -> None:
    core = CORES[controller](**SLOW)
    loop = ReadbackLoop(copy.deepcopy(core), PREDICTORS[controller])
    bare = run_closed_loop(EhssPlant(), core, 0.3, H)
    read = run_closed_loop(EhssPlant(), loop, 0.3, H, readback=True)
    assert loop.delay == 0
    assert np.array_equal(bare["u"], read["u"])


@pytest.mark.parametrize("fallback", [None, "arx"])
def test_unconnected_the_loop_runs_as_its_fallback(fallback: str | None) -> None:
    """u_applied stays at its start value: delay unknown, and the run is that of
    delay_compensation (0: the bare core; 1: OneStepAhead with the learned predictor)."""
    loop = ReadbackLoop(EsoBcController(**SLOW), "arx", fallback)
    core = EsoBcController(**SLOW)
    expected = core if fallback is None else OneStepAhead(core, fallback)
    plant, twin = EhssPlant(), EhssPlant()
    u_held = 0.0
    for k in range(300):
        t = k * H
        u = loop.step(t, *plant.measurement(t), 0.0, H)
        if fallback is None:
            v = expected.step(t, *twin.measurement(t))
        else:
            v = expected.step(t, *twin.measurement(t), H)
        assert u == v
        plant.step(t, H, u_held)  # Jacobi
        twin.step(t, H, u_held)
        u_held = u
    assert loop.delay is None


def _ssp_run(packages: Path, loop: str, order: str, stop: float) -> dict[str, float]:
    result = simulate_ssp(packages / f"{loop}.ssp", order=order, stop=stop, quiet=True)
    assert result.complete and np.all(np.isfinite(result.values))
    metrics = loop_metrics(result)
    assert metrics is not None
    return metrics


@pytest.fixture(scope="module")
def packages(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from ehss.components.packages import build_packages

    out = tmp_path_factory.mktemp("readback_ssp")
    build_packages(fmu_dir, out)
    return out


def test_every_package_connects_the_readback(packages: Path) -> None:
    from ehss.cosim.ssp import open_ssp

    ssps = sorted(packages.glob("*.ssp"))
    assert len(ssps) == 8
    for path in ssps:
        with open_ssp(path) as system:
            wired = {(c.start_element, c.start_connector, c.end_element, c.end_connector)
                     for c in system.connections}  # fmt: skip
        assert ("plant", "u_applied", "ctrl", "u_applied") in wired, path.name


# Jacobi / Gauss-Seidel with the defaults over these 2 s, slow trajectory, c_f = 0: bounds on the
# ratios of M_e and of the chattering index (measured: PID 1.00 and 1.6, ESO-BC 1.03 and 1.4,
# RBF-SMC 0.995 and 1.07, ARC 1.05; 10 s on both plants in docs/hosts.md). The ARC's is its
# criterion, 1.5 (2.04 with a fixed warm-up of the learned predictor in place of its confidence
# test: the start). Without the readback the ARC's Jacobi loop is 97 times its Gauss-Seidel M_e
# and the RBF-SMC chatters 38 times more.
BOUNDS = {"pid": (1.05, 2.0), "eso_bc": (1.1, 2.0), "rbf_smc": (1.05, 1.5), "arc": (1.5, 4.0)}


@pytest.mark.parametrize("controller", sorted(BOUNDS))
def test_with_no_setting_every_loop_keeps_its_gauss_seidel_figures_in_jacobi_order(
    packages: Path, controller: str
) -> None:
    gs = _ssp_run(packages, f"{controller}_slow", "gs", 2.0)
    jacobi = _ssp_run(packages, f"{controller}_slow", "jacobi", 2.0)
    m_e, chattering = BOUNDS[controller]
    assert jacobi["max_deg"] < m_e * gs["max_deg"]
    assert jacobi["chattering_v"] < chattering * gs["chattering_v"]


def test_the_arc_meets_its_delay_criterion_from_the_start_on_the_smoothed_plant(
    packages: Path,
) -> None:
    """The fast trajectory, c_f = 100, over its start, where its Jacobi maximum fell (0.089 deg
    at t = 0.025 s, 2.2 times Gauss-Seidel's, with a fixed warm-up of the learned predictor):
    within the criterion's 1.5 times, at no more than 0.02 V (docs/hosts.md)."""
    runs = {}
    for order in ("gs", "jacobi"):
        result = simulate_ssp(
            packages / "arc_fast.ssp",
            order=order,
            stop=0.5,
            overrides={"plant": {"c_f": 100.0}},
            quiet=True,
        )
        assert result.complete
        runs[order] = loop_metrics(result)
    gs, jacobi = runs["gs"], runs["jacobi"]
    assert gs is not None and jacobi is not None
    assert jacobi["max_deg"] < 1.5 * gs["max_deg"]
    assert jacobi["chattering_v"] < 0.02


def test_the_readback_study_runs_on_a_tiny_horizon(capsys: pytest.CaptureFixture[str]) -> None:
    """scripts/readback_study.py end to end on 0.05 s, also with another confidence threshold."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
    import readback_study

    readback_study.main(["pid", "--stop", "0.05"])
    readback_study.main(["eso_bc", "--stop", "0.05", "--confidence", "1"])
    out = capsys.readouterr().out
    assert out.count("delay 0, 1") == 8  # four cases each, the delay found in both orders
