"""Values as FMI 2.0 takes them: an fmi2Integer is a 32-bit signed C int."""

from __future__ import annotations

import math
from typing import Any

INT_MIN, INT_MAX = -(2**31), 2**31 - 1  # fmi2Integer (int in fmi2TypesPlatform.h)


def fmi_integer_problem(value: Any) -> str | None:
    """Why ``value`` cannot be an fmi2Integer (not a whole number, or outside the 32-bit range,
    where ctypes would silently wrap it modulo 2**32), or None when it can."""
    if isinstance(value, bool):
        return None
    if not isinstance(value, int):
        try:
            number = float(value)
        except (TypeError, ValueError):
            return "is not a number"
        if not math.isfinite(number) or number != math.floor(number):
            return "is not a whole number"
        value = int(number)
    if not INT_MIN <= value <= INT_MAX:
        return f"is outside the FMI Integer range {INT_MIN} to {INT_MAX} (32 bits)"
    return None
