"""The EhssPlant FMU: same trajectory as the core, clean model description, clear errors."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

from ehss.cosim.fmu_instance import instance
from fmu_support.timegrid import snapped_interval
from plant_fmu.model import EhssPlant

H = 1e-3


def u_test(t: float) -> float:
    return 2.0 * math.sin(2.0 * math.pi * t)


def test_model_description_validates_without_problems(fmu_dir: Path) -> None:
    assert validate_fmu(str(fmu_dir / "EhssPlant.fmu")) == []


def test_every_variable_has_unit_and_description(fmu_dir: Path) -> None:
    with instance(fmu_dir / "EhssPlant.fmu") as plant:
        for var in plant.md.modelVariables:
            assert var.description, var.name
            assert var.unit or var.type != "Real", var.name


@pytest.mark.parametrize(
    "params",
    [{"c_f": 0.0}, {"c_f": 100.0}, {"theta_noise": 1e-5, "p_L_noise": 1e4}],
    ids=["sgn", "tanh", "noise"],
)
def test_fmu_trajectory_equals_the_core_bit_for_bit(fmu_dir: Path, params: dict) -> None:
    core = EhssPlant(**params)
    with instance(fmu_dir / "EhssPlant.fmu") as fmu:
        fmu.initialize(**params)
        for k in range(2000):
            t = k * H
            fmu.set(u=u_test(t))
            fmu.fmu.doStep(t, H)
            t0, h = snapped_interval(t, H)
            core.step(t0, h, u_test(t))
            theta, p_L = core.measurement(t0 + h)
            expected = [theta, core.omega, p_L, core.theta]
            assert fmu.get("theta", "omega", "p_L", "theta_true") == expected


@pytest.mark.parametrize("name, value", [("J", 0.0), ("J", -1.0), ("P_s", 0.0), ("V_t", -1e-4)])
def test_bad_parameter_fails_with_fmi2error_naming_it(
    fmu_dir: Path, name: str, value: float
) -> None:
    with instance(fmu_dir / "EhssPlant.fmu") as fmu:
        fmu.fmu.setupExperiment(startTime=0.0)
        fmu.fmu.enterInitializationMode()
        with pytest.raises(Exception, match="status 3"):  # fmi2Error, not fatal
            fmu.fmu.setReal([fmu.vr[name]], [value])
        with pytest.raises(Exception, match="fmi2ExitInitializationMode failed with status 3"):
            fmu.fmu.exitInitializationMode()
        errors = [m for status, m in fmu.messages if status == 3]
        assert errors and all(f"parameter {name} = " in m for m in errors)
