"""Host-independent communication times.

Hosts form the communication point differently (libcosim from integer nanoseconds, others as
k h or by accumulation), so the same step can arrive as times that differ in the last bit, and
the plant's sgn friction and the controllers' sgn-based differentiators amplify that to about
1e-3 rad within 2 s. Every FMU therefore snaps the times it is given to a 1 ns grid before using
them: the same integer count of nanoseconds gives the same double on every host.
"""

from __future__ import annotations

GRID = 1e-9  # [s]
_PER_SECOND = 1_000_000_000


def snap(t: float) -> float:
    """``t`` rounded to the nearest nanosecond, as the double closest to that count."""
    return round(t * _PER_SECOND) / _PER_SECOND


def snapped_interval(t: float, h: float) -> tuple[float, float]:
    """The snapped start of a communication step and its snapped length."""
    t0 = snap(t)
    return t0, snap(t + h) - t0
