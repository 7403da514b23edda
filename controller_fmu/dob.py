"""The NN-based disturbance observers, eq. (37):

    d1_hat' = (1 / kappa1) (x2_bar' - x3 - f1_hat - d1_hat)
    d2_hat' = (1 / kappa2) (x3_bar' - f2_hat - g2_hat u - G1_hat - d2_hat)

Each is a first-order lag of time constant kappa driven by a residual r (the measured derivative
minus what the networks explain). With r held over a step of length dt the lag is integrated
exactly, d_hat <- r + (d_hat - r) exp(-dt / kappa), stable for any dt / kappa. The coefficients
are cached for each dt seen: the differences of successive times snapped to the 1 ns grid take a
handful of values in a run (t_k - t_k-1 is not the same double at every k), so a cache of the last
dt alone misses on about half the steps. The residual is the
one sampled at the end of the interval (the newest sample), and g2_hat u uses the input u that was
held over that interval: the previous step's output (docs/deviations.md).

``Type2DisturbanceObserver`` is the type-2 reading of (37), the default (docs/deviations.md,
"Eq. (37): type-2 observers"): the same residual with a rate state, no lag for a ramp.
"""

from __future__ import annotations

import math
from typing import TypeVar

T = TypeVar("T")
CACHED_STEPS = 64  # distinct dt kept: differences of snapped times take a handful of values


def cache_for(cache: dict[float, T], dt: float, value: T) -> T:
    """Store a coefficient computed for dt (emptied first when full: irregular steps)."""
    if len(cache) >= CACHED_STEPS:
        cache.clear()
    cache[dt] = value
    return value


class DisturbanceObserver:
    """One line of eq. (37): d_hat' = (r - d_hat) / kappa, with its rate kept for eq. (43)."""

    def __init__(self, kappa: float) -> None:
        self.retune(kappa)
        self.d_hat = 0.0
        self.rate = 0.0  # d_hat', eq. (37), at the latest residual

    def retune(self, kappa: float) -> None:
        """The time constant kappa from now on; the estimate and its rate carry on."""
        if not kappa > 0.0:
            raise ValueError(f"kappa = {kappa!r} s must be positive")
        self.kappa = float(kappa)
        self._decays: dict[float, float] = {}  # exp(-dt / kappa) for each dt seen

    def reset(self) -> None:
        """Estimate and rate back to zero."""
        self.d_hat = 0.0
        self.rate = 0.0

    def update(self, residual: float, dt: float) -> float:
        """Eq. (37) over dt with the residual held: returns the new d_hat."""
        if dt > 0.0:
            decay = self._decays.get(dt)
            if decay is None:
                decay = cache_for(self._decays, dt, math.exp(-dt / self.kappa))
            self.d_hat = residual + (self.d_hat - residual) * decay
        self.rate = (residual - self.d_hat) / self.kappa
        return self.d_hat


class Type2DisturbanceObserver:
    """A type-2 reading of eq. (37): the same residual r, observed by a critically damped
    second-order filter with a rate state q (the estimate of d'),

        d_hat' = q + l1 (r - d_hat),   q' = l2 (r - d_hat),   l1 = 2 / kappa, l2 = 1 / kappa^2.

    Its error transfer (r - d_hat)/r = s^2 / (s + 1/kappa)^2 has no steady error for a ramp and
    about (omega kappa)^2 of a slow sinusoid of frequency omega, where (37) lags by omega kappa.

    Discretisation: with r held over dt, the error e = r - d_hat and q obey x' = A x with
    A = [[-l1, -1], [l2, 0]], a double eigenvalue -w (w = 1/kappa). Its exponential in closed
    form, exp(A t) = e^{-w t} (I + (A + w I) t), integrates the step exactly for any dt.

    ``rate`` is d_hat' = q + l1 (r - d_hat) at the latest residual, for (43).
    """

    def __init__(self, kappa: float) -> None:
        self.retune(kappa)
        self.d_hat = 0.0
        self.q = 0.0
        self.rate = 0.0

    def retune(self, kappa: float) -> None:
        """The time constant kappa from now on; the estimate, q and the rate carry on."""
        if not kappa > 0.0:
            raise ValueError(f"kappa = {kappa!r} s must be positive")
        self.kappa = float(kappa)
        self.w = 1.0 / self.kappa
        self._phis: dict[float, tuple[float, float, float, float]] = {}  # exp(A dt) by dt

    def reset(self) -> None:
        """Estimate, rate state and rate back to zero."""
        self.d_hat = 0.0
        self.q = 0.0
        self.rate = 0.0

    def transition(self, dt: float) -> tuple[float, float, float, float]:
        """exp(A dt) of the (e, q) system as (a11, a12, a21, a22), cached for each dt seen."""
        phi = self._phis.get(dt)
        if phi is None:
            w = self.w
            decay = math.exp(-w * dt)
            phi = (
                decay * (1.0 - w * dt),
                -decay * dt,
                decay * w * w * dt,
                decay * (1.0 + w * dt),
            )
            cache_for(self._phis, dt, phi)
        return phi

    def update(self, residual: float, dt: float) -> float:
        """Over dt with the residual held: returns the new d_hat."""
        if dt > 0.0:
            e = residual - self.d_hat
            a11, a12, a21, a22 = self.transition(dt)
            e, q = a11 * e + a12 * self.q, a21 * e + a22 * self.q
            self.d_hat = residual - e
            self.q = q
        self.rate = self.q + 2.0 * self.w * (residual - self.d_hat)
        return self.d_hat
