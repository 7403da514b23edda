"""The reproduction of the paper's section 5: every loop through its SSP package and our master.

``reproduce(out, fmus)`` runs the four controllers on both reference trajectories (65), (66) at
the 1 kHz communication step, 0-20 s, on the true-friction plant (``c_f = 0``, eq. (3)) and on
the smoothed one (``c_f = 100``, eq. (4)), in Gauss-Seidel order and again in Jacobi order (one
step of loop delay), in a process pool; each worker runs ``simulate_ssp`` on
``fmus/<controller>_<scenario>.ssp`` with the package's one parameter set and the override
``{"plant": {"c_f": ...}}``. With ``sampling`` it also runs the sampling study: each loop in
Gauss-Seidel order at the communication steps of ``SAMPLING_STEPS`` with the same gains; a run
at a step h < 1 ms is measured on the samples at whole milliseconds (every (1 ms / h)-th row), so
that its figures compare with the 1 kHz ones: the chattering index and mean |du| are per-sample
differences, and on the run's own grid they would shrink with h even for the same input signal.

It writes into ``out``: ``summary.json`` (true friction, GS), ``summary_smooth_friction.json``
(smoothed, GS), ``summary_jacobi.json`` and ``summary_smooth_friction_jacobi.json`` (the same in
Jacobi order), each ``{scenario: {controller: {max_deg, mean_deg, std_deg, max_abs_u,
mean_abs_du, chattering_v}}}`` (a non-finite figure is ``null``); ``runs.json`` (every run:
completeness, error, wall time, metrics); ``tables.md`` (ehss.studies.report); the paper's
figures under ``figures/``; with ``sampling``, ``sampling.json`` and ``sampling.md``; with
``docs``, the report ``docs/results.md`` and its figures in ``docs/figures/``. Nothing here knows
a figure of ours: everything is regenerated from the runs.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ehss.cosim.master import SimulationError, SimulationInterrupted, simulate_ssp
from ehss.files.atomic import write_json, write_text
from ehss.processes.pool import run_pooled
from ehss.studies import report, report_docs, sweep_spread
from ehss.studies.metrics import tracking_metrics
from ehss.studies.results import loop_metrics
from ehss.studies.tasks import (
    CONTROLLERS,
    METRICS,
    ORDERS,
    PLANTS,
    SAMPLING_STEPS,
    SCENARIOS,
    STEP,
    STOP,
    SUMMARY_FILES,
    Outcome,
    Task,
)


class ReproduceError(RuntimeError):
    """The reproduction cannot start (bad arguments, packages missing), with one line why."""


def main_tasks(stop: float = STOP) -> list[Task]:
    """The reproduction: every controller x trajectory x plant x order at 1 kHz."""
    return [
        Task(c, s, p, o, STEP, stop)
        for o in ORDERS
        for p in PLANTS
        for s in SCENARIOS
        for c in CONTROLLERS
    ]


def sampling_tasks(stop: float = STOP, steps: Sequence[float] = SAMPLING_STEPS) -> list[Task]:
    """The sampling study: every controller x trajectory x plant in GS order at each step."""
    return [
        Task(c, s, p, "gs", h, stop)
        for h in steps
        for p in PLANTS
        for s in SCENARIOS
        for c in CONTROLLERS
    ]


def run_task(fmus: Path, task: Task) -> Outcome:
    """Run ``task`` through its SSP package in our master (quiet); an FMU error gives the
    metrics of the rows completed before it, with ``complete`` False and the error."""
    started = time.perf_counter()
    try:
        result = simulate_ssp(
            Path(fmus) / task.package,
            overrides={"plant": {"c_f": task.c_f}},
            order=task.order,
            step=task.step,
            stop=task.stop,
            quiet=True,
        )
        error = None
    except SimulationInterrupted:
        raise
    except SimulationError as err:
        if err.partial is None:
            return Outcome(task, None, False, str(err), 0.0, 0.0, time.perf_counter() - started)
        result, error = err.partial, str(err)
    metrics = loop_metrics(result)
    stride = round(STEP / task.step)
    if stride > 1 and metrics is not None:  # the figures on the paper's 1 ms grid (see module doc)
        ctrl = next(n.partition(".")[0] for n in result.names if n.endswith(".e1"))
        metrics = tracking_metrics(result[f"{ctrl}.e1"][::stride], result[f"{ctrl}.u"][::stride])
    columns = result.columns() if task.traces and result.complete else None
    return Outcome(
        task,
        metrics,
        result.complete,
        error,
        result.time_reached,
        result.wall_time,
        time.perf_counter() - started,
        columns,
    )


def run_tasks(
    tasks: Iterable[Task],
    fmus: Path,
    jobs: int,
    note: Callable[[Outcome, int, int], None] | None = None,
) -> dict[Task, Outcome]:
    """Run every distinct task, the longest first, in a pool of ``jobs`` spawned processes
    (``jobs`` = 1: in this process); ``note(outcome, done, total)`` after each."""
    todo = sorted(set(tasks), key=lambda t: (-t.cost, t))
    outcomes: dict[Task, Outcome] = {}

    def finished(outcome: Outcome) -> None:
        outcomes[outcome.task] = outcome
        if note is not None:
            note(outcome, len(outcomes), len(todo))

    try:  # pool workers leave Ctrl-C to this process, which cancels what has not started
        for outcome in run_pooled(run_task, [(fmus, t) for t in todo], jobs):
            finished(outcome)
    except SimulationInterrupted:  # Ctrl-C inside a run here: the master stopped it cleanly
        raise KeyboardInterrupt from None
    return outcomes


# -- documents ---------------------------------------------------------------------------------


def _number(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


def summary(outcomes: Mapping[Task, Outcome], plant: str, order: str, stop: float) -> dict:
    """``{scenario: {controller: {metric: value}}}`` of the 1 kHz runs of one plant and order
    (a metric that is not a finite number, or of a run without rows, is None)."""
    doc: dict[str, dict[str, dict[str, float | None]]] = {}
    for s in SCENARIOS:
        doc[s] = {}
        for c in CONTROLLERS:
            m = outcomes[Task(c, s, plant, order, STEP, stop)].metrics or {}
            doc[s][c] = {k: _number(m.get(k)) for k in METRICS}
    return doc


def run_record(outcome: Outcome) -> dict[str, Any]:
    """One run of ``runs.json``/``sampling.json``: the task, completeness, error, times,
    metrics (non-finite as None)."""
    return {
        **asdict(outcome.task),
        "c_f": outcome.task.c_f,
        "complete": outcome.complete,
        "finite": outcome.finite,
        "error": outcome.error,
        "time_reached": outcome.time_reached,
        "wall_time_s": outcome.wall_time,
        "metrics": {k: _number(v) for k, v in (outcome.metrics or {}).items()} or None,
    }


def _commit() -> str | None:
    """The source tree's git commit (with ``-dirty``), when it is a git work tree."""
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=12"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def check_arguments(fmus: Path, jobs: int, stop: float, sampling_stop: float) -> None:
    """Raise ReproduceError for arguments the reproduction cannot run with."""
    if jobs < 1:
        raise ReproduceError(f"--jobs {jobs}: must be at least 1")
    for name, value in (("--stop", stop), ("--sampling-stop", sampling_stop)):
        if not (math.isfinite(value) and value > 0):
            raise ReproduceError(f"{name} {value!r}: must be a positive number of seconds")
        if abs(round(value / min(SAMPLING_STEPS)) * min(SAMPLING_STEPS) - value) > 1e-9:
            raise ReproduceError(f"{name} {value!r}: must be a multiple of 1e-4 s")
    missing = [
        f"{c}_{s}.ssp"
        for c in CONTROLLERS
        for s in SCENARIOS
        if not (Path(fmus) / f"{c}_{s}.ssp").is_file()
    ]
    if missing:
        raise ReproduceError(f"{fmus}: missing {', '.join(missing)} (run 'ehss build' first)")


def reproduce(
    out: Path,
    fmus: Path = Path("fmus"),
    jobs: int | None = None,
    stop: float = STOP,
    sampling: bool = False,
    sampling_stop: float = STOP,
    docs: Path | None = None,
    quiet: bool = False,
    spread: Path | None = None,
) -> dict[str, Any]:
    """Run the reproduction (and with ``sampling`` the sampling study) and write every file
    listed in the module docstring; returns ``{"checks": [...], "tables": str, "files": [...],
    "wall_time_s": float}``. It never fails because a figure of the paper is not met: the
    check list says so. ``spread``: the folder of a numerical-noise sweep
    (ssp/sweeps/sensitivity.toml), kept as ``out/spread.json``; without it, the
    ``spread.json`` an earlier reproduction kept in ``out``. Its ranges apply when it ran the
    same packages over the same horizon (ehss.studies.sweep_spread)."""
    jobs = jobs if jobs is not None else (os.cpu_count() or 1)
    check_arguments(fmus, jobs, stop, sampling_stop)
    out = Path(out)
    spread_doc = (
        sweep_spread.spread_doc(Path(spread))
        if spread is not None
        else sweep_spread.read_doc(out / sweep_spread.SPREAD_FILE)
    )
    tasks = main_tasks(stop) + (sampling_tasks(sampling_stop) if sampling else [])

    def note(outcome: Outcome, done: int, total: int) -> None:
        if quiet:
            return
        m = outcome.metrics or {}
        state = "" if outcome.finite else "  NOT FINITE/COMPLETE"
        print(
            f"[{done:3d}/{total}] {outcome.task.label():44s} M_e {m.get('max_deg', math.nan):.4g} "
            f"deg  chattering {m.get('chattering_v', math.nan):.3g} V  "
            f"({outcome.total_time:.1f} s){state}",
            file=sys.stderr,
            flush=True,
        )

    load = [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None
    started = time.perf_counter()
    outcomes = run_tasks(tasks, fmus, jobs, note)
    wall = time.perf_counter() - started

    summaries = {
        key: summary(outcomes, plant, order, stop)
        for key in SUMMARY_FILES
        for plant, order in [key]
    }
    files = [write_json(summaries[key], out / name) for key, name in SUMMARY_FILES.items()]
    mains = [outcomes[t] for t in main_tasks(stop)]
    meta = {
        "wall_time_s": wall,
        "jobs": jobs,
        "cpu_count": os.cpu_count(),
        "load_average": load,
        "runs": len(outcomes),
        "run_time_sum_s": sum(o.total_time for o in outcomes.values()),
        "stop": stop,
        "step": STEP,
        "sampling": sampling,
        "sampling_stop": sampling_stop if sampling else None,
        "commit": _commit(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %z"),
        "packages": packages(fmus),
    }
    files.append(
        write_json({"meta": meta, "runs": [run_record(o) for o in mains]}, out / "runs.json")
    )
    if spread is not None:
        files.append(write_json(spread_doc, out / sweep_spread.SPREAD_FILE))
    spread_use = sweep_spread.use(spread_doc, meta, summaries)
    checks, jacobi_checks, tables = _checks_and_tables(summaries, mains, meta, spread_use)
    files.append(write_text(tables, out / "tables.md"))
    figures = report.write_figures(outcomes, out / "figures", stop)
    files += figures
    sampling_doc = None
    if sampling:
        runs = [outcomes[t] for t in sampling_tasks(sampling_stop)]
        sampling_doc = {"meta": meta, "runs": [run_record(o) for o in runs]}
        files.append(write_json(sampling_doc, out / "sampling.json"))
        files.append(write_text(report.sampling_markdown(sampling_doc), out / "sampling.md"))
    if docs is not None:
        if sampling_doc is None and (out / "sampling.json").is_file():
            sampling_doc = json.loads((out / "sampling.json").read_text(encoding="utf-8"))
        files += report_docs.write_docs(
            Path(docs), out, summaries, checks, jacobi_checks, meta, sampling_doc, spread_use
        )
    return {
        "checks": checks,
        "jacobi_checks": jacobi_checks,
        "tables": tables,
        "files": files,
        "wall_time_s": wall,
    }


def packages(fmus: Path) -> dict[str, str]:
    """The sha256 of each package the reproduction runs, by name (``<controller>_<scenario>``,
    as a sweep's ``spec.json`` records them)."""
    return {
        f"{c}_{s}": hashlib.sha256((Path(fmus) / f"{c}_{s}.ssp").read_bytes()).hexdigest()
        for c in CONTROLLERS
        for s in SCENARIOS
    }


def _outcome(record: Mapping[str, Any]) -> Outcome:
    """An Outcome (without columns) from its ``run_record``."""
    fields = ("controller", "scenario", "plant", "order", "step", "stop")
    task = Task(**{k: record[k] for k in fields})
    metrics = {k: math.nan if v is None else v for k, v in (record["metrics"] or {}).items()}
    return Outcome(
        task,
        metrics or None,
        record["complete"],
        record["error"],
        record["time_reached"],
        record["wall_time_s"],
        record["wall_time_s"],
    )


def _checks_and_tables(
    summaries: Mapping[str, Any],
    mains: Sequence[Outcome],
    meta: Mapping[str, Any],
    spread_use: sweep_spread.SpreadUse,
) -> tuple[list, list, str]:
    """The acceptance lists of both orders and Tables 3-4, with the spread's ranges if any."""
    checks = report.check_list(summaries, mains, "gs", spread_use.ranges)
    jacobi_checks = report.check_list(summaries, mains, "jacobi", spread_use.ranges)
    tables = report.tables_markdown(summaries, checks, meta, jacobi_checks, spread_use.ranges)
    return checks, jacobi_checks, tables


def regenerate(out: Path, docs: Path | None = None, spread: Path | None = None) -> dict[str, Any]:
    """Rewrite ``tables.md``, ``sampling.md`` and (with ``docs``) the report from the JSON files
    a reproduction left in ``out``, without running anything; the figures are the ones in
    ``out/figures``; ``spread`` as in ``reproduce``. Returns what ``reproduce`` returns."""
    out = Path(out)
    try:
        doc = json.loads((out / "runs.json").read_text(encoding="utf-8"))
        summaries = {
            key: json.loads((out / name).read_text(encoding="utf-8"))
            for key, name in SUMMARY_FILES.items()
        }
    except (OSError, ValueError) as err:
        raise ReproduceError(f"{out}: no complete reproduction to report on ({err})") from None
    meta = doc["meta"]
    mains = [_outcome(r) for r in doc["runs"]]
    files = []
    if spread is not None:
        files.append(
            write_json(sweep_spread.spread_doc(Path(spread)), out / sweep_spread.SPREAD_FILE)
        )
    spread_doc = sweep_spread.read_doc(out / sweep_spread.SPREAD_FILE)
    spread_use = sweep_spread.use(spread_doc, meta, summaries)
    checks, jacobi_checks, tables = _checks_and_tables(summaries, mains, meta, spread_use)
    files.append(write_text(tables, out / "tables.md"))
    sampling_doc = None
    if (out / "sampling.json").is_file():
        sampling_doc = json.loads((out / "sampling.json").read_text(encoding="utf-8"))
        files.append(write_text(report.sampling_markdown(sampling_doc), out / "sampling.md"))
    if docs is not None:
        files += report_docs.write_docs(
            Path(docs), out, summaries, checks, jacobi_checks, meta, sampling_doc, spread_use
        )
    return {
        "checks": checks,
        "jacobi_checks": jacobi_checks,
        "tables": tables,
        "files": files,
        "wall_time_s": meta["wall_time_s"],
    }
