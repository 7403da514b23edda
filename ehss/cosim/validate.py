"""``ehss validate``: simulate one FMU with fmpy (or take a host's result) and check it against
reference results.

Reference results are in the FMI cross-check style (``ehss.components.reference``):
``<Model>_ref.csv`` (quoted header, time first), ``<Model>_in.csv`` (the inputs) and
``<Model>_ref.opt`` (StartTime, StopTime, StepSize, RelTol), plus ``<Model>_tol.csv``, the default
band of each variable (``ehss.cosim.validate_spread``). By default the files the FMU ships in
``documentation/reference/`` are used.

Pass criterion (``Tolerance``): at every compared time t the result y(t) lies within
``atol + rtol |ref(s)|`` of ``ref(s)`` for some reference time s with |s - t| <= the time
tolerance (0: s = t). The result is compared at the samples of the coarser of the two grids
(``compared_samples``; the other side interpolated linearly, exact where the grids coincide), so
a result recorded at another output interval is compared where both have samples. Default band:
``atol`` from the shipped
``_tol.csv`` (a factor above the measured legitimate spread), ``rtol`` 0, no time tolerance;
without a ``_tol.csv``, ``FALLBACK_BAND`` of each variable's peak |ref|.

``--tube`` keeps the cross-tool criterion: a band of +-10 % of the reference's range (max - min;
of its magnitude if constant, 1e-12 if zero), passed when at most 10 % of the samples lie outside.
"""

from __future__ import annotations

import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ehss.cosim.fmi_values import fmi_integer_problem
from ehss.files import crosscheck

TUBE_BAND = 0.1  # --tube: band half-width, fraction of the reference signal's range
TUBE_MAX_OUTSIDE = 0.1  # --tube: fraction of samples allowed outside the band
FALLBACK_BAND = 1e-3  # default atol without a _tol.csv, fraction of the variable's peak |ref|
FOLDER = "documentation/reference"  # where an FMU ships its reference results
SUFFIXES = ("_ref.csv", "_in.csv", "_ref.opt", "_tol.csv")


class ValidationError(RuntimeError):
    """The FMU or its reference files cannot be read or simulated (bad input: exit 2)."""


@dataclass(frozen=True)
class Tolerance:
    """The band of the check: ``atol + rtol |ref|`` per variable (``atol``/``rtol`` by name,
    else ``default_atol``/``default_rtol``; an atol of None means the shipped or fallback one),
    and a time tolerance [s]. ``tube`` selects the cross-tool criterion instead."""

    atol: Mapping[str, float] = field(default_factory=dict)
    rtol: Mapping[str, float] = field(default_factory=dict)
    default_atol: float | None = None
    default_rtol: float = 0.0
    time_tolerance: float = 0.0
    tube: bool = False

    def band(
        self, name: str, shipped: Mapping[str, float], y_ref: np.ndarray
    ) -> tuple[float, float]:
        """(atol, rtol) of variable ``name``: given > shipped > fallback."""
        atol = self.atol.get(name, self.default_atol)
        if atol is None:
            atol = shipped.get(name)
        if atol is None:
            atol = FALLBACK_BAND * float(np.max(np.abs(y_ref)))
        return float(atol), float(self.rtol.get(name, self.default_rtol))


@dataclass(frozen=True)
class VariableCheck:
    """One variable's comparison: the largest error, its time and the band there, the fraction
    of compared samples outside the band, and the band's parameters."""

    name: str
    passed: bool
    max_error: float
    time: float
    band: float
    outside: float
    atol: float = 0.0
    rtol: float = 0.0
    time_tolerance: float = 0.0
    tube: bool = False
    samples: int = 0
    series: dict[str, np.ndarray] = field(default_factory=dict, repr=False, compare=False)

    def line(self) -> str:
        verdict = "pass" if self.passed else "FAIL"
        return (
            f"{verdict}  {self.name}: max |error| {self.max_error:.4g} at t = {self.time:.6g} s, "
            f"band +-{self.band:.4g} there; {100 * self.outside:.1f} % of {self.samples} samples "
            "outside"
        )

    def as_dict(self) -> dict[str, Any]:
        keys = ("name", "passed", "max_error", "time", "band", "outside", "samples", "atol", "rtol")
        out = {k: getattr(self, k) for k in keys}
        out["time_tolerance"] = self.time_tolerance
        out["criterion"] = "tube" if self.tube else "band"
        return out


def read_opt(path: Path) -> dict[str, float]:
    """A ``_ref.opt`` file: ``Key, value`` lines (StartTime, StopTime, StepSize, RelTol)."""
    opts: dict[str, float] = {}
    for number, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        key, sep, value = line.partition(",")
        try:
            opts[key.strip()] = float(value)
        except ValueError:
            raise ValidationError(
                f"{path}:{number}: expected 'Key, number', got {line!r}"
            ) from None
        if not sep:
            raise ValidationError(f"{path}:{number}: expected 'Key, number', got {line!r}")
    for key in ("StartTime", "StopTime", "StepSize"):
        if key not in opts:
            raise ValidationError(f"{path}: no {key}")
    return opts


def read_csv(path: Path) -> np.ndarray:
    """A cross-check CSV (quoted header, first column ``time``) as a structured array."""
    try:
        data = crosscheck.read_csv(path)
    except (OSError, ValueError, IndexError) as err:
        raise ValidationError(f"{path}: not a readable CSV ({err})") from None
    if not data.dtype.names or data.dtype.names[0] != "time" or len(data) < 2:
        raise ValidationError(f"{path}: expected a first column 'time' and at least two rows")
    return data


def _reference_at(t: np.ndarray, t_ref: np.ndarray, y_ref: np.ndarray) -> np.ndarray:
    return np.interp(t, t_ref, y_ref)


def compared_samples(
    t: np.ndarray, y: np.ndarray, t_ref: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The times a result is compared at, and its values there: the samples of the coarser of
    the two grids, so that neither side's linear interpolation enters the error. A result as
    coarse as the reference or coarser is compared at its own samples inside the reference's
    span; a finer one at the reference's times (exact where the grids coincide)."""
    if (
        len(t) > 1
        and len(t_ref) > 1
        and np.median(np.diff(t)) < np.median(np.diff(t_ref)) * (1 - 1e-9)
    ):
        return np.asarray(t_ref, float), np.interp(t_ref, t, y)
    inside = (t >= t_ref[0] - 1e-12) & (t <= t_ref[-1] + 1e-12)
    return t[inside], y[inside]


def check_signal(
    name: str,
    t: np.ndarray,
    y: np.ndarray,
    t_ref: np.ndarray,
    y_ref: np.ndarray,
    atol: float,
    rtol: float = 0.0,
    time_tolerance: float = 0.0,
) -> VariableCheck:
    """The band check of one variable (module docstring). The time tolerance shifts the
    reference by whole reference samples up to ``time_tolerance``; the reported error is, at
    each time, the smallest over those shifts."""
    t = np.asarray(t, float)
    slack = 0.5 * float(np.min(np.diff(t_ref))) if len(t_ref) > 1 else 0.0
    if not len(t) or t[0] > t_ref[0] + slack or t[-1] < t_ref[-1] - slack:
        span = f"[{t[0]:.6g}, {t[-1]:.6g}] s" if len(t) else "no time"
        raise ValidationError(
            f"{name}: the result covers {span}, the reference [{t_ref[0]:.6g}, {t_ref[-1]:.6g}] s"
        )
    t, y = compared_samples(t, np.asarray(y, float), t_ref)
    spacing = float(np.min(np.diff(t_ref))) if len(t_ref) > 1 else 0.0
    shifts = int(np.floor(time_tolerance / spacing + 1e-9)) if time_tolerance > 0 else 0
    best_error = np.full(len(t), np.inf)
    best_excess = np.full(len(t), np.inf)
    best_band = np.zeros(len(t))
    for m in range(-shifts, shifts + 1):
        s = np.clip(t + m * spacing, t_ref[0], t_ref[-1])
        ref = _reference_at(s, t_ref, y_ref)
        band = atol + rtol * np.abs(ref)
        error = np.abs(y - ref)
        excess = np.where(np.isnan(error), np.inf, error - band)
        better = excess < best_excess
        best_excess = np.where(better, excess, best_excess)
        best_error = np.where(better, error, best_error)
        best_band = np.where(better, band, best_band)
    best_error = np.where(np.isfinite(y), best_error, np.inf)  # NaN or inf is outside
    k = int(np.argmax(best_error))
    outside = np.count_nonzero(~(best_excess <= 0.0)) / len(t)
    return VariableCheck(
        name,
        passed=bool(outside == 0.0),
        max_error=float(best_error[k]),
        time=float(t[k]),
        band=float(best_band[k]),
        outside=float(outside),
        atol=float(atol),
        rtol=float(rtol),
        time_tolerance=float(time_tolerance),
        samples=len(t),
        series={
            "time": t,
            "result": y,
            "reference": _reference_at(t, t_ref, y_ref),
            "band": atol + rtol * np.abs(_reference_at(t, t_ref, y_ref)),
        },
    )


def check_tube(
    name: str, t: np.ndarray, y: np.ndarray, t_ref: np.ndarray, y_ref: np.ndarray
) -> VariableCheck:
    """The cross-tool tube (``--tube``, module docstring), on the reference's times."""
    y_at = np.interp(t_ref, t, y)
    span = float(np.max(y_ref) - np.min(y_ref))
    band = TUBE_BAND * span if span > 0 else TUBE_BAND * float(np.max(np.abs(y_ref))) or 1e-12
    error = np.abs(y_at - y_ref)
    outside = np.count_nonzero(~(error <= band)) / len(y_ref)  # NaN counts as outside
    k = int(np.argmax(np.where(np.isnan(error), np.inf, error)))
    return VariableCheck(
        name,
        passed=bool(outside <= TUBE_MAX_OUTSIDE),
        max_error=float(error[k]),
        time=float(t_ref[k]),
        band=band,
        outside=float(outside),
        atol=band,
        tube=True,
        samples=len(t_ref),
        series={
            "time": t_ref,
            "result": y_at,
            "reference": y_ref,
            "band": np.full(len(t_ref), band),
        },
    )


def read_tolerances(path: Path) -> dict[str, float]:
    """A ``_tol.csv``: quoted header ``"variable","atol",...``, one row per variable."""
    lines = [line for line in Path(path).read_text().splitlines() if line.strip()]
    header = [h.strip().strip('"') for h in lines[0].split(",")] if lines else []
    if header[:2] != ["variable", "atol"]:
        raise ValidationError(f'{path}: expected a header "variable","atol",...')
    atol = {}
    for number, line in enumerate(lines[1:], 2):
        cells = [c.strip().strip('"') for c in line.split(",")]
        try:
            atol[cells[0]] = float(cells[1])
        except (IndexError, ValueError):
            raise ValidationError(f"{path}:{number}: expected name,number, got {line!r}") from None
        if not atol[cells[0]] >= 0.0:
            raise ValidationError(f"{path}:{number}: atol must be >= 0, got {cells[1]!r}")
    return atol


def shipped_files(fmu: Path, folder: Path) -> dict[str, Path]:
    """The FMU's shipped reference files extracted into ``folder``, by suffix (``SUFFIXES``;
    those it does not ship are absent)."""
    from fmpy import read_model_description

    try:
        model = read_model_description(str(fmu)).coSimulation.modelIdentifier
        found = {}
        with zipfile.ZipFile(fmu) as z:
            names = set(z.namelist())
            for suffix in SUFFIXES:
                member = f"{FOLDER}/{model}{suffix}"
                if member in names:
                    target = folder / f"{model}{suffix}"
                    target.write_bytes(z.read(member))
                    found[suffix] = target
    except (OSError, zipfile.BadZipFile) as err:
        raise ValidationError(f"{fmu}: not a readable FMU ({err})") from None
    except Exception as err:  # fmpy raises plain Exceptions for a bad model description
        raise ValidationError(f"{fmu}: not an FMU ({err})") from None
    return found


def simulate(
    fmu: Path,
    inputs: np.ndarray | None,
    opts: Mapping[str, float],
    outputs: list[str],
    start_values: Mapping[str, Any] | None = None,
) -> np.ndarray:
    """fmpy.simulate_fmu of ``fmu`` with the reference's options (co-simulation, the
    communication step = StepSize)."""
    from fmpy import simulate_fmu

    try:
        return simulate_fmu(
            str(fmu),
            start_time=opts["StartTime"],
            stop_time=opts["StopTime"],
            output_interval=opts["StepSize"],
            relative_tolerance=opts.get("RelTol"),
            fmi_type="CoSimulation",
            input=inputs,
            output=outputs,
            start_values=dict(start_values or {}),
        )
    except Exception as err:  # fmpy raises plain Exceptions for FMI errors
        raise ValidationError(f"{fmu.name}: simulation failed: {err}") from None


def _check_integers(fmu: Path, start_values: Mapping[str, Any]) -> None:
    """Refuse a start value of an Integer variable that fmi2Integer cannot hold (fmpy would
    wrap it modulo 2**32)."""
    from fmpy import read_model_description

    types = {v.name: v.type for v in read_model_description(str(fmu)).modelVariables}
    for name, value in start_values.items():
        if types.get(name) in ("Integer", "Enumeration"):
            problem = fmi_integer_problem(value)
            if problem is not None:
                raise ValidationError(f"--start-values {name} {value!r} {problem}")


def reference_files(
    fmu: Path, folder: Path, inputs: Path | None = None, reference: Path | None = None
) -> dict[str, Path]:
    """The files of a check by suffix: the FMU's shipped ones (extracted into ``folder``), or a
    given ``reference`` with its siblings ``<Model>_in.csv`` (unless ``inputs`` is given),
    ``<Model>_tol.csv`` and ``<Model>_ref.opt`` (else the shipped one)."""
    files = shipped_files(fmu, folder)
    if reference is not None:
        stem = str(reference).removesuffix("_ref.csv")
        files.pop("_tol.csv", None)  # the shipped band belongs to the shipped reference
        files.pop("_in.csv", None)
        for suffix in ("_in.csv", "_ref.opt", "_tol.csv"):
            sibling = Path(stem + suffix)
            if sibling.is_file():
                files[suffix] = sibling
        files["_ref.csv"] = Path(reference)
    if inputs is not None:
        files["_in.csv"] = Path(inputs)
    if "_ref.csv" not in files:
        raise ValidationError(f"{fmu.name} ships no {FOLDER}/*_ref.csv: pass --reference")
    if "_ref.opt" not in files:
        raise ValidationError(f"no _ref.opt beside {files['_ref.csv']} nor in {fmu.name}")
    return files


def compare(
    result: np.ndarray, ref: np.ndarray, tolerance: Tolerance, shipped: Mapping[str, float]
) -> list[VariableCheck]:
    """Every variable of ``ref`` checked in ``result`` (both structured arrays, time first)."""
    names = list(ref.dtype.names[1:])
    unknown = sorted((set(tolerance.atol) | set(tolerance.rtol)) - set(names))
    if unknown:
        raise ValidationError(f"tolerance for {', '.join(unknown)}: not in the reference")
    missing = [n for n in names if n not in (result.dtype.names or ())]
    if missing:
        raise ValidationError(f"the result has no variable(s) {', '.join(missing)}")
    checks = []
    for n in names:
        t, y, t_ref, y_ref = result["time"], result[n], ref["time"], ref[n]
        if tolerance.tube:
            checks.append(check_tube(n, t, y, t_ref, y_ref))
            continue
        atol, rtol = tolerance.band(n, shipped, y_ref)
        checks.append(check_signal(n, t, y, t_ref, y_ref, atol, rtol, tolerance.time_tolerance))
    return checks


def validate_fmu(
    fmu: Path,
    inputs: Path | None = None,
    reference: Path | None = None,
    start_values: Mapping[str, Any] | None = None,
    tolerance: Tolerance | None = None,
    result: Path | None = None,
) -> list[VariableCheck]:
    """Simulate ``fmu`` on ``inputs`` (or read a host's ``result`` CSV) and check every variable
    of ``reference``. Defaults: the files the FMU ships (``reference_files``)."""
    fmu = Path(fmu)
    if not fmu.is_file():
        raise ValidationError(f"{fmu}: no such FMU")
    for given in (inputs, reference, result):
        if given is not None and not Path(given).is_file():
            raise ValidationError(f"{given}: no such file")
    tolerance = tolerance or Tolerance()
    with tempfile.TemporaryDirectory(prefix="ehss_validate_") as tmp:
        files = reference_files(fmu, Path(tmp), inputs, reference)
        _check_integers(fmu, start_values or {})
        ref = read_csv(files["_ref.csv"])
        opts = read_opt(files["_ref.opt"])
        shipped = read_tolerances(files["_tol.csv"]) if "_tol.csv" in files else {}
        names = list(ref.dtype.names[1:])
        if result is not None:
            run = read_csv(Path(result))
        else:
            signals = read_csv(files["_in.csv"]) if "_in.csv" in files else None
            run = simulate(fmu, signals, opts, names, start_values)
    return compare(run, ref, tolerance, shipped)


def parse_start_values(pairs: Sequence[str] | None) -> dict[str, float | str]:
    """``--start-values NAME VALUE [NAME VALUE ...]`` as fmpy's CLI takes them."""
    pairs = list(pairs or [])
    if len(pairs) % 2:
        raise ValidationError("--start-values: expected NAME VALUE pairs")
    values: dict[str, float | str] = {}
    for name, text in zip(pairs[::2], pairs[1::2], strict=True):
        try:
            values[name] = float(text)
        except ValueError:
            values[name] = text
    return values


def parse_tolerances(
    items: Sequence[str] | None, option: str
) -> tuple[dict[str, float], float | None]:
    """``--atol``/``--rtol`` values: ``NAME=VALUE`` per variable, or one ``VALUE`` for all."""
    per: dict[str, float] = {}
    default = None
    for item in items or ():
        name, eq, text = item.rpartition("=")
        try:
            value = float(text)
        except ValueError:
            raise ValidationError(f"{option} {item!r}: expected NAME=VALUE or VALUE") from None
        if not value >= 0.0 or not np.isfinite(value):
            raise ValidationError(f"{option} {item!r}: must be a finite number >= 0")
        if eq and not name:
            raise ValidationError(f"{option} {item!r}: empty variable name")
        if eq:
            per[name] = value
        else:
            default = value
    return per, default


def report(checks: Mapping[str, Sequence[VariableCheck]]) -> int:
    """Print one line per variable under each title, then PASS or FAIL; the exit status."""
    passed = True
    for title, items in checks.items():
        print(f"{title}:")
        for check in items:
            print(f"  {check.line()}")
            passed &= check.passed
    print("PASS" if passed else "FAIL")
    return 0 if passed else 1
