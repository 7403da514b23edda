"""Grid studies of a sweep spec: levels of plant parameters, or of factors derived from them,
and products of several.

A grid spec lists blocks (``[[grid]]``); a block runs the product of its axes' levels, the study
the union of its blocks (a plant that two blocks share, such as the nominal one, runs once)::

    [[grid]]
    label = "gain through k_t"                                   # optional, unique
    plant_gain = { through = "k_t", factors = [0.5, 1.0, 2.0] }  # g2 / g2 nominal, below

    [[grid]]
    friction = { factors = [0.7, 1.0, 1.3] }   # B, tau_c0 and tau_s0 scaled together
    c_f = { values = [0.0, 100.0] }            # and a plant parameter's absolute values: 6 plants

A plant parameter takes ``factors`` (multiples of its nominal) or ``values``; a derived axis
takes ``factors``:

- ``plant_gain``: the factor f on g2 of eq. (12), g2 = (D_m/J)(4 beta_e k_t / V_t)
  sqrt(P_s - tanh(c_v u)(J/D_m) x3). The square root depends on the supply pressure and the
  state only, so g2 is proportional to beta_e k_t / V_t and f is applied ``through``
  ``"k_t"`` (k_t f: the valve's flow gain, g2 alone), ``"beta_e"`` (beta_e f, i.e. 4 beta_e / V_t
  times f: g2 and, with it, f2's hydraulic stiffness -(4 beta_e D_m^2 / (J V_t)) x2 and leakage
  term) or ``"both"`` (k_t sqrt(f) and beta_e sqrt(f)). In the plant, beta_e and V_t enter only
  as 4 beta_e / V_t (eq. (6)), so beta_e f and V_t / f are the same plant; beta_e is scaled
  because it is the one uncertain in service (entrained air, temperature), V_t is geometry.
- ``friction``: B, tau_c0 and tau_s0 of eq. (3) times the same factor, so the friction curve
  keeps its shape.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from fmu_support.params import Param

GAIN_PATHS: dict[str, tuple[tuple[str, float], ...]] = {
    "k_t": (("k_t", 1.0),),
    "beta_e": (("beta_e", 1.0),),
    "both": (("beta_e", 0.5), ("k_t", 0.5)),
}  # through -> (parameter, exponent): parameter * f ** exponent, so g2 * f in each
FRICTION = ("B", "tau_c0", "tau_s0")
DERIVED_AXES = ("plant_gain", "friction")
NOMINAL_LEVEL = 1.0

# a point: the plant parameters it changes, as (name, "x", multiplier) or (name, "=", value),
# sorted by name; a parameter at its nominal (multiplier 1) is left out, so equal plants compare
# equal whichever block made them
Point = tuple[tuple[str, str, float], ...]


class GridError(ValueError):
    """A grid that cannot be expanded; the message starts with the block and axis."""


@dataclass(frozen=True)
class Axis:
    """One axis of a block: its levels and how a level sets plant parameters, each
    ``nominal * level ** exponent`` (``exponents``), or the level itself (``absolute``)."""

    name: str
    levels: tuple[float, ...]
    exponents: tuple[tuple[str, float], ...]
    absolute: bool = False
    through: str | None = None

    @property
    def parameters(self) -> tuple[str, ...]:
        """The plant parameters this axis sets."""
        return tuple(name for name, _ in self.exponents)

    @property
    def label(self) -> str:
        """What a plot's x axis reads, e.g. ``plant-gain factor (through k_t)``."""
        if self.name == "plant_gain":
            return f"plant-gain factor g2/g2_nom (through {self.through})"
        if self.name == "friction":
            return f"friction factor ({', '.join(FRICTION)})"
        return self.name if self.absolute else f"{self.name} factor"

    def settings(self, level: float) -> list[tuple[str, str, float]]:
        """The (name, "x" | "=", number) entries of a point that ``level`` gives."""
        if self.absolute:
            return [(self.name, "=", level)]
        return [(name, "x", level**exp) for name, exp in self.exponents]


@dataclass(frozen=True)
class GridBlock:
    """A block of a grid study: the product of its axes' levels."""

    label: str
    axes: tuple[Axis, ...]

    def coordinates(self) -> list[tuple[float, ...]]:
        """Every combination of levels, the first axis slowest."""
        return list(itertools.product(*(a.levels for a in self.axes)))

    def point(self, coords: Sequence[float]) -> Point:
        """The plant point of one combination of levels."""
        entries = [e for a, c in zip(self.axes, coords, strict=True) for e in a.settings(c)]
        kept = [e for e in entries if not (e[1] == "x" and e[2] == 1.0)]
        return tuple(sorted(kept))


def grid_points(blocks: Sequence[GridBlock]) -> tuple[Point, ...]:
    """The distinct plants of a study, in block order: sample ``i`` is point ``i``."""
    seen: dict[Point, None] = {}
    for block in blocks:
        for coords in block.coordinates():
            seen.setdefault(block.point(coords), None)
    return tuple(seen)


def block_samples(blocks: Sequence[GridBlock]) -> list[list[tuple[tuple[float, ...], int]]]:
    """Per block, each combination of levels with the sample index of its plant."""
    index = {p: i for i, p in enumerate(grid_points(blocks))}
    return [[(c, index[b.point(c)]) for c in b.coordinates()] for b in blocks]


def grid_parameters(blocks: Sequence[GridBlock]) -> tuple[str, ...]:
    """Every plant parameter a study sets, in the order the blocks first name them."""
    names: dict[str, None] = {}
    for block in blocks:
        for axis in block.axes:
            names.update(dict.fromkeys(axis.parameters))
    return tuple(names)


def point_values(
    point: Point, names: Sequence[str], nominal: Mapping[str, float]
) -> dict[str, float]:
    """The value of each parameter of ``names`` at ``point``: its nominal times the point's
    multiplier, the point's value, or the nominal where the point leaves it."""
    values = {name: float(nominal[name]) for name in names}
    for name, how, number in point:
        values[name] = number if how == "=" else float(nominal[name]) * number
    return values


# -- reading ----------------------------------------------------------------------------------


def _levels(doc: Mapping[str, Any], key: str, at: str) -> tuple[float, ...]:
    levels = doc[key]
    if not isinstance(levels, list) or not levels:
        raise GridError(f"{at}: {key} must be a non-empty list of numbers")
    for v in levels:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise GridError(f"{at}: {key}: {v!r} is not a finite number")
        if key == "factors" and not v > 0:
            raise GridError(f"{at}: factors: {v!r} must be > 0")
    if len(set(levels)) != len(levels):
        raise GridError(f"{at}: {key} lists a level twice")
    return tuple(float(v) for v in levels)


def _axis(name: str, doc: Any, plant: Mapping[str, Param], at: str) -> Axis:
    at = f"{at}.{name}"
    if name not in DERIVED_AXES and name not in plant:
        known = ", ".join(DERIVED_AXES)
        raise GridError(f"{at}: not a plant parameter nor a derived axis ({known})")
    if name in plant and plant[name].integer:
        raise GridError(f"{at}: an integer parameter cannot be swept")
    if not isinstance(doc, dict):
        raise GridError(f"{at}: expected a table with factors (or values) = [...]")
    wanted = {"plant_gain": {"through", "factors"}, "friction": {"factors"}}
    forms = [wanted[name]] if name in wanted else [{"factors"}, {"values"}]
    if set(doc) not in forms:
        takes = " or ".join("+".join(sorted(f)) for f in forms)
        raise GridError(f"{at}: takes {takes} (got {', '.join(sorted(doc)) or 'nothing'})")
    key = "values" if "values" in doc else "factors"
    levels = _levels(doc, key, at)
    if name == "plant_gain":
        through = doc["through"]
        if through not in GAIN_PATHS:
            raise GridError(f"{at}: through {through!r} is not one of {', '.join(GAIN_PATHS)}")
        return Axis(name, levels, GAIN_PATHS[through], through=through)
    if name == "friction":
        return Axis(name, levels, tuple((p, 1.0) for p in FRICTION))
    return Axis(name, levels, ((name, 1.0),), absolute=key == "values")


def parse_grid(doc: Any, plant: Mapping[str, Param]) -> tuple[GridBlock, ...]:
    """Check the ``grid`` list of a spec (the module docstring's form) and return its blocks."""
    if not isinstance(doc, list) or not doc or not all(isinstance(b, dict) for b in doc):
        raise GridError("grid: expected one or more [[grid]] tables")
    blocks = []
    for i, block in enumerate(doc):
        at = f"grid[{i}]"
        axes_doc = {k: v for k, v in block.items() if k != "label"}
        if not axes_doc:
            raise GridError(f"{at}: no axis (a plant parameter, plant_gain or friction)")
        axes = tuple(_axis(str(name), d, plant, at) for name, d in axes_doc.items())
        named = [p for a in axes for p in a.parameters]
        twice = sorted({p for p in named if named.count(p) > 1})
        if twice:
            raise GridError(f"{at}: two axes set {twice[0]}")
        label = block.get("label", " x ".join(a.name for a in axes))
        if not isinstance(label, str) or not label.strip():
            raise GridError(f"{at}: label must be a non-empty string")
        blocks.append(GridBlock(label, axes))
    labels = [b.label for b in blocks]
    if len(set(labels)) != len(labels):
        raise GridError("grid: two blocks have the same label; give each its own label")
    return tuple(blocks)
