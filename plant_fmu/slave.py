"""The EhssPlant co-simulation slave: FMI variables mapped onto the plant core (model.py)."""

from __future__ import annotations

from typing import Any

from fmu_support.slave import Signal, TableSlave
from plant_fmu.model import EhssPlant
from plant_fmu.parameters import PLANT_PARAMETERS


class EhssPlantSlave(TableSlave):
    """Hydraulic rotary actuator, eqs. (1)-(10), with the injected disturbances (61)."""

    MODEL_IDENTIFIER = "EhssPlant"
    description = (
        "Electro-hydraulic rotary actuator (eqs. (1)-(10)) with sgn/Stribeck friction, "
        "sgn(x_v) valve flow, leakage, valve saturation and the disturbances of eq. (61)"
    )
    PARAMETERS = PLANT_PARAMETERS
    INPUTS = (Signal("u", "V", "servo-valve input voltage; saturated at +-u_max"),)
    OUTPUTS = (
        Signal("theta", "rad", "measured angular position of the load (with theta_noise)"),
        Signal(
            "omega", "rad/s", "true angular velocity (for logging; controllers must not read it)"
        ),
        Signal("p_L", "Pa", "measured load pressure P_1 - P_2 (with p_L_noise)"),
        Signal("theta_true", "rad", "true angular position (for logging and metrics)"),
        Signal(
            "u_applied",
            "V",
            "the valve command held over the last communication step, after the saturation at "
            "+-u_max (a spool-position readback; 0 before the first step): connect it to the "
            "controller's u_applied",
        ),
    )

    def make_core(self, params: dict[str, float]) -> Any:
        return EhssPlant(**params)

    def advance(self, t: float, h: float) -> None:
        self.core.step(t, h, self.u)

    def publish(self) -> None:
        core = self.core
        if core.noisy:
            self.theta, self.p_L = core.measurement(self.current_time)
        else:  # what measurement returns without noise, without forming the time
            self.theta, self.p_L = core.theta, core.p_L
        self.omega = core.omega
        self.theta_true = core.theta
        self.u_applied = core.u_applied
