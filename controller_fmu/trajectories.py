"""Reference trajectories (65) and (66): x1d = A (1 - cos(w t)) (1 - e^-t), with analytic
derivatives up to third order (Assumption 1)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from fmu_support.params import ANGLE, FREQUENCY, Param

SLOW = {"ref_amplitude": math.pi / 8, "ref_frequency": math.pi / 2}  # eq. (65)
FAST = {"ref_amplitude": math.pi / 16, "ref_frequency": 2 * math.pi}  # eq. (66)
SCENARIOS = {"slow": SLOW, "fast": FAST}


@dataclass(frozen=True)
class Reference:
    """x1d(t) = A (1 - cos(w t)) (1 - exp(-t)), eqs. (65)-(66)."""

    amplitude: float  # A [rad]
    frequency: float  # w [rad/s]
    # w^2 and w^3, formed once (the same doubles as w * w and w**3 formed per call)
    _w2: float = field(init=False, repr=False, compare=False)
    _w3: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        w = self.frequency
        object.__setattr__(self, "_w2", w * w)
        object.__setattr__(self, "_w3", w**3)

    def derivatives(self, t: float) -> tuple[float, float, float, float]:
        """(x1d, x1d', x1d'', x1d''') at time t, by the product rule on a = 1 - cos(w t),
        b = 1 - e^-t: (ab)''' = a'''b + 3a''b' + 3a'b'' + ab''', with b' = b''' = e^-t and
        b'' = -e^-t (x + y (-e) is x - y e exactly)."""
        w = self.frequency
        wt = w * t
        c, s, e = math.cos(wt), math.sin(wt), math.exp(-t)
        a0, a1, a2, a3 = 1.0 - c, w * s, self._w2 * c, -self._w3 * s
        b0 = 1.0 - e
        amp = self.amplitude
        return (
            amp * a0 * b0,
            amp * (a1 * b0 + a0 * e),
            amp * (a2 * b0 + 2.0 * a1 * e - a0 * e),
            amp * (a3 * b0 + 3.0 * a2 * e - 3.0 * a1 * e + a0 * e),
        )


# The reference's parameters of the ESO-BC and PID FMUs (the ARC's have domains of their own)
REFERENCE_PARAMETERS: tuple[Param, ...] = (
    Param("ref_amplitude", "A", "rad", math.pi / 8, "amplitude A of x1d, eqs. (65)-(66)", **ANGLE),
    Param(
        "ref_frequency",
        "w",
        "rad/s",
        math.pi / 2,
        "angular frequency w of x1d, eqs. (65)-(66)",
        **FREQUENCY,
    ),
)
