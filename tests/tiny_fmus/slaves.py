"""A first-order plant y' = (k u - y) / tau, integrated exactly over each step with u held, and
a sampled P controller u = m gain (r - y) (m an Integer multiplier), on the project's slave base.

Closed form with a = exp(-h / tau), h the snapped step: y[n+1] = a y[n] + (1 - a) k u[n].
The plant fails (fmi2Error, with a logged message) once t reaches its parameter ``fail_time``.
"""

from __future__ import annotations

import math
from typing import Any

from fmu_support.params import Param, positive
from fmu_support.slave import FmuError, Signal, TableSlave


class _PlantCore:
    def __init__(self, k: float, tau: float, y0: float, fail_time: float) -> None:
        self.k, self.tau, self.y, self.fail_time = k, tau, y0, fail_time

    def step(self, t: float, h: float, u: float) -> None:
        if t >= self.fail_time:
            raise FmuError(f"tiny plant: y = {self.y!r} left its range at t = {t!r} s")
        a = math.exp(-h / self.tau)
        self.y = a * self.y + (1.0 - a) * self.k * u


class TinyPlantSlave(TableSlave):
    """First-order lag y' = (k u - y) / tau, exact over each step with u held."""

    MODEL_IDENTIFIER = "TinyPlant"
    description = "first-order lag y' = (k u - y) / tau, integrated exactly with u held"
    PARAMETERS = (
        Param("k", "k", "rad/V", 5.0, "static gain"),
        positive("tau", "tau", "s", 0.05, "time constant"),
        Param("y0", "y(0)", "rad", 0.0, "initial output"),
        Param("fail_time", "-", "s", 1e9, "test hook: doStep fails from this time on"),
    )
    INPUTS = (Signal("u", "V", "input"),)
    OUTPUTS = (Signal("y", "rad", "output"),)

    def make_core(self, params: dict[str, float]) -> Any:
        return _PlantCore(params["k"], params["tau"], params["y0"], params["fail_time"])

    def advance(self, t: float, h: float) -> None:
        self.core.step(t, h, self.u)

    def publish(self) -> None:
        self.y = self.core.y


class _PCore:
    def __init__(self, gain: float, multiplier: int, r: float) -> None:
        self.gain, self.multiplier, self.r = gain, multiplier, r
        self.u, self.e1 = 0.0, 0.0

    def step(self, y: float) -> None:
        self.e1 = self.r - y
        self.u = self.multiplier * self.gain * self.e1


class TinyControllerSlave(TableSlave):
    """Sampled P controller: in doStep(t, h), u = multiplier gain (r - y(t)), held over the step."""

    MODEL_IDENTIFIER = "TinyController"
    description = "sampled proportional controller u = multiplier gain (r - y)"
    PARAMETERS = (
        Param("gain", "K", "V/rad", 3.0, "proportional gain"),
        Param("multiplier", "m", "1", 1, "integer multiplier of the gain", integer=True),
        Param("r", "r", "rad", 1.0, "set point"),
    )
    INPUTS = (Signal("y", "rad", "measured output"),)
    OUTPUTS = (Signal("u", "V", "control input"), Signal("e1", "rad", "control error r - y"))

    def make_core(self, params: dict[str, float]) -> Any:
        return _PCore(params["gain"], int(params["multiplier"]), params["r"])

    def advance(self, t: float, h: float) -> None:
        self.core.step(self.y)

    def publish(self) -> None:
        self.u = self.core.u
        self.e1 = self.core.e1
