"""Compensation of one communication step of loop delay (Jacobi hosts: libcosim, ecos).

In a Jacobi master every FMU steps from the same values, so the command a controller computes
from the samples at t_k reaches the plant one step later, over [t_k+1, t_k+2]. With
compensation on, the controller first takes the real samples at t_k (its estimators, observers
and networks advance exactly as without compensation), then a copy of it is advanced to t_k+1
on the measurements predicted from its own estimates,

    theta(t_k+1) ~ theta_k + h omega_est + h^2/2 acc_est,   p_L(t_k+1) ~ p_L,k + h p_L'_est,

and the copy's command, the one for t_k+1, is output: the plant holds it over [t_k+1, t_k+2],
the interval it was computed for. The copy is discarded, so predictions never feed back into
the estimators (feeding them the predicted samples instead puts each estimator's own output
into its input and makes it chatter). Diagnostics are the real core's, at t_k. Estimates a law
lacks count as zero (PID has no acceleration or pressure-rate estimate, ESO-BC no pressure
rate). Cost: one deep copy and one extra step of the core per step.
"""

from __future__ import annotations

import copy
from typing import Any


class OneStepAhead:
    """A controller core driven with measurements predicted one communication step ahead."""

    def __init__(self, core: Any) -> None:
        self.core = core
        self.x3_to_pressure = core.params["J"] / core.params["D_m"]  # p_L = (J/D_m) x3

    def step(self, t: float, theta: float, p_L: float, h: float) -> float:
        """The command for [t + h, t + 2h] from the samples at t."""
        core = self.core
        core.step(t, theta, p_L)
        diag = core.diagnostics()
        omega = diag.get("omega_est", 0.0)
        accel = diag.get("acc_est", 0.0)
        p_rate = diag.get("x3_rate_est", 0.0) * self.x3_to_pressure
        ahead = copy.deepcopy(core)
        return ahead.step(t + h, theta + h * omega + 0.5 * h * h * accel, p_L + h * p_rate)

    def diagnostics(self) -> dict[str, float]:
        return self.core.diagnostics()
