"""The spec of a robustness sweep (TOML or YAML) and the seeded draws of its samples.

A spec names the loops (controllers) and scenarios, whose packages are
``<loop>_<scenario>.ssp`` with the parameter set ``<scenario>`` (``ehss build``), the number of
samples, a seed, and a distribution for any plant parameter of ``PLANT_PARAMETERS``, or (a grid
study, ehss.studies.sweep_grid) ``[[grid]]`` blocks of levels in place of ``samples`` and the
random draws::

    loops = ["arc", "pid"]          # controllers of the catalogue (ehss.components.catalogue)
    scenarios = ["slow", "fast"]
    samples = 200
    seed = 2024
    stop = 20.0                     # optional: horizon [s] (default: the SSD's)
    step = 0.001                    # optional: communication step [s] (default: the SSD's)
    order = "gs"                    # optional: gs or jacobi, or a list: ["gs", "jacobi"]
    diverged_deg = 10.0             # optional: max |e1| above this counts as diverged

    [noise]                         # optional: measurement noise std. devs, seeded per sample
    theta = 1e-5                    # rad  (plant theta_noise)
    p_L = 1e4                       # Pa   (plant p_L_noise)

    [parameters]
    beta_e = { distribution = "uniform", relative = 0.3 }   # nominal +-30 %
    B = { distribution = "normal", relative = 0.1 }         # sigma = 10 % of nominal
    d_frequency = { distribution = "uniform", low = 2.0, high = 4.0 }
    tau_c0 = { distribution = "constant", value = 30.0 }

The nominal value of a parameter is the one the package's parameter set gives the plant, else
the table default. Seeds (numpy ``SeedSequence``): parameter ``name`` of sample ``i`` is drawn
from the stream ``SeedSequence(seed, spawn_key=(i, crc32(name)))`` and the plant's
``noise_seed`` of sample ``i`` is the first 31 bits of ``SeedSequence(seed, spawn_key=(i,
crc32("noise_seed")))``. So sample ``i`` is the same plant for every loop and scenario (paired
comparisons), and adding a parameter to a spec does not change the draws of the others. A normal
draw outside the parameter's domain is rejected and drawn again from the same stream; a uniform
or constant distribution must lie inside the domain, or the spec is rejected.

A grid spec has no ``samples`` (its samples are its distinct plants, ``SweepSpec.points``), its
``seed`` is optional (default 0: it only seeds the noise), and its ``[parameters]`` may only be
constants, applied at every point.
"""

from __future__ import annotations

import json
import math
import sys
import zlib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ehss.cosim.master import ORDERS
from ehss.files.names import plain_name_problem
from ehss.studies.sweep_grid import (
    GridBlock,
    GridError,
    Point,
    grid_parameters,
    grid_points,
    parse_grid,
)
from ehss.studies.sweep_grid import point_values as _point_values
from fmu_support.params import Param
from plant_fmu.parameters import PLANT_PARAMETERS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

DISTRIBUTIONS = ("uniform", "normal", "constant")
NOISE = {"theta": "theta_noise", "p_L": "p_L_noise"}  # [noise] key -> plant parameter
DERIVED = ("noise_seed",)  # plant parameters the sweep sets itself, per sample
DEFAULT_DIVERGED_DEG = 10.0
_MAX_REDRAWS = 1000
_TOP_KEYS = {
    "name",
    "loops",
    "scenarios",
    "samples",
    "seed",
    "stop",
    "step",
    "order",
    "diverged_deg",
    "noise",
    "parameters",
    "grid",
}
_DIST_KEYS = {
    "uniform": ({"relative"}, {"low", "high"}),
    "normal": ({"relative"}, {"sigma"}, {"mean", "sigma"}),
    "constant": ({"value"},),
}
_PLANT = {p.name: p for p in PLANT_PARAMETERS}


class SweepSpecError(ValueError):
    """A spec that cannot be run, with one line saying where and why."""


@dataclass(frozen=True)
class Distribution:
    """How one plant parameter is drawn: ``uniform`` on [low, high] or nominal (1 +- relative);
    ``normal`` with mean (default: nominal) and sigma, or sigma = relative * |nominal|;
    ``constant`` value."""

    name: str
    kind: str
    relative: float | None = None
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    sigma: float | None = None
    value: float | None = None

    def describe(self) -> str:
        """A short text of the distribution, e.g. ``uniform +-20 %``."""
        if self.kind == "constant":
            return f"constant {self.value:g}"
        if self.relative is not None:
            sign = "+-" if self.kind == "uniform" else "sigma "
            return f"{self.kind} {sign}{100 * self.relative:g} %"
        if self.kind == "uniform":
            return f"uniform [{self.low:g}, {self.high:g}]"
        mean = "nominal" if self.mean is None else f"{self.mean:g}"
        return f"normal mean {mean}, sigma {self.sigma:g}"

    def resolve(self, nominal: float) -> tuple[float, float]:
        """(a, b): [low, high] of a uniform, (mean, sigma) of a normal, (value, 0) of a constant."""
        if self.kind == "constant":
            return float(self.value), 0.0  # type: ignore[arg-type]
        if self.kind == "uniform":
            if self.relative is not None:
                half = self.relative * abs(nominal)
                return nominal - half, nominal + half
            return float(self.low), float(self.high)  # type: ignore[arg-type]
        mean = nominal if self.mean is None else self.mean
        sigma = self.sigma if self.sigma is not None else self.relative * abs(nominal)  # type: ignore[operator]
        return float(mean), float(sigma)


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, checked sweep spec (see the module docstring)."""

    loops: tuple[str, ...]
    scenarios: tuple[str, ...]
    samples: int
    seed: int
    parameters: tuple[Distribution, ...]
    name: str = "sweep"
    stop: float | None = None
    step: float | None = None
    orders: tuple[str, ...] = ("gs",)
    diverged_deg: float = DEFAULT_DIVERGED_DEG
    grid: tuple[GridBlock, ...] = ()
    source: str = field(default="", compare=False)

    @property
    def columns(self) -> tuple[str, ...]:
        """The plant parameters of a sample's row, in spec order (the grid's after the
        ``[parameters]``), then ``noise_seed``."""
        return (*(d.name for d in self.parameters), *grid_parameters(self.grid), *DERIVED)

    @property
    def points(self) -> tuple[Point, ...]:
        """A grid study's distinct plants (sample ``i`` is point ``i``); empty for draws."""
        return grid_points(self.grid)

    def to_dict(self) -> dict[str, Any]:
        """Plain data of the spec (for the sweep's ``spec.json`` and comparisons)."""
        doc = asdict(self)
        doc.pop("source")
        doc["parameters"] = [
            {k: v for k, v in asdict(d).items() if v is not None} for d in self.parameters
        ]
        return doc

    def fingerprint(self) -> str:
        """The spec's plain data as canonical JSON: equal for specs that sweep the same."""
        return json.dumps(self.to_dict(), sort_keys=True)


# -- reading ----------------------------------------------------------------------------------


def load_spec(
    path: Path, controllers: Mapping[str, Any], scenarios: Mapping[str, Any]
) -> SweepSpec:
    """Read and check the spec at ``path`` (``.toml``, ``.yaml`` or ``.yml``); ``controllers``
    and ``scenarios`` are the known loop and scenario names (the catalogue, ssp/packages.toml)."""
    path = Path(path)
    where = path.name
    if path.exists() and not path.is_file():  # a FIFO or a device would block the read
        raise SweepSpecError(f"{path}: not a regular file; a spec is a .toml, .yaml or .yml file")
    try:
        text = path.read_bytes()
    except OSError as err:
        raise SweepSpecError(f"{path}: cannot read the spec ({err.strerror})") from None
    if path.suffix.lower() in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:  # pragma: no cover - PyYAML comes with the sweep extra (dask)
            raise SweepSpecError(f"{where}: YAML specs need PyYAML (pip install pyyaml)") from None
        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError as err:
            line = getattr(getattr(err, "problem_mark", None), "line", None)
            at = f" (line {line + 1})" if line is not None else ""
            raise SweepSpecError(f"{where}: not valid YAML{at}") from None
    elif path.suffix.lower() == ".toml":
        try:
            doc = tomllib.loads(text.decode("utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
            raise SweepSpecError(f"{where}: not valid TOML: {err}") from None
    else:
        raise SweepSpecError(f"{where}: a spec is a .toml, .yaml or .yml file")
    if not isinstance(doc, dict):
        raise SweepSpecError(f"{where}: the spec must be a table of keys")
    spec = parse_spec(doc, controllers, scenarios, where=where)
    return SweepSpec(**{**spec.__dict__, "source": str(path)})


def _number(doc: Mapping[str, Any], key: str, where: str) -> float:
    value = doc[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        hint = " (YAML reads 1e4 as text: write 1.0e+4)" if isinstance(value, str) else ""
        raise SweepSpecError(f"{where}: {key} = {value!r} is not a finite number{hint}")
    return float(value)


def _whole(doc: Mapping[str, Any], key: str, where: str, lowest: int) -> int:
    value = doc[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < lowest:
        raise SweepSpecError(f"{where}: {key} = {value!r} must be a whole number >= {lowest}")
    return value


def _names(
    doc: Mapping[str, Any], key: str, known: Mapping[str, Any], where: str
) -> tuple[str, ...]:
    value = doc.get(key)
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise SweepSpecError(f"{where}: {key} must be a non-empty list of names")
    for name in value:
        if name not in known:
            raise SweepSpecError(f"{where}: {key}: unknown '{name}' (known: {', '.join(known)})")
    if len(set(value)) != len(value):
        raise SweepSpecError(f"{where}: {key} names one twice")
    return tuple(value)


def _distribution(name: str, doc: Any, where: str) -> Distribution:
    at = f"{where}: parameters.{name}"
    if name in DERIVED:
        raise SweepSpecError(f"{at}: set by the sweep itself per sample (from the seed)")
    if name not in _PLANT:
        raise SweepSpecError(
            f"{at}: not a plant parameter (known: {', '.join(p.name for p in PLANT_PARAMETERS)})"
        )
    if _PLANT[name].integer:  # pragma: no cover - the table's only integer is noise_seed
        raise SweepSpecError(f"{at}: an integer parameter cannot be swept")
    if not isinstance(doc, dict):
        raise SweepSpecError(f"{at}: expected a table with a distribution key")
    kind = doc.get("distribution")
    if kind not in DISTRIBUTIONS:
        raise SweepSpecError(
            f"{at}: distribution {kind!r} is not one of {', '.join(DISTRIBUTIONS)}"
        )
    keys = set(doc) - {"distribution"}
    forms = _DIST_KEYS[kind]
    if keys not in [set(f) for f in forms]:
        wanted = " or ".join("+".join(sorted(f)) for f in forms)
        got = ", ".join(sorted(keys)) or "nothing"
        raise SweepSpecError(f"{at}: a {kind} distribution takes {wanted} (got {got})")
    values = {k: _number(doc, k, at) for k in keys}
    dist = Distribution(name, kind, **values)
    if dist.relative is not None and not dist.relative > 0:
        raise SweepSpecError(f"{at}: relative = {dist.relative!r} must be > 0")
    if dist.sigma is not None and not dist.sigma > 0:
        raise SweepSpecError(f"{at}: sigma = {dist.sigma!r} must be > 0")
    if dist.low is not None and not dist.low < dist.high:  # type: ignore[operator]
        raise SweepSpecError(f"{at}: low = {dist.low!r} must be below high = {dist.high!r}")
    return dist


def parse_spec(
    doc: Mapping[str, Any],
    controllers: Mapping[str, Any],
    scenarios: Mapping[str, Any],
    where: str = "spec",
) -> SweepSpec:
    """Check a spec's plain data (the module docstring's keys) and return the ``SweepSpec``."""
    unknown = sorted(set(doc) - _TOP_KEYS)
    if unknown:
        raise SweepSpecError(
            f"{where}: unknown key '{unknown[0]}' (keys: {', '.join(sorted(_TOP_KEYS))})"
        )
    gridded = "grid" in doc
    for key in ("loops", "scenarios") + (() if gridded else ("samples", "seed")):
        if key not in doc:
            raise SweepSpecError(f"{where}: missing key '{key}'")
    if gridded and "samples" in doc:
        raise SweepSpecError(f"{where}: samples: a grid runs each of its plants once; drop it")
    kwargs: dict[str, Any] = {
        "loops": _names(doc, "loops", controllers, where),
        "scenarios": _names(doc, "scenarios", scenarios, where),
        "seed": _whole(doc, "seed", where, 0) if "seed" in doc else 0,
    }
    if gridded:
        try:
            kwargs["grid"] = parse_grid(doc["grid"], _PLANT)
        except GridError as err:
            raise SweepSpecError(f"{where}: {err}") from None
        kwargs["samples"] = len(grid_points(kwargs["grid"]))
    else:
        kwargs["samples"] = _whole(doc, "samples", where, 1)
    if "name" in doc:
        if not isinstance(doc["name"], str) or not doc["name"].strip():
            raise SweepSpecError(f"{where}: name must be a non-empty string")
        problem = plain_name_problem(doc["name"])
        if problem is not None:  # it names the folder results/sweeps/<name>
            raise SweepSpecError(f"{where}: name = {doc['name']!r} {problem}")
        kwargs["name"] = doc["name"]
    for key in ("stop", "step", "diverged_deg"):
        if key in doc:
            kwargs[key] = _number(doc, key, where)
            if not kwargs[key] > 0:
                raise SweepSpecError(f"{where}: {key} = {doc[key]!r} must be > 0")
    if "stop" in kwargs and "step" in kwargs:  # the master refuses a stop off its step grid
        steps = kwargs["stop"] / kwargs["step"]
        if abs(steps - round(steps)) > 1e-6:
            raise SweepSpecError(
                f"{where}: stop = {doc['stop']!r} is {steps:.6g} steps of {doc['step']!r}, "
                "not a whole number"
            )
    if "order" in doc:
        orders = doc["order"] if isinstance(doc["order"], list) else [doc["order"]]
        for order in orders or [None]:
            if order not in ORDERS:
                raise SweepSpecError(f"{where}: order {order!r} is not one of {', '.join(ORDERS)}")
        if len(set(orders)) != len(orders):
            raise SweepSpecError(f"{where}: order names one twice")
        kwargs["orders"] = tuple(orders)
    params = doc.get("parameters", {})
    if not isinstance(params, dict):
        raise SweepSpecError(f"{where}: parameters must be a table of parameter = distribution")
    dists = [_distribution(str(name), d, where) for name, d in params.items()]
    noise = doc.get("noise", {})
    if not isinstance(noise, dict):
        raise SweepSpecError(f"{where}: noise must be a table (theta = sigma, p_L = sigma)")
    for key in noise:
        if key not in NOISE:
            raise SweepSpecError(f"{where}: noise.{key}: unknown (known: {', '.join(NOISE)})")
        sigma = _number(noise, key, f"{where}: noise")
        if sigma < 0:
            raise SweepSpecError(f"{where}: noise.{key} = {sigma!r} must be >= 0")
        if NOISE[key] in params:
            raise SweepSpecError(f"{where}: noise.{key} and parameters.{NOISE[key]} both set it")
        dists.append(Distribution(NOISE[key], "constant", value=sigma))
    for d in dists if gridded else ():
        if d.kind != "constant":
            raise SweepSpecError(
                f"{where}: parameters.{d.name}: a grid spec takes constants only (put levels "
                "in a [[grid]] block)"
            )
        if d.name in grid_parameters(kwargs["grid"]):
            raise SweepSpecError(f"{where}: parameters.{d.name} is also set by the grid")
    return SweepSpec(parameters=tuple(dists), **kwargs)


# -- checking against the nominal plant and drawing ------------------------------------------


def _domain(p: Param) -> str:
    lo = "(" if p.lower_open or math.isinf(p.lower) else "["
    hi = ")" if p.upper_open or math.isinf(p.upper) else "]"
    return f"{lo}{p.lower:g}, {p.upper:g}{hi}"


def check_support(spec: SweepSpec, nominal: Mapping[str, float], where: str) -> None:
    """Reject a distribution that a nominal plant (``where``: which) makes impossible: a
    relative spread of a zero nominal, a uniform or constant outside the domain, a normal whose
    mean is outside it."""
    for d in spec.parameters:
        p = _PLANT[d.name]
        origin = f"{Path(spec.source).name}: " if spec.source else ""
        at = f"{origin}parameters.{d.name} ({where})"
        if d.relative is not None and nominal[d.name] == 0:
            raise SweepSpecError(f"{at}: a relative spread of a zero nominal; give absolute values")
        a, b = d.resolve(nominal[d.name])
        ends = (a, b) if d.kind == "uniform" else (a,)
        for v in ends:
            if p.domain_error(v):
                shown = f"[{a:g}, {b:g}]" if d.kind == "uniform" else f"{a:g}"
                what = "mean" if d.kind == "normal" else d.kind
                raise SweepSpecError(
                    f"{at}: {what} {shown} leaves the domain {_domain(p)} {p.unit}"
                )
    names = grid_parameters(spec.grid)
    for i, point in enumerate(spec.points):
        for name, v in _point_values(point, names, nominal).items():
            p = _PLANT[name]
            if p.domain_error(v):
                origin = f"{Path(spec.source).name}: " if spec.source else ""
                raise SweepSpecError(
                    f"{origin}grid point {i} ({where}): {name} = {v:g} leaves the domain "
                    f"{_domain(p)} {p.unit}"
                )


def _stream(seed: int, index: int, name: str) -> np.random.Generator:
    key = zlib.crc32(name.encode("utf-8"))
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index, key)))


def noise_seed(seed: int, index: int) -> int:
    """The plant's ``noise_seed`` of sample ``index``: 31 bits of its own SeedSequence."""
    key = zlib.crc32(b"noise_seed")
    state = np.random.SeedSequence(seed, spawn_key=(index, key)).generate_state(1, np.uint32)
    return int(state[0]) & 0x7FFFFFFF


def draw(spec: SweepSpec, index: int, nominal: Mapping[str, float]) -> dict[str, float]:
    """The plant parameters of sample ``index`` (spec order, then ``noise_seed``): drawn, or
    for a grid study the constants and the values of point ``index``."""
    values: dict[str, float] = {}
    for d in spec.parameters:
        a, b = d.resolve(nominal[d.name])
        if d.kind == "constant":
            values[d.name] = a
            continue
        rng = _stream(spec.seed, index, d.name)
        for _ in range(_MAX_REDRAWS):
            v = float(rng.uniform(a, b) if d.kind == "uniform" else rng.normal(a, b))
            if _PLANT[d.name].domain_error(v) is None:
                break
        else:
            raise SweepSpecError(
                f"parameters.{d.name}: {_MAX_REDRAWS} normal draws all left the domain "
                f"{_domain(_PLANT[d.name])}; narrow the distribution"
            )
        values[d.name] = v
    if spec.grid:
        names = grid_parameters(spec.grid)
        values.update(_point_values(spec.points[index], names, nominal))
    values["noise_seed"] = noise_seed(spec.seed, index)
    return values
