"""Reference trajectories (65) and (66): x1d = A (1 - cos(w t)) (1 - e^-t), with analytic
derivatives up to third order (Assumption 1)."""

from __future__ import annotations

import math
from dataclasses import dataclass

SLOW = {"ref_amplitude": math.pi / 8, "ref_frequency": math.pi / 2}  # eq. (65)
FAST = {"ref_amplitude": math.pi / 16, "ref_frequency": 2 * math.pi}  # eq. (66)
SCENARIOS = {"slow": SLOW, "fast": FAST}


@dataclass(frozen=True)
class Reference:
    """x1d(t) = A (1 - cos(w t)) (1 - exp(-t)), eqs. (65)-(66)."""

    amplitude: float  # A [rad]
    frequency: float  # w [rad/s]

    def derivatives(self, t: float) -> tuple[float, float, float, float]:
        """(x1d, x1d', x1d'', x1d''') at time t, by the product rule on a = 1 - cos(w t),
        b = 1 - e^-t: (ab)''' = a'''b + 3a''b' + 3a'b'' + ab'''."""
        w = self.frequency
        c, s, e = math.cos(w * t), math.sin(w * t), math.exp(-t)
        a0, a1, a2, a3 = 1.0 - c, w * s, w * w * c, -(w**3) * s
        b0, b1, b2, b3 = 1.0 - e, e, -e, e
        amp = self.amplitude
        return (
            amp * a0 * b0,
            amp * (a1 * b0 + a0 * b1),
            amp * (a2 * b0 + 2.0 * a1 * b1 + a0 * b2),
            amp * (a3 * b0 + 3.0 * a2 * b1 + 3.0 * a1 * b2 + a0 * b3),
        )
