"""No FMU returns fmi2OK with a non-finite output or state, and no doStep runs without bound.

Parameters far outside physics are refused by name (the parameter tables' domains); what stays
possible within them is caught after each step (an output that is not finite is fmi2Error naming
the FMU and the output); the plant's integrator rejects a NaN error estimate, never clamps a NaN
pressure into a bound, gives up with a sentence past its work limit per call, and parameter sets
too stiff for it are refused at initialization (plant_fmu/stiffness.py).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException

from controller_fmu.slaves import (
    ArcControllerSlave,
    EsoBcControllerSlave,
    PidControllerSlave,
)
from ehss.cosim.fmu_instance import Instance, instance
from plant_fmu.integrator import DormandPrince
from plant_fmu.model import EhssPlant
from plant_fmu.slave import EhssPlantSlave
from plant_fmu.stiffness import MAX_RATE, rates
from tests.slaves import SLAVES

H = 1e-3
ERROR = 3


def inputs_at(slave: type, t: float) -> dict[str, float]:
    if slave is EhssPlantSlave:
        return {"u": 2.0 * math.sin(2 * math.pi * t)}  # as examples/plant_input.csv, u > 0 first
    return {"theta": 0.2 * (1 - math.cos(2 * t)), "p_L": 1e6 * math.sin(3 * t)}


def run_until_error(fmu: Instance, slave: type, params: dict[str, float], steps: int) -> str | None:
    """Initialize with ``params`` and step; assert that every call that returned fmi2OK left
    finite outputs, and return the first error logged (None if the run went through)."""
    outputs = [s.name for s in slave.OUTPUTS]
    try:
        fmu.initialize(**params)
        for k in range(steps):
            fmu.set(**inputs_at(slave, k * H))
            fmu.fmu.doStep(k * H, H)
            values = fmu.get(*outputs)
            bad = [n for n, v in zip(outputs, values, strict=True) if not math.isfinite(v)]
            assert not bad, f"fmi2OK with non-finite {bad} at step {k}"
    except FMICallException:
        errors = [m for status, m in fmu.messages if status >= ERROR]
        assert errors, "fmi2Error without a logged message"
        return errors[0]
    return None


# The values of the hostile run: each gave fmi2OK with NaN (or p_L = -P_s while u > 0) before.
REPRO = [
    (EhssPlantSlave, "J", 1e-300),
    (EhssPlantSlave, "V_t", 1e-300),
    (EhssPlantSlave, "d1_amplitude", 1e308),
    (EhssPlantSlave, "omega0", 1e308),
    (PidControllerSlave, "T_f", 1.7e308),
    (EsoBcControllerSlave, "k_t0", 1e300),
    (EsoBcControllerSlave, "C00", 1e300),
    (EsoBcControllerSlave, "omega1", 1e-300),
    (ArcControllerSlave, "lam", 1e300),
]


@pytest.mark.parametrize(
    "slave, name, value", REPRO, ids=[f"{s.MODEL_IDENTIFIER}-{n}" for s, n, _ in REPRO]
)
def test_a_parameter_far_outside_physics_is_refused_by_name(
    fmu_dir: Path, slave: type, name: str, value: float
) -> None:
    with instance(fmu_dir / f"{slave.MODEL_IDENTIFIER}.fmu") as fmu:
        error = run_until_error(fmu, slave, {name: value}, 100)
    assert error is not None and f"parameter {name} = " in error, error
    param = next(p for p in slave.PARAMETERS if p.name == name)
    assert "outside its domain" in error and param.bounds and param.bounds in error, error


def test_a_non_finite_output_within_the_domains_is_an_error_naming_the_fmu_and_output(
    fmu_dir: Path,
) -> None:
    """A learning rate of 1e300 is in its domain (unbounded) and overflows the f1 weights' norm
    in the first step: fmi2Error naming the ARC and W_f1_norm, not fmi2OK with inf."""
    slave = ArcControllerSlave
    with instance(fmu_dir / "ArcController.fmu") as fmu:
        error = run_until_error(fmu, slave, {"gamma_f1": 1e300}, 20)
        assert error is not None and "ArcController" in error and "W_f1_norm" in error, error
        with pytest.raises(FMICallException):  # the instance says its state is lost
            fmu.get("u")


def test_a_nan_error_estimate_is_a_rejection_not_an_accepted_step() -> None:
    class NanSystem:
        def derivative(self, t, omega, p_L, u, mode):  # noqa: ANN001, ANN202
            return math.nan, 0.0, 0.0

        def switching_function(self, t, state, mode):  # noqa: ANN001, ANN202
            return 1.0

        def next_mode(self, t, state, mode, held):  # noqa: ANN001, ANN202
            return state, mode

    solver = DormandPrince(1e-6, (1e-6, 1e-6, 10.0))
    with pytest.raises(FloatingPointError, match="step size underflow"):
        solver.integrate(NanSystem(), 0.0, 1e-3, (0.0, 0.0, 0.0), 0.0, 1, 1e-4)


@pytest.mark.parametrize("h", [math.nan, math.inf])
def test_a_non_finite_step_of_the_core_is_an_error_not_a_silent_no_op(h: float) -> None:
    """The work limit is formed only past TRIALS_BASE trials, so a NaN end time would skip the
    loop and return the state unchanged (an infinite one would run TRIALS_BASE trials first)."""
    plant = EhssPlant()
    with pytest.raises(FloatingPointError, match="is not finite"):
        plant.step(0.0, h, 1.0)


def test_a_nan_pressure_is_never_clamped_into_a_bound() -> None:
    plant = EhssPlant()
    plant._solver.integrate = lambda *args: ((0.0, 0.0, math.nan), 1, 1e-4)  # type: ignore[method-assign]
    with pytest.raises(FloatingPointError, match="p_L = nan"):
        plant.step(0.0, H, 1.0)


# -- bounded work per doStep --------------------------------------------------------------------


class StiffSystem:
    """theta' = omega, and y' = -rate y on the two others: stable, and stiff for an explicit
    method. Counts its evaluations and stops the test (instead of hanging) if the integrator
    does not give up."""

    def __init__(self, rate: float, budget: int) -> None:
        self.rate, self.calls, self.budget = rate, 0, budget

    def derivative(self, t, omega, p_L, u, mode):  # noqa: ANN001, ANN201
        self.calls += 1
        if self.calls > self.budget:
            raise RuntimeError(f"the integrator did not give up within {self.budget} evaluations")
        return omega, -self.rate * omega, -self.rate * p_L

    def switching_function(self, t, state, mode):  # noqa: ANN001, ANN201
        return 1.0

    def next_mode(self, t, state, mode, held):  # noqa: ANN001, ANN201
        return state, mode


def test_the_integrator_gives_up_past_its_work_limit_with_a_sentence() -> None:
    system = StiffSystem(1e12, budget=2_000_000)  # about 3e8 steps needed over 1 ms
    solver = DormandPrince(1e-6, (1e-6, 1e-6, 10.0))
    with pytest.raises(FloatingPointError, match="internal steps in one call.*too stiff"):
        solver.integrate(system, 0.0, 1e-3, (1.0, 1.0, 1.0), 0.0, 1, 1e-4)


def test_a_moderately_stiff_system_still_integrates() -> None:
    system = StiffSystem(1e6, budget=2_000_000)
    solver = DormandPrince(1e-6, (1e-6, 1e-6, 10.0))
    y, _, _ = solver.integrate(system, 0.0, 1e-3, (1.0, 1.0, 1.0), 0.0, 1, 1e-4)
    assert abs(y[1] - math.exp(-1e3)) < 1e-6  # omega = exp(-rate t)
    assert abs(y[0] - (1.0 + (1.0 - math.exp(-1e3)) / 1e6)) < 1e-6  # theta = 1 + its integral


@pytest.mark.parametrize(
    "params, rate",
    [({"c_f": 1e6}, "smoothed friction"), ({"J": 2e-6}, "viscous friction")],
    ids=["c_f=1e6", "J=2e-6"],
)
def test_a_plant_too_stiff_to_integrate_is_refused_at_initialization(
    fmu_dir: Path, params: dict[str, float], rate: str
) -> None:
    with instance(fmu_dir / "EhssPlant.fmu") as fmu:
        fmu.fmu.setupExperiment(startTime=0.0)
        fmu.fmu.enterInitializationMode()
        for name, value in params.items():
            fmu.fmu.setReal([fmu.vr[name]], [value])  # within the table's domain
        with pytest.raises(FMICallException, match="status 3"):
            fmu.fmu.exitInitializationMode()
        errors = [m for status, m in fmu.messages if status >= ERROR]
    assert any("too stiff to integrate" in m and rate in m for m in errors), errors


def test_the_tiniest_inertia_of_the_table_is_refused_by_name(fmu_dir: Path) -> None:
    """J = 1e-9 kg.m2 (a doStep that never finished): below the table's domain."""
    with instance(fmu_dir / "EhssPlant.fmu") as fmu:
        error = run_until_error(fmu, EhssPlantSlave, {"J": 1e-9}, 1)
    assert error is not None and "parameter J = 1e-09" in error, error


def test_the_nominal_plant_is_far_from_the_stiffness_limit() -> None:
    for c_f in (0.0, 100.0):
        assert max(rates(EhssPlant(c_f=c_f).params).values()) < MAX_RATE / 100


@pytest.mark.parametrize("slave", SLAVES, ids=[s.MODEL_IDENTIFIER for s in SLAVES])
def test_no_real_parameter_value_gives_fmi2ok_with_a_non_finite_output(
    fmu_dir: Path, slave: type
) -> None:
    """Every Real parameter at extreme values, in its domain or not: each run either goes
    through 30 steps with finite outputs or ends in fmi2Error with a logged sentence."""
    for p in slave.PARAMETERS:
        if p.integer:
            continue
        for value in (1e-300, 1e300, -1e300, 1e-12, 1e12, -1e12):
            with instance(fmu_dir / f"{slave.MODEL_IDENTIFIER}.fmu") as fmu:
                run_until_error(fmu, slave, {p.name: value}, 30)
