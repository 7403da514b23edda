"""Seeded Gaussian measurement noise that depends only on (seed, channel, time).

A counter-based generator (SplitMix64 on the time in integer nanoseconds, then Box-Muller):
the same seed gives the same noise sample at the same communication time on every host, for
any step size, with no generator state to carry in the FMU state.
"""

from __future__ import annotations

import math

_MASK = (1 << 64) - 1


def _splitmix64(x: int) -> int:
    x = (x + 0x9E3779B97F4A7C15) & _MASK
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK
    return x ^ (x >> 31)


def gaussian(seed: int, channel: int, t: float) -> float:
    """A standard normal sample for ``channel`` at time ``t`` [s] (1 ns resolution)."""
    key = _splitmix64((seed << 20) ^ (channel << 8) ^ (_splitmix64(round(t * 1e9) & _MASK)))
    u1 = ((key >> 11) + 1) / 9007199254740993.0  # (0, 1]
    u2 = (_splitmix64(key) >> 11) / 9007199254740992.0  # [0, 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
