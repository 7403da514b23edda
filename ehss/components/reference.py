"""Reference results of every FMU, in the FMI cross-check style, and shipping them.

``reference/`` (committed) holds, per model identifier, ``<Model>_in.csv`` (its inputs),
``<Model>_ref.csv`` (its outputs, at most ``MAX_VARIABLES`` of them), ``<Model>_ref.opt`` and
``<Model>_tol.csv`` (the default band of ``ehss validate``).
``ehss build`` copies them into each FMU under ``documentation/reference/`` (``ship``) and
beside it. ``ehss reference --update`` regenerates them from built FMUs (``generate``):

1. a closed loop is recorded: our master, Gauss-Seidel, runs the FMU's ``reference_loop``
   (``<controller>_slow.ssp``; the plant's is the RBF-SMC loop) for ``STOP`` seconds;
2. its signals become the inputs: the plant gets the loop's u, a controller its loop's theta
   and p_L (``<Model>_in.csv``);
3. each FMU alone, at its default start values, is simulated on those inputs with
   ``fmpy.simulate_fmu`` (what ``ehss validate`` runs), and the outputs are ``<Model>_ref.csv``;
4. the FMU's legitimate spread around them is measured and its band written to
   ``<Model>_tol.csv`` (``ehss.cosim.validate_spread``).
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np

from ehss.components.catalogue import CONTROLLERS, PLANT, ROOT, models
from ehss.cosim.validate import FOLDER, SUFFIXES, VariableCheck, read_csv, simulate, validate_fmu
from ehss.cosim.validate_spread import measure, write_tolerances
from ehss.files.atomic import atomic_path, write_text
from ehss.files.crosscheck import write_csv

REFERENCE_DIR = ROOT / "reference"
START, STOP, STEP = 0.0, 2.0, 1e-3
REL_TOL = 1e-6  # written for the cross-check format; a co-simulation FMU steps at StepSize
MAX_VARIABLES = 9  # outputs per _ref.csv (with time: 10 columns)
# a controller reads the plant's measurements and its valve readback
_SENSORS = {"theta": "plant.theta", "p_L": "plant.p_L", "u_applied": "plant.u_applied"}
LOOPS = {  # which recorded loop drives each FMU: the SSP package, and its columns per input
    PLANT.model_identifier: (PLANT.reference_loop, {"u": "ctrl.u"}),
    **{c.model_identifier: (c.reference_loop, _SENSORS) for c in CONTROLLERS},
}


REF_DIGITS = 12  # significant digits of a _ref.csv (its inputs are written to the last bit)


def write_opt(path: Path) -> None:
    write_text(
        f"StartTime, {START!r}\nStopTime, {STOP!r}\nStepSize, {STEP!r}\nRelTol, {REL_TOL!r}\n",
        path,
    )


def _record_loop(ssp: Path) -> dict[str, np.ndarray]:
    from ehss.cosim.master import simulate_ssp

    result = simulate_ssp(ssp, order="gs", start=START, stop=STOP, step=STEP, quiet=True)
    return result.columns()


def _outputs(fmu: Path) -> list[str]:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    names = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    return names[:MAX_VARIABLES]


def generate(fmus: Path, dest: Path = REFERENCE_DIR) -> list[Path]:
    """Regenerate the reference files of every FMU in ``fmus`` (and its SSPs) into ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    loops: dict[str, dict[str, np.ndarray]] = {}
    written = []
    for spec in models():
        model = spec.model_identifier
        fmu = Path(fmus) / f"{model}.fmu"
        package, wiring = LOOPS[model]
        if package not in loops:
            loops[package] = _record_loop(Path(fmus) / f"{package}.ssp")
        loop = loops[package]
        inputs = dest / f"{model}_in.csv"
        # inputs to the last bit: the FMU alone then repeats its loop (sgn-based differentiators
        # turn a 12-digit input's rounding into 1e-4 V of u)
        columns = {"time": loop["time"], **{v: loop[c] for v, c in wiring.items()}}
        write_csv(inputs, columns, digits=None)
        opt = dest / f"{model}_ref.opt"
        write_opt(opt)
        names = _outputs(fmu)
        opts = {"StartTime": START, "StopTime": STOP, "StepSize": STEP, "RelTol": REL_TOL}
        result = simulate(fmu, read_csv(inputs), opts, names)  # from the file as shipped
        ref = dest / f"{model}_ref.csv"
        write_csv(ref, {"time": result["time"], **{n: result[n] for n in names}}, REF_DIGITS)
        tol = write_tolerances(dest / f"{model}_tol.csv", measure(fmu, ref))
        written += [inputs, ref, opt, tol]
    return written


def files_of(model: str, folder: Path = REFERENCE_DIR) -> list[Path]:
    """The committed reference files of ``model`` (empty if it has none)."""
    return [p for p in (folder / f"{model}{s}" for s in SUFFIXES) if p.is_file()]


def ship(fmu: Path, model: str, folder: Path = REFERENCE_DIR) -> list[Path]:
    """Put ``model``'s reference files into ``fmu`` under ``documentation/reference/`` (replacing
    any there) and beside it; returns the copies beside it."""
    files = files_of(model, folder)
    if not files:
        return []
    members = {f"{FOLDER}/{p.name}": p for p in files}
    with (
        atomic_path(fmu) as tmp,  # the permissions a new file gets (0644), not a temp file's
        zipfile.ZipFile(fmu) as src,
        zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst,
    ):
        for item in src.infolist():
            if item.filename not in members:
                dst.writestr(item, src.read(item.filename))
        for member, path in members.items():
            dst.write(path, member)
    copies = []
    for path in files:
        target = fmu.parent / path.name
        if target.resolve() != path.resolve():
            shutil.copyfile(path, target)
        copies.append(target)
    return copies


def update(fmus: Path, dest: Path = REFERENCE_DIR) -> list[Path]:
    """``generate`` from the FMUs in ``fmus``, then ship the new files into them."""
    written = generate(fmus, dest)
    for spec in models():
        ship(Path(fmus) / f"{spec.model_identifier}.fmu", spec.model_identifier, dest)
    return written


def check_all(fmus: Path, folder: Path = REFERENCE_DIR) -> dict[str, list[VariableCheck]]:
    """Every FMU in ``fmus`` validated against the committed references in ``folder``."""
    checks = {}
    for spec in models():
        model = spec.model_identifier
        ref = folder / f"{model}_ref.csv"
        checks[f"{model}.fmu vs {ref}"] = validate_fmu(Path(fmus) / f"{model}.fmu", reference=ref)
    return checks
