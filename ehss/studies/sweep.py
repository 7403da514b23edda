"""Robustness sweeps: many seeded co-simulations of the loops through the FMUs and the master.

``run_sweep(spec, out)`` runs every (loop, scenario, order, sample) of a ``SweepSpec``
(ehss.studies.sweep_spec) once, through ``simulate_ssp`` on the packages ``<loop>_<scenario>.ssp``,
and appends one row per sample to ``out/samples.csv`` as soon as it is done (flushed and synced), so
an interrupted sweep keeps what it did and a rerun of the same spec into the same folder runs
only the rest. The packages are copied into ``out/packages/`` when a sweep starts: a resumed
sweep runs the very FMUs it started with, whatever ``ehss build`` did since. A sweep writes only
into a folder that is new, empty or its own (it holds the sweep's ``spec.json``), and a restart
removes only the files the sweep itself wrote: nothing of a user's is overwritten or removed.

Metrics: M_e, mu_e, sigma_e (eqs. (62)-(64), ehss.studies.metrics) of the TRUE tracking error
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
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

from ehss.components.packages import load_table
from ehss.cosim import fmu_cache
from ehss.cosim.master import SimulationError, SimulationInterrupted, simulate_ssp
from ehss.cosim.ssp import open_ssp
from ehss.files.atomic import atomic_path, write_json, write_text
from ehss.files.names import plain_name_problem
from ehss.processes.pool import run_pooled
from ehss.processes.signals import sigterm_as_sigint
from ehss.studies.metrics import tracking_metrics
from ehss.studies.sweep_spec import SweepSpec, check_support, draw, load_spec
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
SPEC_FILE = "spec.json"  # marks a folder as a sweep's own
OWN_FILES = (TABLE, "runs.jsonl")  # what a restart removes, with the packages it froze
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
    """The typed value of one cell; ValueError when the text is not of the column's type."""
    if column in _STR:
        return text
    if column == "diverged":
        if text not in ("true", "false"):
            raise ValueError("not true or false")
        return text == "true"
    if column in _INT:
        return int(text)
    return float(text)


def read_table(path: Path) -> list[dict[str, Any]]:
    """The rows of a sweep table, typed; a last line cut short by an interruption is ignored.
    A damaged row (another number of fields, a cell not of its column's type) is a SweepError
    naming its line and column."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None:
        return []
    damaged = "the table was edited or damaged: mend or delete that line, or --restart"
    rows = []
    for row in reader:
        at = f"{path}, line {reader.line_num}"
        if len(row) != len(header):
            raise SweepError(
                f"{at}: {len(row)} fields where the header has {len(header)}; {damaged}"
            )
        typed = {}
        for column, cell in zip(header, row, strict=True):
            try:
                typed[column] = _value(column, cell)
            except ValueError:
                raise SweepError(
                    f"{at}: {column} = {cell!r} is not a value of that column; {damaged}"
                ) from None
        rows.append(typed)
    return rows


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
                write_text(text[: text.rfind("\n") + 1], path)
        else:
            write_text(",".join(self.columns) + "\n", path)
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


def sweep_folder(out: Path) -> dict[str, Any] | None:
    """The ``spec.json`` document of the sweep in ``out``, or None when ``out`` is new (absent)
    or an empty folder. Any other path is refused with a SweepError: a sweep writes only into a
    folder that is new, empty or its own, so nothing of a user's is overwritten or removed."""
    if not os.path.lexists(out):
        return None
    if not out.is_dir():
        raise SweepError(f"{out}: not a folder; give a new or empty --out")
    meta = out / SPEC_FILE
    if os.path.lexists(meta):
        try:
            doc = json.loads(meta.read_text(encoding="utf-8")) if meta.is_file() else None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            doc = None
        if (
            isinstance(doc, dict)
            and isinstance(doc.get("spec"), dict)
            and isinstance(doc.get("packages"), dict)
        ):
            return doc
        raise SweepError(f"{meta}: not the spec.json of a sweep; give a new or empty --out")
    if any(out.iterdir()):
        raise SweepError(
            f"{out}: the folder holds files and no sweep ({SPEC_FILE}); give a new or empty "
            "--out (nothing in it was touched)"
        )
    return None


def _sources(
    spec: SweepSpec, fmus: Path, out: Path, restart: bool
) -> tuple[dict[str, Path], dict[str, Any] | None, bool]:
    """The packages to run by name, the folder's ``spec.json`` document (None for a new or empty
    folder; ``sweep_folder`` refuses any other) and whether the sweep is new: a resumed sweep
    (same spec) runs the copies in ``out/packages`` (checked against their sha256), a new one
    those in ``fmus``. Nothing is written here."""
    doc = sweep_folder(out)
    names = [f"{loop}_{scen}" for loop in spec.loops for scen in spec.scenarios]
    if doc is not None and not restart:
        if json.dumps(doc.get("spec"), sort_keys=True) != spec.fingerprint():
            raise SweepError(
                f"{out} holds a sweep of another spec: give another --out, or --restart"
            )
        packages = {n: out / "packages" / f"{n}.ssp" for n in names}
        for name, path in packages.items():
            if not path.is_file() or _sha256(path) != doc["packages"].get(name):
                raise SweepError(f"{path}: missing or changed since the sweep started: --restart")
        return packages, doc, False
    missing = [n for n in names if not (fmus / f"{n}.ssp").is_file()]
    if missing:
        raise SweepError(f"no package {fmus / missing[0]}.ssp: run `ehss build` first")
    return {n: fmus / f"{n}.ssp" for n in names}, doc, True


def _freeze(
    spec: SweepSpec, sources: Mapping[str, Path], out: Path, previous: Mapping[str, Any] | None
) -> dict[str, Path]:
    """Start a sweep in ``out`` (new, empty, or the sweep ``previous`` documents: a restart):
    the earlier sweep's own files removed (its table, run log and frozen packages, nothing
    else), the spec and the packages' sha256 recorded in ``out/spec.json``, then the packages
    copied into ``out/packages``; returns the copies. ``spec.json`` is there before anything
    else is written, so an interrupted start leaves a folder that is still the sweep's own
    (its resume asks for --restart)."""
    frozen = out / "packages"
    out.mkdir(parents=True, exist_ok=True)
    for name in OWN_FILES:  # the old rows first: they must never pass for the new spec's
        (out / name).unlink(missing_ok=True)
    data = {name: source.read_bytes() for name, source in sources.items()}
    doc = {
        "spec": spec.to_dict(),
        "packages": {n: hashlib.sha256(d).hexdigest() for n, d in data.items()},
    }
    write_json(doc, out / SPEC_FILE)
    for name in (previous or {}).get("packages", {}):
        if name not in data and plain_name_problem(name) is None:
            (frozen / f"{name}.ssp").unlink(missing_ok=True)
    frozen.mkdir(exist_ok=True)
    packages = {}
    for name, content in data.items():
        with atomic_path(frozen / f"{name}.ssp") as tmp:
            tmp.write_bytes(content)
        packages[name] = frozen / f"{name}.ssp"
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


PARENT_POLL_S = 0.5  # how often a pool worker checks that its parent is alive
_WORKER = {"busy": False, "stop": False}  # a pool worker's state (see _worker_start)
_WORKER_LOCK = threading.Lock()


def _exit_worker() -> NoReturn:
    """Leave the worker process now, its extracted FMUs removed (``os._exit`` runs no exit
    handler)."""
    fmu_cache.discard()
    os._exit(1)


def _worker_start(parent: int) -> None:
    """Initializer of a pool worker (which leaves Ctrl-C to the parent: it stops the sweep
    between samples, ehss.processes.pool). A thread watches for the parent's death (a SIGKILLed
    sweep never sends the shutdown its workers wait for) and for SIGTERM: then an idle worker
    exits at once, a busy one interrupts its sample (its temporary folders removed) and exits
    after it."""
    signal.signal(signal.SIGTERM, lambda signum, frame: _WORKER.update(stop=True))
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent and not _WORKER["stop"]:
        time.sleep(PARENT_POLL_S)
    with _WORKER_LOCK:
        _WORKER["stop"] = True
        if not _WORKER["busy"]:
            _exit_worker()
    os.kill(os.getpid(), signal.SIGINT)  # the master ends the run after its current step


def _pooled(ssp: Path, task: Task) -> dict[str, Any]:
    """``run_sample`` in a pool worker; the worker exits after it when told to stop."""
    with _WORKER_LOCK:
        if _WORKER["stop"]:
            _exit_worker()
        _WORKER["busy"] = True
    try:
        return run_sample(ssp, task)
    finally:
        with _WORKER_LOCK:
            _WORKER["busy"] = False
            if _WORKER["stop"]:
                _exit_worker()


def _local(tasks: Sequence[Task], packages: Mapping[str, Path], workers: int) -> Iterator[dict]:
    if workers == 1:
        for task in tasks:
            yield run_sample(packages[task.package], task)
        return
    jobs = [(packages[t.package], t) for t in tasks]
    yield from run_pooled(_pooled, jobs, workers, _worker_start, (os.getpid(),))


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
    packages, previous, new = _sources(spec, Path(fmus), out, restart)
    tasks = plan(spec, packages)  # checks the spec against the nominal plants first
    if new:
        packages = _freeze(spec, packages, out, previous)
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
    try:
        with sigterm_as_sigint(), closing(rows):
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
        outcome.wall_s = time.perf_counter() - t0
        bar.close()
        writer.close()
        _log_run(out, outcome)
    return outcome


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
