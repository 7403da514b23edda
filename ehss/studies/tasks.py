"""The reproduction's runs as data: the grid of controllers, trajectories, plant variants, orders
and steps; one run (``Task``) and what it gave (``Outcome``); the summary file of each plant and
order. Shared by the runs (ehss.studies.reproduce) and their documents (ehss.studies.report)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ehss.components import catalogue

CONTROLLERS = catalogue.names(paper_only=True)  # the paper's order in Tables 3-4
SCENARIOS = ("slow", "fast")  # eqs. (65), (66)
PLANTS = {"true": 0.0, "smooth": 100.0}  # plant variant -> c_f [s/rad]
ORDERS = ("gs", "jacobi")
METRICS = ("max_deg", "mean_deg", "std_deg", "max_abs_u", "mean_abs_du", "chattering_v")
STEP = 1e-3  # the paper's 1 kHz
STOP = 20.0  # section 5: 0-20 s
SAMPLING_STEPS = (1e-3, 5e-4, 1e-4)
# summary file of each (plant, order)
SUMMARY_FILES = {
    ("true", "gs"): "summary.json",
    ("smooth", "gs"): "summary_smooth_friction.json",
    ("true", "jacobi"): "summary_jacobi.json",
    ("smooth", "jacobi"): "summary_smooth_friction_jacobi.json",
}


@dataclass(frozen=True, order=True)
class Task:
    """One run: a controller on a trajectory, a plant variant, a master order, step and stop."""

    controller: str
    scenario: str
    plant: str  # a key of PLANTS
    order: str = "gs"
    step: float = STEP
    stop: float = STOP

    @property
    def c_f(self) -> float:
        return PLANTS[self.plant]

    @property
    def package(self) -> str:
        return f"{self.controller}_{self.scenario}.ssp"

    @property
    def traces(self) -> bool:
        """Whether the worker returns the recorded columns (the figures' runs: GS at 1 kHz)."""
        return self.order == "gs" and self.step == STEP

    @property
    def cost(self) -> float:
        """Relative run time, to start the longest runs first."""
        return self.stop / self.step

    def label(self) -> str:
        return (
            f"{self.controller} {self.scenario} c_f={self.c_f:g} {self.order} "
            f"h={self.step:g} 0-{self.stop:g}s"
        )


@dataclass
class Outcome:
    """What one run gave: metrics of the rows it completed (None if none), its completeness,
    the FMU error if any, wall times, and the recorded columns when ``task.traces``."""

    task: Task
    metrics: dict[str, float] | None
    complete: bool
    error: str | None
    time_reached: float
    wall_time: float  # of the master loop
    total_time: float  # of the worker's call, loading included
    columns: dict[str, np.ndarray] | None = None

    @property
    def finite(self) -> bool:
        """Complete, and every metric a finite number."""
        return (
            self.complete
            and self.metrics is not None
            and all(math.isfinite(v) for v in self.metrics.values())
        )
