"""Each controller FMU: a clean model description and, driven by fmpy in closed loop with the
plant core, the same run as its core called directly, bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import run_closed_loop
from ehss.cosim.fmu_instance import instance
from fmu_support.timegrid import snapped_interval
from plant_fmu.model import EhssPlant
from tests.slaves import CONTROLLER_SLAVES as SLAVES

H = 1e-3
SECONDS = 1.0


@pytest.mark.parametrize("slave", SLAVES, ids=lambda s: s.MODEL_IDENTIFIER)
def test_model_description_validates_without_problems(fmu_dir: Path, slave: type) -> None:
    assert validate_fmu(str(fmu_dir / f"{slave.MODEL_IDENTIFIER}.fmu")) == []


@pytest.mark.parametrize("scenario", ["slow", "fast"])
@pytest.mark.parametrize("slave", SLAVES, ids=lambda s: s.MODEL_IDENTIFIER)
def test_fmu_in_closed_loop_equals_the_core(fmu_dir: Path, slave: type, scenario: str) -> None:
    reference = run_closed_loop(EhssPlant(), slave.CORE(**SCENARIOS[scenario]), SECONDS, H)
    plant = EhssPlant()
    names = [s.name for s in slave.OUTPUTS]
    recorded = {name: [] for name in names}
    with instance(fmu_dir / f"{slave.MODEL_IDENTIFIER}.fmu") as ctrl:
        ctrl.initialize(**SCENARIOS[scenario])
        for k in range(round(SECONDS / H)):
            t = k * H
            ctrl.set(theta=plant.theta, p_L=plant.p_L)
            ctrl.fmu.doStep(t, H)
            values = ctrl.get(*names)
            for name, value in zip(names, values, strict=True):
                recorded[name].append(value)
            t0, h = snapped_interval(t, H)
            plant.step(t0, h, values[0])
    for name in names:
        assert np.array_equal(np.array(recorded[name]), reference[name]), name
