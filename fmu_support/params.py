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
    (``J > 0``), a closed bound admits it (``c_f >= 0``). ``bounds`` gives the physical reason
    for finite bounds beyond the sign (it appears in the domain error and in docs/parameters.md).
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
    bounds: str = ""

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
            why = f" ({self.bounds})" if self.bounds else ""
            return (
                f"parameter {self.name} = {v!r} {self.unit} is outside its domain "
                f"{lo}{self.lower:g}, {self.upper:g}{hi}{why}"
            )
        return None


def positive(
    name: str, symbol: str, unit: str, default: float, description: str, **bounds: Any
) -> Param:
    """A parameter that must be strictly positive (``bounds``: further Param fields, e.g. a
    physical ``lower``/``upper`` and the ``bounds`` sentence that says why)."""
    fields = {"lower": 0.0, "lower_open": "lower" not in bounds} | bounds
    return Param(name, symbol, unit, default, description, **fields)


def non_negative(
    name: str, symbol: str, unit: str, default: float, description: str, **bounds: Any
) -> Param:
    """A parameter that must be zero or positive (``bounds`` as for ``positive``)."""
    return Param(name, symbol, unit, default, description, **({"lower": 0.0} | bounds))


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


# -- physical domains shared by the tables (Param fields for ``positive(..., **INERTIA)``) -------
# Each bounds a quantity where physics does, wide enough for any servo actuator, so that a value
# off by many orders of magnitude (a typo, a unit mistake, a hostile input) is refused by name
# instead of turning into an overflow or a NaN somewhere downstream.

INERTIA = {
    "lower": 1e-6,
    "upper": 1e6,
    "bounds": "from a miniature servo rotor, 1e-6 kg.m2, to a large rotary table, 1e6 kg.m2",
}
DISPLACEMENT = {
    "lower": 1e-8,
    "upper": 1e-2,
    "bounds": "from 0.01 cm3/rad to 10 l/rad, beyond the range of hydraulic rotary actuators",
}
VOLUME = {
    "lower": 1e-7,
    "upper": 1.0,
    "bounds": "the oil volume of chambers and lines, from 0.1 cm3 to 1 m3",
}
BULK_MODULUS = {
    "lower": 1e6,
    "upper": 2e11,
    "bounds": "from oil full of air, 1 MPa, to the stiffness of steel, 200 GPa (oil: 1-2 GPa)",
}
FLOW_GAIN = {
    "lower": 1e-12,
    "upper": 1e-4,
    "bounds": "at 10 V and 10 MPa a flow from 0.03 ml/s to 3 m3/s, beyond any servo valve",
}
SUPPLY_PRESSURE = {
    "lower": 1e4,
    "upper": 1e9,
    "bounds": "from 0.1 bar to 10,000 bar, beyond hydraulic practice (Table 1: 100 bar)",
}
LEAKAGE_QUADRATIC = {
    "upper": 1e-15,
    "bounds": "at most 0.1 m3/s (100 l/s) of leakage at 10 MPa, beyond any valve's flow",
}
LEAKAGE_LINEAR = {
    "upper": 1e-8,
    "bounds": "at most 0.1 m3/s (100 l/s) of leakage at 10 MPa, beyond any valve's flow",
}
LEAKAGE_CONSTANT = {
    "lower": -0.1,
    "upper": 0.1,
    "bounds": "at most 0.1 m3/s (100 l/s), beyond any valve's flow",
}
FREQUENCY = {
    "lower": 0.0,
    "upper": 1e5,
    "bounds": "up to 1e5 rad/s (16 kHz), a hundred times a servo valve's bandwidth; a faster "
    "signal is not resolved by a sampled loop",
}
ANGLE = {
    "lower": -1e3,
    "upper": 1e3,
    "bounds": "the controllers refuse a measured |theta| > 1e3 rad as a broken sensor",
}
RATE_1_PER_S = {
    "upper": 1e6,
    "bounds": "a pole beyond 1e6 1/s (a microsecond) is faster than any sampling of this loop",
}
OBSERVER_BANDWIDTH = {
    "lower": 1e-3,
    "upper": 1e6,
    "bounds": "from 1e-3 rad/s, an observer slower than any run, to 1e6 rad/s, faster than any "
    "sampling of this loop",
}
