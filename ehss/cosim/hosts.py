"""Run one SSP package in a third-party co-simulation host, recorded like our master.

Hosts (``HOSTS``): ``master`` (ours on fmpy, Jacobi order unless told otherwise), ``libcosim``
(libcosimpy, in this process), ``ecos`` (the ``ecos`` command-line binary that ecospy ships: a
separate, non-Python process), ``ecos-proxy`` (the ecos CLI with every FMU in a process of its
own, ecos's proxyfmu: ``proxyfmu_ssp``) and ``ecospy`` (the same ecos engine through ecospy's
library, in this process: full-precision values, where the CLI's CSV holds 6 decimals).

Every host returns a ``HostRun`` whose row k holds the values at t_k = start + k h for k = 0 ..
N - 1, the convention of ``ehss.cosim.master`` (Jacobi order): the plant's state at t_k and the
controller's output of its doStep(t_k). libcosim's observer and ecos's CSV instead hold, at step
k, every value read after k steps: that is theta(t_k) but the controller output of doStep(t_{k-1});
so the controller's columns are taken one sample later (``_align``). Nothing else differs: the
FMUs snap the communication point to their 1 ns grid, so libcosim's integer nanoseconds, ecos's
accumulated time and our k h step the same run.
"""

from __future__ import annotations

import csv
import ctypes
import importlib.util
import os
import platform
import re
import shutil
import stat
import subprocess
import sys
import sysconfig
import tempfile
import time
import zipfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ehss.files.atomic import atomic_path

HOSTS = ("master", "libcosim", "ecos", "ecos-proxy", "ecospy")
RECORD = ("plant.theta", "ctrl.e1", "ctrl.u")  # what every host records (component.variable)
ECOS_CSV_RESOLUTION = 5e-7  # ecos's CSV writes "%f": 6 decimals, so values to +-0.5e-6
# ecos 0.7.2's proxyfmu client reads each get_real reply into a fixed 512-byte buffer, and a reply
# of N doubles takes 8 N + 19 bytes, so one batch of more than 61 Reals is cut off and every later
# reply is matched to the wrong request, silently (ecos reads all of a component's Reals in one
# batch each step). Every FMU of ours keeps its Real variables within this (tests/test_hosts.py).
PROXYFMU_MAX_REALS = (512 - 19) // 8
STEP = 1e-3


class HostError(RuntimeError):
    """A host failed to run the package, or its output does not hold the run."""


class HostUnavailable(HostError):
    """A host cannot run here (its package or a library it needs is missing)."""


@dataclass
class HostRun:
    """Recorded columns by "component.variable", row k at ``time[k]``; ``resolution`` is the
    absolute resolution of the recorded values (0: full double precision)."""

    host: str
    time: np.ndarray
    columns: dict[str, np.ndarray]
    wall_time: float
    resolution: float = 0.0
    notes: list[str] = field(default_factory=list)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]


def steps_of(stop: float, step: float = STEP, start: float = 0.0) -> int:
    """Number of communication steps from ``start`` to ``stop``, as our master counts them."""
    n = round((stop - start) / step)
    if n < 1:
        raise HostError(f"stop time {stop!r} leaves no step of {step!r} s after {start!r}")
    return n


def _align(samples: dict[str, np.ndarray], n: int, components_after: Sequence[str]) -> dict:
    """Samples 0..n (values read after k steps) -> rows 0..n-1 of our master's convention."""
    out = {}
    for name, values in samples.items():
        if len(values) < n + 1:
            raise HostError(f"{name}: {len(values)} samples, expected {n + 1}")
        later = name.partition(".")[0] in components_after
        out[name] = np.asarray(values[1 : n + 1] if later else values[:n], dtype=float)
    return out


SAMPLED = ("ctrl",)  # components recorded after their doStep (the controller; see the docstring)


# -- our master -----------------------------------------------------------------------------------


def run_master(
    ssp: Path, stop: float, step: float = STEP, order: str = "jacobi", **kwargs: object
) -> HostRun:
    """Our master (ehss.cosim.master on fmpy) in ``order``; wall time from opening the package."""
    from ehss.cosim.master import SimulationError, simulate_ssp

    wall = time.perf_counter()
    try:
        result = simulate_ssp(
            Path(ssp), order=order, stop=stop, step=step, record=RECORD, quiet=True, **kwargs
        )
    except SimulationError as err:
        raise HostError(f"master ({order}): {err}") from None
    wall = time.perf_counter() - wall
    return HostRun(
        host="master" if order == "jacobi" else f"master-{order}",
        time=result.time,
        columns={name: result[name] for name in RECORD},
        wall_time=wall,
    )


# -- libcosim -------------------------------------------------------------------------------------


def run_libcosim(ssp: Path, stop: float, step: float = STEP) -> HostRun:
    """libcosim through libcosimpy, in this process; applies the first parameter binding of each
    component. Step and stop are integer nanoseconds there."""
    try:
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
    except (ImportError, OSError) as err:
        raise HostUnavailable(f"libcosim: libcosimpy does not import ({err})") from None
    n = steps_of(stop, step)
    step_ns = round(step * 1e9)
    wall = time.perf_counter()
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(ssp), step_ns)
    observer = CosimObserver.create_time_series(buffer_size=n + 2)
    execution.add_observer(observer)
    refs: dict[str, tuple[int, int]] = {}
    for name in RECORD:
        comp, _, var = name.partition(".")
        index = execution.slave_index_from_instance_name(comp)
        if index is None:
            raise HostError(f"libcosim: no component '{comp}' in {ssp}")
        matches = [v.reference for v in execution.slave_variables(index) if v.name == var.encode()]
        if not matches:
            raise HostError(f"libcosim: '{comp}' has no variable '{var}'")
        refs[name] = (index, matches[0])
        observer.start_time_series(index, matches[0], CosimVariableType.REAL)
    if not execution.simulate_until(n * step_ns):
        raise HostError(f"libcosim: the run of {ssp} failed")
    samples = {name: _libcosim_samples(observer, *ref, n) for name, ref in refs.items()}
    wall = time.perf_counter() - wall
    del observer, execution
    return HostRun(
        host="libcosim",
        time=np.arange(n) * step,
        columns=_align(samples, n, SAMPLED),
        wall_time=wall,
    )


def _libcosim_samples(observer: object, index: int, ref: int, n: int) -> np.ndarray:
    """Samples of steps 0..n. libcosimpy 0.0.6 drops one sample per step number 0 it returns
    (it trims the arrays by counting zeros), so step 0 and steps 1..n are read separately."""
    _, first_steps, first = observer.time_series_real_samples(
        index, ref, from_step=0, sample_count=2
    )
    _, steps, rest = observer.time_series_real_samples(index, ref, from_step=1, sample_count=n)
    if list(first_steps[:1]) != [0] or list(steps) != list(range(1, n + 1)):
        raise HostError(f"libcosim: observer returned steps {steps[:3]}..., not 0..{n}")
    return np.array([first[0], *rest])


# -- ecos -----------------------------------------------------------------------------------------


def libpython() -> Path:
    """This Python's shared libpython (what a pythonfmu FMU needs from a non-Python host)."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    for name in (sysconfig.get_config_var("LDLIBRARY"), sysconfig.get_config_var("INSTSONAME")):
        path = Path(libdir) / (name or "")
        if name and ".so" in name and path.exists():
            return path
    raise HostUnavailable(
        "ecos: this Python has no shared libpython (built without --enable-shared), which a "
        "pythonfmu FMU needs in a non-Python host"
    )


def tbb_folder() -> Path | None:
    """The folder of ``libtbb.so.12`` if it comes from the PyPI ``tbb`` wheel (``<prefix>/lib``);
    None if the system loader finds it (Debian ``libtbb12``). Raises if neither has it."""
    for prefix in (sys.prefix, sys.base_prefix):
        if (Path(prefix) / "lib" / "libtbb.so.12").exists():
            return Path(prefix) / "lib"
    try:
        ctypes.CDLL("libtbb.so.12")
    except OSError:
        raise HostUnavailable(
            "ecos: libtbb.so.12 not found: pip install tbb (the 'hosts' extra) or apt-get install "
            "libtbb12"
        ) from None
    return None


def ecos_binary() -> Path:
    """ecospy's ``ecos`` binary, made executable (its wheel installs it and ``proxyfmu``, which
    ecos starts from the folder it runs from, without the x bit). Found without importing
    ecospy, whose import loads its library (and so needs libtbb)."""
    spec = importlib.util.find_spec("ecospy")
    if spec is None or not spec.origin:
        raise HostUnavailable("ecos: ecospy is not installed (the 'hosts' extra)")
    folder = Path(spec.origin).parent / "binaries"
    binaries = [folder / "ecos", folder / "proxyfmu"]
    if not binaries[0].exists():
        raise HostUnavailable(f"ecos: no ecos binary in ecospy ({binaries[0]})")
    try:
        for binary in binaries:
            if binary.exists() and not os.access(binary, os.X_OK):
                binary.chmod(binary.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    except OSError:  # a read-only install: executable copies side by side
        copy = Path(tempfile.gettempdir()) / f"ehss_ecos_{os.getuid()}"
        copy.mkdir(exist_ok=True)
        for binary in binaries:
            if binary.exists():
                shutil.copy2(binary, copy / binary.name)
                (copy / binary.name).chmod(0o755)
        return copy / "ecos"
    return binaries[0]


def ecos_environment() -> dict[str, str]:
    """The environment the ecos CLI needs: libtbb on the loader path, this Python's libpython
    preloaded (pythonfmu's binary takes its Python symbols from the host process; without it
    ecos exits 0 having stepped nothing), and this environment's site-packages on PYTHONPATH
    (the interpreter it embeds is the base one, without the virtual environment)."""
    env = dict(os.environ)
    folder = tbb_folder()
    if folder is not None:
        env["LD_LIBRARY_PATH"] = os.pathsep.join(
            p for p in (str(folder), env.get("LD_LIBRARY_PATH", "")) if p
        )
    env["LD_PRELOAD"] = " ".join(p for p in (str(libpython()), env.get("LD_PRELOAD", "")) if p)
    paths = sysconfig.get_paths()
    site = [paths["purelib"], paths["platlib"]]
    env["PYTHONPATH"] = os.pathsep.join(
        dict.fromkeys([*site, *filter(None, env.get("PYTHONPATH", "").split(os.pathsep))])
    )
    return env


def ecos_command(ssp: Path, stop: float, step: float, parameter_set: str) -> list[str]:
    """The ecos command line our runs use."""
    return [
        str(ecos_binary()),
        "simulate",
        "--path", str(Path(ssp).resolve()),
        "--stopTime", repr(stop),
        "--stepSize", repr(step),
        "--parameterSet", parameter_set,
        "--logLevel", "warn",
    ]  # fmt: skip


def proxyfmu_ssp(ssp: Path, dest: Path) -> Path:
    """A copy of ``ssp`` at ``dest`` in which ecos runs every FMU in a process of its own: each
    component source ``resources/X.fmu`` becomes ``proxyfmu://localhost?file=resources/X.fmu``
    (ecos's proxyfmu; the proxy processes inherit the environment of ``ecos_environment``, so
    LD_PRELOAD and PYTHONPATH reach them). Nothing else changes."""
    with (
        zipfile.ZipFile(ssp) as src,
        atomic_path(Path(dest)) as tmp,
        zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as out,
    ):
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "SystemStructure.ssd":
                data, count = re.subn(
                    rb'source="(resources/[^"]+\.fmu)"',
                    rb'source="proxyfmu://localhost?file=\1"',
                    data,
                )
                if count == 0:
                    raise HostError(f"{ssp}: no FMU component sources to proxy")
            out.writestr(item, data)
    return Path(dest)


# ecos 0.7.2 extracts an SSP into $TMPDIR/ecos_ssp_<uuid> and leaves it there after the run (after
# the CLI exits 0 and after ecospy's free alike): 1.4 MB per run of our packages. Every ecos run of
# ours gets a TMPDIR of its own, inside the run's temporary folder, removed with it.
ECOS_TEMPORARIES = "ecos_ssp_"


@contextmanager
def _tmpdir_in(folder: str) -> Iterator[None]:
    """TMPDIR set to ``folder`` in this process while the block runs (ecospy's engine reads it
    when it loads an SSP), then restored."""
    before = os.environ.get("TMPDIR")
    os.environ["TMPDIR"] = folder
    try:
        yield
    finally:
        if before is None:
            del os.environ["TMPDIR"]
        else:
            os.environ["TMPDIR"] = before


def run_ecos(
    ssp: Path,
    stop: float,
    parameter_set: str,
    step: float = STEP,
    proxied: bool = False,
    record: Sequence[str] | None = RECORD,
) -> HostRun:
    """The ecos CLI in a subprocess; reads the CSV it writes into its working folder. Its values
    have 6 decimals (``ECOS_CSV_RESOLUTION``). ``proxied``: every FMU in a proxy process of its
    own (``proxyfmu_ssp``); ``record`` None: every Real column ecos wrote."""
    n = steps_of(stop, step)
    if n < 10:
        raise HostError("ecos: its CLI dies with SIGFPE when stopTime/stepSize < 10")
    host = "ecos-proxy" if proxied else "ecos"
    _check_platform(host)
    env = ecos_environment()
    with tempfile.TemporaryDirectory(prefix="ehss_ecos_") as work:
        env["TMPDIR"] = work  # where ecos leaves its SSP extraction (ECOS_TEMPORARIES)
        if proxied:
            ssp = proxyfmu_ssp(Path(ssp), Path(work) / "proxied.ssp")
        # ecos accumulates t += h and steps while t + h <= stopTime, so the roundoff of the sum
        # decides the last step (to 1.0 s it makes 999 steps of 1 ms, to 2.0 s 2000): asked for
        # stopTime = (n + 1/2) h it makes exactly n steps whatever the roundoff.
        cmd = ecos_command(ssp, (n + 0.5) * step, step, parameter_set)
        wall = time.perf_counter()
        proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - wall
        csvs = sorted(Path(work).glob("*.csv"))
        if proc.returncode != 0 or not csvs:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            raise HostError(
                f"ecos exited {proc.returncode} and wrote {len(csvs)} CSV file(s): "
                + (" | ".join(tail) or "no output")
            )
        times, samples = read_ecos_csv(csvs[0], record)
    if len(times) != n + 1 or abs(times[-1] - n * step) > step / 2:
        raise HostError(
            f"{host}: its CSV holds {len(times)} rows up to t = {times[-1] if len(times) else None}"
            f", not the {n + 1} of the run to {n * step}"
        )
    return HostRun(
        host=host,
        time=np.arange(n) * step,
        columns=_align(samples, n, SAMPLED),
        wall_time=wall,
        resolution=ECOS_CSV_RESOLUTION,
    )


def read_ecos_csv(
    path: Path, names: Sequence[str] | None
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """ecos's CSV: columns ``iterations, time, comp::var[REAL], ...`` (", " separated);
    ``names`` as "component.variable", or None for every Real column."""
    with open(path, newline="") as f:
        reader = csv.reader(f, skipinitialspace=True)
        header = next(reader, [])
        rows = [row for row in reader if row]
    if names is None:
        names = [c[: -len("[REAL]")].replace("::", ".", 1) for c in header if c.endswith("[REAL]")]
    where = {}
    for name in names:
        comp, _, var = name.partition(".")
        col = f"{comp}::{var}[REAL]"
        if col not in header:
            raise HostError(f"ecos: its CSV {path.name} has no column {col}")
        where[name] = header.index(col)
    data = np.array([[float(x) for x in row] for row in rows]) if rows else np.empty((0, 2))
    return data[:, 1], {name: data[:, j] for name, j in where.items()}


# -- ecos's engine in process -------------------------------------------------------------------


def run_ecospy(ssp: Path, stop: float, parameter_set: str, step: float = STEP) -> HostRun:
    """ecos's engine through ecospy's library, in this process, read with full precision after
    every step (the same engine as the CLI; no LD_PRELOAD needed: libpython is loaded here)."""
    _check_platform("ecospy")
    folder = tbb_folder()
    if folder is not None:  # the wheel's libtbb, loaded first so that libecosc.so finds it
        ctypes.CDLL(str(folder / "libtbb.so.12"), mode=ctypes.RTLD_GLOBAL)
    try:
        from ecospy import EcosLib, EcosSimulation
    except (ImportError, OSError) as err:
        raise HostUnavailable(f"ecospy does not import ({err})") from None
    n = steps_of(stop, step)
    ids = [name.replace(".", "::") for name in RECORD]
    wall = time.perf_counter()
    EcosLib.set_log_level("warn")
    with tempfile.TemporaryDirectory(prefix="ehss_ecospy_") as work:
        with _tmpdir_in(work):  # where ecos leaves its SSP extraction (ECOS_TEMPORARIES)
            sim = EcosSimulation(ssp_path=str(Path(ssp).resolve()), step_size=step)
        try:
            if not sim.init(parameter_set=parameter_set):
                raise HostError(f"ecospy: init failed: {EcosLib.get_last_error()}")
            values = np.empty((n + 1, len(ids)))
            values[0] = [sim.get_real(i) for i in ids]
            for k in range(1, n + 1):
                sim.step()
                values[k] = [sim.get_real(i) for i in ids]
            sim.terminate()
        finally:
            sim.free()
    wall = time.perf_counter() - wall
    samples = {name: values[:, j] for j, name in enumerate(RECORD)}
    return HostRun(
        host="ecospy",
        time=np.arange(n) * step,
        columns=_align(samples, n, SAMPLED),
        wall_time=wall,
    )


def _check_platform(host: str) -> None:
    if platform.system() != "Linux" or platform.machine() not in ("x86_64", "AMD64"):
        raise HostUnavailable(
            f"{host}: ecospy ships Linux x86_64 (and Windows) binaries; this is "
            f"{platform.system()} {platform.machine()} (only Linux is wired up here)"
        )


def run_host(host: str, ssp: Path, stop: float, parameter_set: str) -> HostRun:
    """Run ``ssp`` to ``stop`` in ``host`` (one of ``HOSTS``)."""
    if host == "master":
        return run_master(ssp, stop)
    if host == "libcosim":
        return run_libcosim(ssp, stop)
    if host == "ecos":
        return run_ecos(ssp, stop, parameter_set)
    if host == "ecos-proxy":
        return run_ecos(ssp, stop, parameter_set, proxied=True)
    if host == "ecospy":
        return run_ecospy(ssp, stop, parameter_set)
    raise HostError(f"unknown host {host!r} (known: {', '.join(HOSTS)})")


def max_theta_difference(run: HostRun, reference: HostRun) -> float:
    """max_k |theta_run(t_k) - theta_reference(t_k)| [rad] over the common rows."""
    a, b = run["plant.theta"], reference["plant.theta"]
    if len(a) != len(b):
        raise HostError(f"{run.host}: {len(a)} rows, {reference.host}: {len(b)}")
    return float(np.max(np.abs(a - b)))
