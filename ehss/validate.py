"""``ehss validate``: simulate one FMU with fmpy and check it against reference results.

Reference results are in the FMI cross-check style (``ehss.reference``): ``<Model>_ref.csv``
(quoted header, time first), ``<Model>_in.csv`` (the inputs) and ``<Model>_ref.opt``
(StartTime, StopTime, StepSize, RelTol). By default the files the FMU ships in
``documentation/reference/`` are used.

Pass criterion (the cross-check rule, simplified to one fixed band): for each variable of the
reference, a band of +-10 % of the reference signal's range (max - min) around it; the
simulated signal, interpolated onto the reference times, passes when at most 10 % of those
samples lie outside the band. A constant reference gets +-10 % of its magnitude (or 1e-12 if it
is zero).
"""

from __future__ import annotations

import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ehss.fmi_values import fmi_integer_problem

BAND = 0.1  # band half-width, fraction of the reference signal's range
MAX_OUTSIDE = 0.1  # fraction of samples allowed outside the band
FOLDER = "documentation/reference"  # where an FMU ships its reference results


class ValidationError(RuntimeError):
    """The FMU or its reference files cannot be read or simulated."""


@dataclass(frozen=True)
class VariableCheck:
    """One variable's comparison: fraction of samples outside the band of half-width ``band``."""

    name: str
    outside: float
    band: float
    max_error: float

    @property
    def passed(self) -> bool:
        return self.outside <= MAX_OUTSIDE

    def line(self) -> str:
        verdict = "pass" if self.passed else "FAIL"
        return (
            f"{verdict}  {self.name}: {100 * self.outside:.1f} % of samples outside the band "
            f"+-{self.band:.4g} (max |error| {self.max_error:.4g})"
        )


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
    from fmpy.util import read_csv as fmpy_read_csv

    try:
        data = fmpy_read_csv(str(path))
    except (OSError, ValueError, IndexError) as err:
        raise ValidationError(f"{path}: not a readable CSV ({err})") from None
    if not data.dtype.names or data.dtype.names[0] != "time" or len(data) < 2:
        raise ValidationError(f"{path}: expected a first column 'time' and at least two rows")
    return data


def check_signal(name: str, t: np.ndarray, y: np.ndarray, t_ref: np.ndarray, y_ref: np.ndarray):
    """The band check of one variable (module docstring)."""
    y_at = np.interp(t_ref, t, y)
    span = float(np.max(y_ref) - np.min(y_ref))
    band = BAND * span if span > 0 else BAND * float(np.max(np.abs(y_ref))) or 1e-12
    error = np.abs(y_at - y_ref)
    outside = np.count_nonzero(~(error <= band)) / len(y_ref)  # NaN counts as outside
    return VariableCheck(name, float(outside), band, float(np.max(error)))


def shipped_files(fmu: Path, folder: Path) -> dict[str, Path]:
    """The FMU's shipped reference files extracted into ``folder``, by suffix (``_ref.csv``,
    ``_in.csv``, ``_ref.opt``; those it does not ship are absent)."""
    from fmpy import read_model_description

    model = read_model_description(str(fmu)).coSimulation.modelIdentifier
    found = {}
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
        for suffix in ("_ref.csv", "_in.csv", "_ref.opt"):
            member = f"{FOLDER}/{model}{suffix}"
            if member in names:
                target = folder / f"{model}{suffix}"
                target.write_bytes(z.read(member))
                found[suffix] = target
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


def validate_fmu(
    fmu: Path,
    inputs: Path | None = None,
    reference: Path | None = None,
    start_values: Mapping[str, Any] | None = None,
) -> list[VariableCheck]:
    """Simulate ``fmu`` on ``inputs`` and check every variable of ``reference``. Defaults: the
    files the FMU ships; a given reference brings its siblings ``<Model>_in.csv`` (if no inputs
    are given) and ``<Model>_ref.opt`` (else the shipped one)."""
    fmu = Path(fmu)
    if not fmu.is_file():
        raise ValidationError(f"{fmu}: no such FMU")
    for given in (inputs, reference):
        if given is not None and not Path(given).is_file():
            raise ValidationError(f"{given}: no such file")
    with tempfile.TemporaryDirectory(prefix="ehss_validate_") as tmp:
        files = shipped_files(fmu, Path(tmp))
        if reference is not None:
            stem = str(reference).removesuffix("_ref.csv")
            for suffix in ("_in.csv", "_ref.opt"):
                sibling = Path(stem + suffix)
                if sibling.is_file():
                    files[suffix] = sibling
            if inputs is None and not Path(stem + "_in.csv").is_file():
                files.pop("_in.csv", None)  # a reference of its own without inputs: none
            files["_ref.csv"] = Path(reference)
        if inputs is not None:
            files["_in.csv"] = Path(inputs)
        if "_ref.csv" not in files:
            raise ValidationError(f"{fmu.name} ships no {FOLDER}/*_ref.csv: pass --reference")
        if "_ref.opt" not in files:
            raise ValidationError(f"no _ref.opt beside {files['_ref.csv']} nor in {fmu.name}")
        _check_integers(fmu, start_values or {})
        ref = read_csv(files["_ref.csv"])
        opts = read_opt(files["_ref.opt"])
        signals = read_csv(files["_in.csv"]) if "_in.csv" in files else None
        names = list(ref.dtype.names[1:])
        result = simulate(fmu, signals, opts, names, start_values)
    missing = [n for n in names if n not in (result.dtype.names or ())]
    if missing:
        raise ValidationError(f"{fmu.name} has no variable(s) {', '.join(missing)}")
    return [check_signal(n, result["time"], result[n], ref["time"], ref[n]) for n in names]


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
