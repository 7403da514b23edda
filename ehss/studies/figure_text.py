"""A figure as a table cell: four significant digits, or its range over a numerical-noise
ensemble (ehss.studies.sweep_spread) when it has one."""

from __future__ import annotations

import math


def fmt(value: float | None, digits: int = 4) -> str:
    """A figure for a table: 4 significant digits, "n/a" for a missing one."""
    if value is None or not math.isfinite(value):
        return "n/a" if value is None else str(value)
    return f"{value:.{digits}g}"


def range_text(value: float | None, found: tuple[float, float] | None, digits: int = 4) -> str:
    """A figure for a table: its range ``low-high`` when it has one, else the value (4
    significant digits, ``n/a`` for a missing one)."""
    if found is None:
        return fmt(value, digits)
    lo, hi = (fmt(v, digits) for v in found)
    if "nan" in (lo, hi):
        return "n/a (a member without rows)"
    return lo if lo == hi else f"{lo}-{hi}"
