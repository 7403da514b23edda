"""Robustness sweeps: many seeded co-simulations of the loops through the FMUs and the master.

``run_sweep(spec, out)`` runs every (loop, scenario, order, sample) of a ``SweepSpec``
(ehss.sweep_spec) once, through ``simulate_ssp`` on the packages ``<loop>_<scenario>.ssp``, and
appends one row per sample to ``out/samples.csv`` as soon as it is done (flushed and synced), so
an interrupted sweep keeps what it did and a rerun of the same spec into the same folder runs
only the rest. The packages are copied into ``out/packages/`` when a sweep starts: a resumed
sweep runs the very FMUs it started with, whatever ``ehss build`` did since.

Metrics: M_e, mu_e, sigma_e (eqs. (62)-(64), ehss.metrics) of the TRUE tracking error
e1 = plant.theta_true - ctrl.theta_ref (the controller's own e1 uses the measured, noisy theta),
max |u| and the chattering index of ctrl.u. A sample is ``failed`` when an FMU reports an error
(its metrics are those of the rows before it), ``diverged`` when it completes with a non-finite
metric or M_e above the spec's ``diverged_deg``, else ``ok``; ``diverged`` is true for both.

Engines, same rows either way (each sample is a pure function of its task):
- local (default): a process pool of ``workers`` processes (default: all cores); ``workers=1``
  runs in this process;
- Dask (``scheduler="tcp://host:port"``, dask.distributed): the package bytes are shipped to the
  workers (scattered once, cached on each worker under their sha256), so a worker needs the
  project installed (ehss, fmpy, pythonfmu, numpy) but no build and no shared file system.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import closing
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from ehss.atomic import atomic_path
from ehss.master import SimulationError, SimulationInterrupted, simulate_ssp
from ehss.metrics import tracking_metrics
from ehss.packages import load_table
from ehss.ssp import open_ssp
from ehss.sweep_spec import SweepSpec, check_support, draw, load_spec
from fmu_support.params import defaults
from plant_fmu.parameters import PLANT_PARAMETERS

KEY_COLUMNS = ("loop", "scenario", "order", "sample", "seed")
RESULT_COLUMNS = (
    "M_e_deg",
    "mu_e_deg",
    "sigma_e_deg",
    "max_abs_u",
    "chattering_v",
    "diverged",
    "status",
    "time_reached",
    "wall_s",
    "cpu_s",
    "error",
)
_INT = {"sample", "seed", "noise_seed"}
_STR = {"loop", "scenario", "order", "status", "error"}
TABLE = "samples.csv"
CONNECT_TIMEOUT = "20s"  # to reach a Dask scheduler


class SweepError(RuntimeError):
    """A sweep that cannot start or go on, with one line saying why."""


@dataclass(frozen=True)
class Task:
    """One sample: a loop, a scenario, a master order, a sample index and the plant values
    drawn for it."""

    loop: str
    scenario: str
    sample: int
    seed: int
    values: tuple[tuple[str, float], ...]
    plant: str = "plant"
    ctrl: str = "ctrl"
    order: str = "gs"
    step: float | None = None
    stop: float | None = None
    diverged_deg: float = 10.0

    @property
    def key(self) -> tuple[str, str, str, int]:
        """(loop, scenario, order, sample): what identifies a row."""
        return self.loop, self.scenario, self.order, self.sample

    @property
    def package(self) -> str:
        """The package's name, ``<loop>_<scenario>``."""
        return f"{self.loop}_{self.scenario}"


@dataclass
class SweepOutcome:
    """What one ``run_sweep`` call did."""

    out: Path
    table: Path
    total: int
    done_before: int
    ran: int = 0
    wall_s: float = 0.0
    engine: str = ""
    interrupted: bool = False
    rows: list[dict[str, Any]] = field(default_factory=list)


# -- one sample --------------------------------------------------------------------------------


def run_sample(ssp: Path, task: Task) -> dict[str, Any]:
    """Co-simulate one sample and return its row (the columns of ``table_columns``, in order)."""
    t0, c0 = time.perf_counter(), time.process_time()
    record = [f"{task.plant}.theta_true", f"{task.ctrl}.theta_ref", f"{task.ctrl}.u"]
    error = None
    try:
        result = simulate_ssp(
            Path(ssp),
            parameter_set=task.scenario,
            overrides={task.plant: dict(task.values)},
            order=task.order,
            step=task.step,
            stop=task.stop,
            record=record,
            quiet=True,
        )
    except SimulationInterrupted:
        raise
    except SimulationError as err:
        result = err.partial
        error = " ".join(str(err).split())  # one line, whatever the FMU logged
    metrics = dict.fromkeys(
        ("max_deg", "mean_deg", "std_deg", "max_abs_u", "chattering_v"), math.nan
    )
    if result is not None and len(result.time) > 0:
        e1 = result[record[0]] - result[record[1]]
        metrics.update(tracking_metrics(e1, result[record[2]]))
    if error is not None:
        status = "failed"
    elif (
        not all(math.isfinite(v) for v in metrics.values())
        or metrics["max_deg"] > task.diverged_deg
    ):
        status = "diverged"
    else:
        status = "ok"
    return {
        "loop": task.loop,
        "scenario": task.scenario,
        "order": task.order,
        "sample": task.sample,
        "seed": task.seed,
        **dict(task.values),
        "M_e_deg": metrics["max_deg"],
        "mu_e_deg": metrics["mean_deg"],
        "sigma_e_deg": metrics["std_deg"],
        "max_abs_u": metrics["max_abs_u"],
        "chattering_v": metrics["chattering_v"],
        "diverged": status != "ok",
        "status": status,
        "time_reached": result.time_reached if result is not None else math.nan,
        "wall_s": time.perf_counter() - t0,
        "cpu_s": time.process_time() - c0,
        "error": error or "",
    }


def _package_cache(data: bytes, digest: str) -> Path:
    """The package with sha256 ``digest`` as a file on this machine (written once)."""
    path = Path(tempfile.gettempdir()) / "ehss-sweep-packages" / f"{digest}.ssp"
    if not path.is_file():
        if hashlib.sha256(data).hexdigest() != digest:
            raise SweepError(f"package {digest[:12]}: the bytes received do not match")
        with atomic_path(path) as tmp:
            tmp.write_bytes(data)
    return path


def run_shipped(data: bytes, digest: str, task: Task) -> dict[str, Any]:
    """``run_sample`` on a Dask worker: the package comes as bytes (see ``_package_cache``)."""
    return run_sample(_package_cache(data, digest), task)


# -- the table ---------------------------------------------------------------------------------


def table_columns(spec: SweepSpec) -> tuple[str, ...]:
    """The columns of a sweep's table: keys, the plant values drawn, the results."""
    return (*KEY_COLUMNS, *spec.columns, *RESULT_COLUMNS)


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # the shortest text that reads back the same double
    return str(value)


def _value(column: str, text: str) -> Any:
    if column in _STR:
        return text
    if column == "diverged":
        return text == "true"
    if column in _INT:
        return int(text)
    return float(text)


def read_table(path: Path) -> list[dict[str, Any]]:
    """The rows of a sweep table, typed; a last line cut short by an interruption is ignored."""
    text = Path(path).read_text(encoding="utf-8")
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None:
        return []
    return [{c: _value(c, v) for c, v in zip(header, row, strict=True)} for row in reader]


class _Appender:
    """Appends rows to the table, each one flushed and synced before the next sample counts."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.columns = tuple(columns)
        if path.is_file():
            text = path.read_text(encoding="utf-8")
            header = text.split("\n", 1)[0]
            if header != ",".join(self.columns):
                raise SweepError(f"{path}: its columns are not this spec's; use --restart")
            if not text.endswith("\n"):  # cut short by an interruption: drop the partial row
                with atomic_path(path) as tmp:
                    tmp.write_text(text[: text.rfind("\n") + 1], encoding="utf-8")
        else:
            with atomic_path(path) as tmp:
                tmp.write_text(",".join(self.columns) + "\n", encoding="utf-8")
        self.file = open(path, "a", encoding="utf-8", newline="")  # noqa: SIM115 (closed by close)

    def append(self, row: Mapping[str, Any]) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow([_text(row[c]) for c in self.columns])
        self.file.write(buf.getvalue())
        self.file.flush()
        os.fsync(self.file.fileno())

    def close(self) -> None:
        self.file.close()


# -- planning ----------------------------------------------------------------------------------


def _components() -> tuple[str, str]:
    """(plant, controller) component names of the packages (ssp/packages.toml)."""
    comps = load_table()["components"]
    plant = [name for name, c in comps.items() if c["fmu"] == "EhssPlant"]
    ctrl = [name for name in comps if name not in plant]
    if len(plant) != 1 or len(ctrl) != 1:  # pragma: no cover - a table edit would show it
        raise SweepError("ssp/packages.toml: expected one plant and one controller component")
    return plant[0], ctrl[0]


def read_spec(path: Path) -> SweepSpec:
    """``load_spec`` with the loops and scenarios of ssp/packages.toml."""
    table = load_table()
    return load_spec(Path(path), table["controllers"], table["scenarios"])


def nominal_plant(ssp: Path, scenario: str, plant: str = "plant") -> dict[str, float]:
    """The plant's parameter values in package ``ssp`` under set ``scenario`` (table defaults
    for what the set does not give)."""
    values: dict[str, float] = defaults(PLANT_PARAMETERS)
    with open_ssp(Path(ssp), check=False) as system:
        for p in system.component(plant).parameter_sets.get(scenario, ()):
            values[p.name] = float(p.value)
    return values


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _sources(spec: SweepSpec, fmus: Path, out: Path, restart: bool) -> tuple[dict[str, Path], bool]:
    """The packages to run by name, and whether the sweep is new: a resumed sweep (same spec,
    ``out/spec.json``) runs the copies in ``out/packages`` (checked against their sha256), a
    new one those in ``fmus``. Nothing is written here."""
    meta = out / "spec.json"
    names = [f"{loop}_{scen}" for loop in spec.loops for scen in spec.scenarios]
    if meta.is_file() and not restart:
        doc = json.loads(meta.read_text(encoding="utf-8"))
        if json.dumps(doc.get("spec"), sort_keys=True) != spec.fingerprint():
            raise SweepError(
                f"{out} holds a sweep of another spec: give another --out, or --restart"
            )
        packages = {n: out / "packages" / f"{n}.ssp" for n in names}
        for name, path in packages.items():
            if not path.is_file() or _sha256(path) != doc["packages"].get(name):
                raise SweepError(f"{path}: missing or changed since the sweep started: --restart")
        return packages, False
    if (out / TABLE).is_file() and not restart:
        raise SweepError(
            f"{out / TABLE} has no spec.json beside it: give another --out, or --restart"
        )
    missing = [n for n in names if not (fmus / f"{n}.ssp").is_file()]
    if missing:
        raise SweepError(f"no package {fmus / missing[0]}.ssp: run `ehss build` first")
    return {n: fmus / f"{n}.ssp" for n in names}, True


def _freeze(spec: SweepSpec, sources: Mapping[str, Path], out: Path) -> dict[str, Path]:
    """Start a sweep in ``out``: earlier results removed, the packages copied into
    ``out/packages`` and recorded with the spec in ``out/spec.json``; returns the copies."""
    frozen = out / "packages"
    for path in (out / TABLE, out / "spec.json", out / "runs.jsonl"):
        path.unlink(missing_ok=True)
    shutil.rmtree(frozen, ignore_errors=True)
    frozen.mkdir(parents=True)
    packages = {}
    for name, source in sources.items():
        with atomic_path(frozen / f"{name}.ssp") as tmp:
            shutil.copyfile(source, tmp)
        packages[name] = frozen / f"{name}.ssp"
    doc = {"spec": spec.to_dict(), "packages": {n: _sha256(p) for n, p in packages.items()}}
    with atomic_path(out / "spec.json") as tmp:
        tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    return packages


def plan(spec: SweepSpec, packages: Mapping[str, Path]) -> list[Task]:
    """Every task of the sweep, sample by sample (each sample over all loops, scenarios and
    orders, so a partial sweep covers the loops evenly)."""
    plant, ctrl = _components()
    nominal = {}
    for scen in spec.scenarios:
        per_loop = {
            loop: nominal_plant(packages[f"{loop}_{scen}"], scen, plant) for loop in spec.loops
        }
        for loop, values in per_loop.items():
            check_support(spec, values, f"{loop}_{scen}")
        nominal[scen] = per_loop
    tasks = []
    for i in range(spec.samples):
        for loop in spec.loops:
            for scen in spec.scenarios:
                values = draw(spec, i, nominal[scen][loop])
                tasks += [
                    Task(
                        loop,
                        scen,
                        i,
                        spec.seed,
                        tuple(values.items()),
                        plant=plant,
                        ctrl=ctrl,
                        order=order,
                        step=spec.step,
                        stop=spec.stop,
                        diverged_deg=spec.diverged_deg,
                    )
                    for order in spec.orders
                ]
    return tasks


# -- engines -----------------------------------------------------------------------------------


def _ignore_sigint() -> None:
    """Pool workers leave Ctrl-C to the parent, which stops the sweep between samples."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _local(tasks: Sequence[Task], packages: Mapping[str, Path], workers: int) -> Iterator[dict]:
    if workers == 1:
        for task in tasks:
            yield run_sample(packages[task.package], task)
        return
    pool = ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_ignore_sigint)
    try:
        pending = {pool.submit(run_sample, packages[t.package], t) for t in tasks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(tasks: Sequence[Task], packages: Mapping[str, Path], address: str) -> Iterator[dict]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise SweepError(
            "--scheduler needs dask.distributed: pip install 'ehss-cosim[sweep]'"
        ) from None
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as err:
        raise SweepError(f"cannot reach the Dask scheduler at {address}: {err}") from None
    futures = []
    try:
        threads = {w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values()}
        if not threads:
            raise SweepError(f"the Dask scheduler at {address} has no workers")
        if max(threads) > 1:
            print(
                "ehss sweep: note: Dask workers with several threads run FMUs under one GIL; "
                "start them with --nthreads 1 (and --nworkers N)",
                file=sys.stderr,
            )
        shipped = {}
        for name, path in packages.items():
            data = path.read_bytes()
            digest = hashlib.sha256(data).hexdigest()
            shipped[name] = (client.scatter(data, broadcast=True, hash=False), digest)
        for t in tasks:
            data_future, digest = shipped[t.package]
            futures.append(client.submit(run_shipped, data_future, digest, t, pure=False))
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        if futures:
            client.cancel(futures)
        client.close()


# -- the sweep ---------------------------------------------------------------------------------


def run_sweep(
    spec: SweepSpec,
    out: Path,
    fmus: Path = Path("fmus"),
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    restart: bool = False,
    progress: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> SweepOutcome:
    """Run the samples of ``spec`` not yet in ``out/samples.csv``, appending each row when it
    is done. ``on_row`` is called after each row is written (tests interrupt a sweep with it).
    Ctrl-C stops the sweep between samples with what is done kept (``interrupted``)."""
    if workers is not None and workers < 1:
        raise SweepError(f"--workers {workers}: must be at least 1")
    out = Path(out)
    packages, new = _sources(spec, Path(fmus), out, restart)
    tasks = plan(spec, packages)  # checks the spec against the nominal plants first
    if new:
        packages = _freeze(spec, packages, out)
    table = out / TABLE
    writer = _Appender(table, table_columns(spec))
    done = {(r["loop"], r["scenario"], r["order"], r["sample"]) for r in read_table(table)}
    todo = [t for t in tasks if t.key not in done]
    if scheduler is not None:
        engine, rows = f"dask {scheduler}", _dask(todo, packages, scheduler)
    else:
        n = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
        engine, rows = f"local, {n} process{'es' if n > 1 else ''}", _local(todo, packages, n)
    outcome = SweepOutcome(out, table, len(tasks), len(tasks) - len(todo), engine=engine)
    from tqdm import tqdm

    bar = tqdm(
        total=len(tasks),
        initial=outcome.done_before,
        disable=not progress,
        desc=spec.name,
        unit="run",
        smoothing=0.05,
        dynamic_ncols=True,
    )
    t0 = time.perf_counter()
    failures = 0
    previous = _stop_on_sigterm()
    try:
        with closing(rows):
            for row in rows:
                writer.append(row)
                outcome.ran += 1
                outcome.rows.append(row)
                failures += bool(row["diverged"])
                bar.update(1)
                bar.set_postfix(diverged=failures, refresh=False)
                if on_row is not None:
                    on_row(row)
    except (KeyboardInterrupt, SimulationInterrupted):
        outcome.interrupted = True
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        outcome.wall_s = time.perf_counter() - t0
        bar.close()
        writer.close()
        _log_run(out, outcome)
    return outcome


def _stop_on_sigterm() -> Any:
    """In the main thread, make SIGTERM stop the sweep like Ctrl-C (rows kept, pool shut
    down); returns the previous handler, or None where signals cannot be set."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    return signal.signal(signal.SIGTERM, stop)


def _log_run(out: Path, outcome: SweepOutcome) -> None:
    """Append this call's engine, runs and wall time to ``out/runs.jsonl``."""
    entry = {
        "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(time.time() - outcome.wall_s)),
        "engine": outcome.engine,
        "ran": outcome.ran,
        "done_before": outcome.done_before,
        "total": outcome.total,
        "wall_s": round(outcome.wall_s, 3),
        "interrupted": outcome.interrupted,
        "load_average_1min": round(os.getloadavg()[0], 2),
        "cores": os.cpu_count(),
    }
    with open(out / "runs.jsonl", "a", encoding="utf-8") as f:
        f.write(json.dumps(entry) + "\n")


def sorted_rows(rows: Sequence[Mapping[str, Any]], spec: SweepSpec) -> list[dict[str, Any]]:
    """Rows in plan order (sample, loop, scenario, order of the spec), whatever order they
    finished."""
    loop = {name: i for i, name in enumerate(spec.loops)}
    scen = {name: i for i, name in enumerate(spec.scenarios)}
    order = {name: i for i, name in enumerate(spec.orders)}
    return sorted(
        (dict(r) for r in rows),
        key=lambda r: (r["sample"], loop[r["loop"]], scen[r["scenario"]], order[r["order"]]),
    )
