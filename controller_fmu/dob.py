"""The NN-based disturbance observers, eq. (37):

    d1_hat' = (1 / kappa1) (x2_bar' - x3 - f1_hat - d1_hat)
    d2_hat' = (1 / kappa2) (x3_bar' - f2_hat - g2_hat u - G1_hat - d2_hat)

Each is a first-order lag of time constant kappa driven by a residual r (the measured derivative
minus what the networks explain). With r held over a step of length dt the lag is integrated
exactly, d_hat <- r + (d_hat - r) exp(-dt / kappa), stable for any dt / kappa. The residual is the
one sampled at the end of the interval (the newest sample), and g2_hat u uses the input u that was
held over that interval: the previous step's output (docs/deviations.md).
"""

from __future__ import annotations

import math


class DisturbanceObserver:
    """One line of eq. (37): d_hat' = (r - d_hat) / kappa, with its rate kept for eq. (43)."""

    def __init__(self, kappa: float) -> None:
        if not kappa > 0.0:
            raise ValueError(f"kappa = {kappa!r} s must be positive")
        self.kappa = float(kappa)
        self.d_hat = 0.0
        self.rate = 0.0  # d_hat', eq. (37), at the latest residual
        self._dt = -1.0
        self._decay = 1.0

    def reset(self) -> None:
        """Estimate and rate back to zero."""
        self.d_hat = 0.0
        self.rate = 0.0

    def update(self, residual: float, dt: float) -> float:
        """Eq. (37) over dt with the residual held: returns the new d_hat."""
        if dt > 0.0:
            if dt != self._dt:
                self._decay = math.exp(-dt / self.kappa)
                self._dt = dt
            self.d_hat = residual + (self.d_hat - residual) * self._decay
        self.rate = (residual - self.d_hat) / self.kappa
        return self.d_hat
