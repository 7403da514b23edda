"""The closed loop of the plant core and a controller core in one plain Python loop (no FMI).

It is the reference the co-simulation must equal bit for bit, and the baseline of the
performance benchmark. Timing is sampled-data (docs/master.md), in Gauss-Seidel order:
at t_k = k h (snapped to the FMUs' 1 ns grid) the controller samples theta(t_k), p_L(t_k) and
returns u_k; the plant then integrates [t_k, t_k + h] with u_k held. Row k of the record holds
the values at t_k.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from controller_fmu.delay import OneStepAhead
from fmu_support.timegrid import snapped_interval
from plant_fmu.model import EhssPlant


class ControllerCore(Protocol):
    def step(self, t: float, theta: float, p_L: float) -> float: ...

    def diagnostics(self) -> dict[str, float]: ...


class Compensated:
    """A core with the one-step-ahead delay compensation of controller_fmu/delay.py, as the FMUs
    run it at a fixed communication step ``h``, behind the ``ControllerCore`` interface (predictor
    "arx" is ``delay_compensation`` = 1, "model" 2)."""

    def __init__(
        self, core: ControllerCore, predictor: str, h: float = 1e-3, forgetting: float = 0.999
    ) -> None:
        self.ahead = OneStepAhead(core, predictor, forgetting)
        self.h = h

    def step(self, t: float, theta: float, p_L: float) -> float:
        return self.ahead.step(t, theta, p_L, self.h)

    def diagnostics(self) -> dict[str, float]:
        return self.ahead.diagnostics()


def run_closed_loop(
    plant: EhssPlant,
    controller: ControllerCore,
    stop_time: float,
    step: float = 1e-3,
    order: str = "gs",
    record_every: int = 1,
    readback: bool = False,
) -> dict[str, np.ndarray]:
    """Run plant and controller for round(stop_time / step) steps; returns recorded columns.

    ``order`` "gs" is Gauss-Seidel (no loop delay); "jacobi" feeds the plant the controller's
    previous output (one step of delay, as libcosim and ecos do), with u = 0 before the first.
    ``record_every`` n records every n-th step only (a 10 us run on the 1 ms grid: n = 100).
    ``readback``: the controller is a ``controller_fmu.readback.ReadbackLoop`` and reads the
    plant's ``u_applied`` as the FMUs do when the SSP connects it.
    """
    if order not in ("gs", "jacobi"):
        raise ValueError(f"order must be 'gs' or 'jacobi', not {order!r}")
    if record_every < 1:
        raise ValueError(f"record_every must be a positive integer, not {record_every!r}")
    n = round(stop_time / step)
    rows: dict[str, list[float]] = {
        "time": [],
        "theta": [],
        "omega": [],
        "p_L": [],
        "theta_true": [],
        "u": [],
    }
    u_held = 0.0
    for k in range(n):
        t, h = snapped_interval(k * step, step)  # exactly what the FMUs compute
        theta, p_L = plant.measurement(t)
        omega = plant.omega
        if readback:
            u = controller.step(t, theta, p_L, plant.u_applied, h)  # type: ignore[call-arg]
        else:
            u = controller.step(t, theta, p_L)
        if k % record_every == 0:
            rows["time"].append(t)
            rows["theta"].append(theta)
            rows["omega"].append(omega)
            rows["p_L"].append(p_L)
            rows["theta_true"].append(plant.theta)
            rows["u"].append(u)
            for name, value in controller.diagnostics().items():
                rows.setdefault(name, []).append(value)
        if order == "gs":
            u_held = u
        plant.step(t, h, u_held)
        if order == "jacobi":
            u_held = u
    return {name: np.asarray(values) for name, values in rows.items()}
