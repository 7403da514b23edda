"""Every FMU slave class of the project, for tests that go over all FMUs."""

from __future__ import annotations

from controller_fmu.slaves import (
    ArcControllerSlave,
    EsoBcControllerSlave,
    PidControllerSlave,
    RbfSmcControllerSlave,
)
from plant_fmu.slave import EhssPlantSlave

CONTROLLER_SLAVES = (
    ArcControllerSlave,
    RbfSmcControllerSlave,
    EsoBcControllerSlave,
    PidControllerSlave,
)
SLAVES = (EhssPlantSlave, *CONTROLLER_SLAVES)
