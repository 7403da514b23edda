"""The legitimate spread of an FMU's result on its reference inputs, and the default band of
``ehss validate`` derived from it (``<Model>_tol.csv``).

The same FMU on the same inputs is run in every way a correct installation may differ
(``VARIANTS``): the other hosts (libcosim, ecos's engine; ``ehss.cosim.validate_hosts``), for an FMU
with an integrator (a ``rel_tol``: the plant) that integrator at a tenth of its ``rel_tol`` and
the communication step halved with each input held over the reference's step (a continuous
model gives the same result at any step; a sampled-data controller's step is its sample time, so
it is not varied), and the inputs moved by one
unit in the last place, alternately up and down, which stands for the roundoff of another numpy
version, libm or CPU (the sgn-based differentiators and the sgn friction turn a last-bit
difference into a visible one). The spread of a variable is its largest deviation from the
reference over all variants; its default band is ``FACTOR`` times that.

``ehss validate FMU --spread`` prints it; ``ehss reference --update`` writes ``_tol.csv`` with
the references, so the band follows the FMUs whenever their references are regenerated.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ehss.cosim.validate import ValidationError, read_csv, read_opt, reference_files, simulate
from ehss.files.atomic import write_text

FACTOR = 4.0  # default band / measured spread (docs/hosts.md: the margins it leaves)
INTEGRATOR = "rel_tol"  # a parameter that, if the FMU has it, is varied to a tenth
VARIANTS = ("fmpy", "libcosim", "ecospy", "rel_tol/10", "step/2", "roundoff")


@dataclass
class Spread:
    """Per variant, per variable: max |result - reference|; the reference's peak |value|;
    variants that could not run, why."""

    names: list[str]
    peak: dict[str, float]
    deviation: dict[str, dict[str, float]]
    skipped: dict[str, str]

    def of(self, name: str) -> float:
        return max((d[name] for d in self.deviation.values()), default=0.0)

    def band(self) -> dict[str, float]:
        """The default atol of each variable: ``FACTOR`` x its spread."""
        return {n: FACTOR * self.of(n) for n in self.names}

    def table(self) -> str:
        variants = list(self.deviation)
        head = ["variable", "peak", *variants, "spread", "band (atol)", "band / peak"]
        rows = [head, ["---"] * len(head)]
        for n in self.names:
            peak = self.peak[n]
            ratio = f"{FACTOR * self.of(n) / peak:.2g}" if peak else "-"
            cells = [f"{self.deviation[v][n]:.3g}" for v in variants]
            band = f"{FACTOR * self.of(n):.3g}"
            rows.append([n, f"{peak:.4g}", *cells, f"{self.of(n):.3g}", band, ratio])
        lines = ["| " + " | ".join(r) + " |" for r in rows]
        lines += [f"({v}: not run, {why})" for v, why in self.skipped.items()]
        return "\n".join(lines)


def _roundoff(inputs: np.ndarray | None) -> np.ndarray | None:
    """The inputs moved one unit in the last place, up at even rows and down at odd ones."""
    if inputs is None:
        return None
    out = inputs.copy()
    up = np.arange(len(out)) % 2 == 0
    for name in out.dtype.names[1:]:
        x = np.asarray(out[name], dtype=float)
        out[name] = np.where(up, np.nextafter(x, np.inf), np.nextafter(x, -np.inf))
    return out


def held(inputs: np.ndarray | None) -> np.ndarray | None:
    """The inputs as a zero-order hold: each sample kept until the next one (every inner time
    twice, the old value then the new one, which fmpy reads as a step)."""
    if inputs is None:
        return None
    out = np.empty(2 * len(inputs) - 1, dtype=inputs.dtype)
    out["time"] = np.repeat(inputs["time"], 2)[1:]
    for name in inputs.dtype.names[1:]:
        out[name] = np.repeat(inputs[name], 2)[:-1]
    return out


def _start_values(fmu: Path) -> dict[str, float]:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    return {v.name: float(v.start) for v in md.modelVariables if v.start is not None}


def measure(
    fmu: Path,
    reference: Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> Spread:
    """Run ``fmu`` in every variant on the inputs of ``reference`` (default: its shipped files)
    and measure each variable's deviation from the reference."""
    from ehss.cosim.validate_hosts import run_on

    fmu = Path(fmu)
    if not fmu.is_file():
        raise ValidationError(f"{fmu}: no such FMU")
    with tempfile.TemporaryDirectory(prefix="ehss_spread_") as tmp:
        files = reference_files(fmu, Path(tmp), reference=reference)
        ref = read_csv(files["_ref.csv"])
        opts = read_opt(files["_ref.opt"])
        inputs = read_csv(files["_in.csv"]) if "_in.csv" in files else None
    names = list(ref.dtype.names[1:])
    starts = _start_values(fmu)
    deviation: dict[str, dict[str, float]] = {}
    skipped: dict[str, str] = {}
    for variant in VARIANTS:
        if progress:
            progress(f"spread: {fmu.name} {variant}")
        try:
            if variant in ("fmpy", "libcosim", "ecospy"):
                run = run_on(variant, fmu, inputs, opts, names)
            elif variant == "rel_tol/10":
                if INTEGRATOR not in starts:
                    skipped[variant] = f"{fmu.name} has no {INTEGRATOR}"
                    continue
                run = simulate(fmu, inputs, opts, names, {INTEGRATOR: starts[INTEGRATOR] / 10})
            elif variant == "step/2":
                if INTEGRATOR not in starts:
                    skipped[variant] = f"{fmu.name} is sampled-data (no {INTEGRATOR})"
                    continue
                half = dict(opts) | {"StepSize": opts["StepSize"] / 2}
                run = simulate(fmu, held(inputs), half, names)[::2]
            else:
                run = simulate(fmu, _roundoff(inputs), opts, names)
        except (ImportError, OSError) as err:  # a host that is not installed here
            skipped[variant] = f"{type(err).__name__}: {err}"
            continue
        except ValidationError:
            raise
        except Exception as err:  # noqa: BLE001 - a host's own failure is reported as one line
            raise ValidationError(f"spread: {variant} run of {fmu.name} failed: {err}") from None
        deviation[variant] = {
            n: float(np.max(np.abs(np.interp(ref["time"], run["time"], run[n]) - ref[n])))
            for n in names
        }
    peak = {n: float(np.max(np.abs(ref[n]))) for n in names}
    return Spread(names, peak, deviation, skipped)


def write_tolerances(path: Path, spread: Spread) -> Path:
    """``<Model>_tol.csv``: per variable its default atol, the spread it comes from, the peak."""
    lines = ['"variable","atol","spread","peak"']
    band = spread.band()
    lines += [f'"{n}",{band[n]:.6g},{spread.of(n):.6g},{spread.peak[n]:.6g}' for n in spread.names]
    return write_text("\n".join(lines) + "\n", Path(path))
