"""Compensation of one communication step of loop delay (Jacobi hosts: libcosim, ecos).

In a Jacobi master every FMU steps from the same values, so the command a controller computes
from the samples at t_k reaches the plant one step later, over [t_k+1, t_k+2]. With
compensation on, the controller first takes the real samples at t_k (its estimators, observers
and networks advance exactly as without compensation), then a copy of it is advanced to t_k+1
on the measurements its core predicts for t_k+1, and the copy's command, the one for t_k+1, is
output: the plant holds it over [t_k+1, t_k+2], the interval it was computed for.

The prediction is the core's own (``predict_measurements(h, u_held)``), made with the command
the plant really holds over [t_k, t_k+1]: the one this wrapper output at the previous step. The
ARC and the RBF-SMC predict from their model estimates and disturbance observers (the RBF-SMC
runs its observers for this alone: ``ArcController.enable_prediction``, ``predict_measurements``,
and ``copy_for_prediction`` for the look-ahead copy). A
core without those methods is not compensated: its command for t_k is output as without
compensation. That is the ESO-BC and the PID, for which every predictor measured made the Jacobi
loop worse than no prediction (docs/hosts.md, "Delay compensation").

The copy is discarded, so predictions never feed back into the estimators (feeding them the
predicted samples instead puts each estimator's own output into its input and makes it
chatter). Diagnostics are the real core's, at t_k. Cost: one copy and one extra step of the core
per step.
"""

from __future__ import annotations

from typing import Any


class OneStepAhead:
    """A controller core driven with measurements predicted one communication step ahead."""

    def __init__(self, core: Any) -> None:
        self.core = core
        self.predicts = hasattr(core, "predict_measurements")
        if self.predicts:
            core.enable_prediction()
        self.u_held = 0.0  # the command output at the previous step: held over [t, t + h]

    def step(self, t: float, theta: float, p_L: float, h: float) -> float:
        """The command for [t + h, t + 2h] from the samples at t."""
        core = self.core
        u = core.step(t, theta, p_L)
        if self.predicts:
            theta_ahead, p_ahead = core.predict_measurements(h, self.u_held)
            u = core.copy_for_prediction().step(t + h, theta_ahead, p_ahead)
        self.u_held = u
        return u

    def diagnostics(self) -> dict[str, float]:
        return self.core.diagnostics()
