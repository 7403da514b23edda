"""What the default band of ``ehss validate`` catches and what it lets pass (docs/hosts.md,
"Validation").

Prints two tables for the FMUs in ``--fmus`` against their shipped references:

1. perturbations: each plant parameter of Table 1 and the ARC's lam, k, eta1, eta2 changed by
   ``--change`` (default 1 %), the verdict under the default band, how many variables fail and
   the largest ratio max |error| / band (above 1: outside);
2. host changes: the same FMU on the same inputs in libcosim and ecos's engine, recorded every
   step and every second step (a 2 ms output interval), the plant at a 0.5 ms and a 0.25 ms
   communication step with its input held, its rel_tol at a tenth and at ten times its default,
   and, with ``--python``, in another
   interpreter (e.g. a virtual environment with another numpy and fmpy), each with its verdict
   and largest ratio.

    .venv/bin/python scripts/validation_study.py
    .venv/bin/python scripts/validation_study.py --python /path/to/other/venv/bin/python
    .venv/bin/python scripts/validation_study.py --models ArcController --parameters lam
    .venv/bin/python scripts/validation_study.py --plant-steps

``--plant-steps`` prints only the plant, its input held, at steps of 1 to 1/8 ms and rel_tol 1e-6
and 1e-7 against its converged solution (1 ms, rel_tol 1e-10).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from fmpy import read_model_description

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from study_runner import study_parser  # noqa: E402

from ehss.components.reference import REFERENCE_DIR  # noqa: E402
from ehss.cosim.validate import (  # noqa: E402
    Tolerance,
    VariableCheck,
    read_csv,
    read_opt,
    simulate,
    validate_fmu,
)
from ehss.cosim.validate_hosts import run_on  # noqa: E402
from ehss.cosim.validate_spread import held  # noqa: E402
from ehss.files.crosscheck import write_csv  # noqa: E402

PARAMETERS = {
    "EhssPlant": (
        "J",
        "B",
        "D_m",
        "beta_e",
        "k_t",
        "tau_c0",
        "tau_s0",
        "omega_s",
        "c_1",
        "c_2",
        "c_3",
        "P_s",
        "V_t",
    ),  # fmt: skip
    "ArcController": ("lam", "k", "eta1", "eta2"),
}
OTHER_PYTHON = r"""
import sys, numpy, fmpy
from pathlib import Path
from ehss.cosim.validate import read_csv, read_opt, simulate
fmu, inputs, opt, out, *names = sys.argv[1:]
run = simulate(Path(fmu), read_csv(Path(inputs)), read_opt(Path(opt)), names)
cols = ("time", *names)
rows = [",".join(repr(float(run[n][k])) for n in cols) for k in range(len(run))]
Path(out).write_text(",".join(f'"{n}"' for n in cols) + "\n" + "\n".join(rows) + "\n")
print(f"numpy {numpy.__version__}, fmpy {fmpy.__version__}, Python {sys.version.split()[0]}")
"""


def worst(checks: list[VariableCheck]) -> tuple[str, float]:
    """The variable farthest outside (or nearest to leaving) its band, and that ratio."""
    ratios = {c.name: (c.max_error / c.band if c.band else float("inf") * c.max_error or 0.0)
              for c in checks}  # fmt: skip
    name = max(ratios, key=ratios.__getitem__)
    return name, ratios[name]


MAIN = {"EhssPlant": "theta", "ArcController": "u"}  # the variable a user looks at first


def row(label: str, checks: list[VariableCheck], model: str) -> str:
    name, ratio = worst(checks)
    failing = sum(not c.passed for c in checks)
    verdict = "FAIL" if failing else "pass"
    main = next(c for c in checks if c.name == MAIN[model])
    cells = [label, verdict, f"{failing} of {len(checks)}", name, f"{ratio:.3g}",
             f"{main.max_error / main.band:.3g}"]  # fmt: skip
    return "| " + " | ".join(cells) + " |"


def perturbations(fmus: Path, model: str, names: list[str], change: float) -> list[str]:
    fmu = fmus / f"{model}.fmu"
    starts = {v.name: v.start for v in read_model_description(str(fmu)).modelVariables}
    lines = []
    for name in names:
        value = float(starts[name]) * (1 + change)
        if value == float(starts[name]):
            lines.append(
                f"| {model} {name} = {value:g} | no change: its default is 0 | - | - | - |"
            )
            continue
        checks = validate_fmu(fmu, start_values={name: value}, tolerance=Tolerance())
        lines.append(row(f"{model} {name} = {value:.6g}", checks, model))
    return lines


def host_changes(fmus: Path, model: str, python: str | None) -> list[str]:
    fmu = fmus / f"{model}.fmu"
    ref = read_csv(REFERENCE_DIR / f"{model}_ref.csv")
    names = list(ref.dtype.names[1:])
    inputs = REFERENCE_DIR / f"{model}_in.csv"
    opts = read_opt(REFERENCE_DIR / f"{model}_ref.opt")
    lines = []
    with tempfile.TemporaryDirectory(prefix="validation_study_") as tmp:
        cases = [("libcosim", 1), ("ecospy", 1), ("libcosim", 2), ("fmpy", 2)]
        for host, every in cases:
            run = run_on(host, fmu, read_csv(inputs), opts, names)
            csv = Path(tmp) / f"{host}_{every}.csv"
            write_csv(csv, {n: run[n][::every] for n in ("time", *names)}, digits=None)
            checks = validate_fmu(fmu, result=csv)
            lines.append(row(f"{model} in {host}, output every {every} ms", checks, model))
        starts = {v.name: v.start for v in read_model_description(str(fmu)).modelVariables}
        if "rel_tol" in starts:  # a continuous model: other communication steps, inputs held
            for divisor in (2, 4):
                step = opts["StepSize"] / divisor
                run = simulate(fmu, held(read_csv(inputs)), dict(opts) | {"StepSize": step}, names)
                csv = Path(tmp) / f"step_{divisor}.csv"
                write_csv(csv, {n: run[n] for n in ("time", *names)}, digits=None)
                label = f"{model} at a {step * 1e3:g} ms step, inputs held"
                lines.append(row(label, validate_fmu(fmu, result=csv), model))
            default = float(starts["rel_tol"])
            for rel_tol in (default / 10, default * 10):
                checks = validate_fmu(fmu, start_values={"rel_tol": rel_tol})
                label = f"{model} rel_tol = {rel_tol:g} (default {default:g})"
                lines.append(row(label, checks, model))
        if python:
            csv = Path(tmp) / "other_python.csv"
            opt = REFERENCE_DIR / f"{model}_ref.opt"
            args = [python, "-c", OTHER_PYTHON, str(fmu), str(inputs), str(opt), str(csv), *names]
            env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
            proc = subprocess.run(args, env=env, capture_output=True, text=True, check=False)
            if proc.returncode:
                raise SystemExit(f"{python}: {proc.stderr.strip().splitlines()[-1]}")
            label = f"{model} in fmpy with {proc.stdout.strip()}"
            lines.append(row(label, validate_fmu(fmu, result=csv), model))
    return lines


def plant_steps(fmus: Path) -> list[str]:
    """The plant, input held, at 1, 1/2, 1/4, 1/8 ms steps and rel_tol 1e-6, 1e-7, against the
    converged solution (1 ms, rel_tol 1e-10): max |error| of omega (with its time) and theta."""
    fmu = fmus / "EhssPlant.fmu"
    inputs = held(read_csv(REFERENCE_DIR / "EhssPlant_in.csv"))
    opts = read_opt(REFERENCE_DIR / "EhssPlant_ref.opt")
    names = ["theta", "omega"]
    converged = simulate(fmu, inputs, opts, names, {"rel_tol": 1e-10})
    head = [
        "step [ms]",
        "rel_tol",
        "omega: max error [rad/s]",
        "at t [s]",
        "theta: max error [rad]",
    ]
    lines = ["| " + " | ".join(head) + " |", "| --- " * len(head) + "|"]
    for divisor in (1, 2, 4, 8):
        for rel_tol in (1e-6, 1e-7):
            step = dict(opts) | {"StepSize": opts["StepSize"] / divisor}
            run = simulate(fmu, inputs, step, names, {"rel_tol": rel_tol})[::divisor]
            omega = np.abs(run["omega"] - converged["omega"])
            theta = float(np.max(np.abs(run["theta"] - converged["theta"])))
            k = int(np.argmax(omega))
            cells = [f"{1 / divisor:g}", f"{rel_tol:g}", f"{omega[k]:.3g}",
                     f"{converged['time'][k]:.3f}", f"{theta:.3g}"]  # fmt: skip
            lines.append("| " + " | ".join(cells) + " |")
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__)
    parser.add_argument("--fmus", default=str(ROOT / "fmus"), help="folder of the built FMUs")
    parser.add_argument("--models", nargs="+", default=list(PARAMETERS), choices=list(PARAMETERS))
    parser.add_argument("--parameters", nargs="+", help="only these (default: all of the model)")
    parser.add_argument("--change", type=float, default=0.01, help="relative change (0.01: 1 %%)")
    parser.add_argument("--python", help="also run in this interpreter (needs numpy and fmpy)")
    parser.add_argument("--no-hosts", action="store_true", help="only the perturbations")
    parser.add_argument(
        "--plant-steps", action="store_true", help="only the plant's step and rel_tol table"
    )
    args = parser.parse_args(argv)
    if args.plant_steps:
        print("\n".join(plant_steps(Path(args.fmus))))
        return
    head = ["run", "verdict", "failing", "worst variable", "its max error / band",
            "theta (plant) or u (ARC): max error / band"]  # fmt: skip
    print("| " + " | ".join(head) + " |\n" + "| --- " * len(head) + "|")
    fmus = Path(args.fmus)
    for model in args.models:
        names = [p for p in PARAMETERS[model] if not args.parameters or p in args.parameters]
        for line in perturbations(fmus, model, names, args.change):
            print(line)
    if not args.no_hosts:
        for model in args.models:
            for line in host_changes(fmus, model, args.python):
                print(line)


if __name__ == "__main__":
    main()
