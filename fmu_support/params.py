"""One row per model parameter: the single source for defaults, FMU start values, SSV and docs.

Imports the standard library only, so that it can be bundled into every FMU's resources.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any


@dataclass(frozen=True)
class Param:
    """A tunable model parameter.

    ``lower``/``upper`` bound the physical domain; ``lower_open`` excludes the bound itself
    (``J > 0``), a closed bound admits it (``c_f >= 0``).
    """

    name: str
    symbol: str
    unit: str
    default: float
    description: str
    lower: float = -math.inf
    upper: float = math.inf
    lower_open: bool = False
    upper_open: bool = False
    integer: bool = False  # a structural count (FMI Integer), e.g. the number of RBF nodes

    def domain_error(self, value: Any) -> str | None:
        """Return a sentence naming the parameter if ``value`` is outside its domain."""
        try:
            v = float(value)
        except (TypeError, ValueError):
            return f"parameter {self.name} = {value!r} is not a number"
        if not math.isfinite(v):
            return f"parameter {self.name} = {v!r} is not finite"
        if self.integer and v != int(v):
            return f"parameter {self.name} = {v!r} is not a whole number"
        too_low = v <= self.lower if self.lower_open else v < self.lower
        too_high = v >= self.upper if self.upper_open else v > self.upper
        if too_low or too_high:
            lo = "(" if self.lower_open or math.isinf(self.lower) else "["
            hi = ")" if self.upper_open or math.isinf(self.upper) else "]"
            return (
                f"parameter {self.name} = {v!r} {self.unit} is outside its domain "
                f"{lo}{self.lower:g}, {self.upper:g}{hi}"
            )
        return None


def positive(name: str, symbol: str, unit: str, default: float, description: str) -> Param:
    """A parameter that must be strictly positive."""
    return Param(name, symbol, unit, default, description, lower=0.0, lower_open=True)


def non_negative(name: str, symbol: str, unit: str, default: float, description: str) -> Param:
    """A parameter that must be zero or positive."""
    return Param(name, symbol, unit, default, description, lower=0.0)


def defaults(table: tuple[Param, ...]) -> dict[str, float]:
    """The default value of every parameter of ``table``, by name."""
    return {p.name: p.default for p in table}


def check(table: tuple[Param, ...], values: dict[str, float]) -> list[str]:
    """Every domain violation of ``values`` against ``table``, as sentences (empty if none)."""
    errors = []
    for p in table:
        if p.name in values:
            message = p.domain_error(values[p.name])
            if message:
                errors.append(message)
    return errors


def with_defaults(table: tuple[Param, ...], overrides: dict[str, float]) -> tuple[Param, ...]:
    """``table`` with some defaults replaced (a configuration of the same model)."""
    unknown = set(overrides) - {p.name for p in table}
    if unknown:
        raise KeyError(f"not in the table: {', '.join(sorted(unknown))}")
    return tuple(
        replace(p, default=float(overrides[p.name])) if p.name in overrides else p for p in table
    )


def resolve(table: tuple[Param, ...], overrides: dict[str, float], kind: str) -> dict[str, float]:
    """The defaults of ``table`` updated by ``overrides``, as floats; ValueError names every
    unknown parameter (``kind`` says whose) or value outside its domain."""
    unknown = set(overrides) - {p.name for p in table}
    if unknown:
        raise ValueError(f"unknown {kind} parameter(s): {', '.join(sorted(unknown))}")
    values = defaults(table) | overrides
    errors = check(table, values)
    if errors:
        raise ValueError("; ".join(errors))
    return {k: float(v) for k, v in values.items()}
