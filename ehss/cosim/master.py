"""A fixed-step co-simulation master on fmpy's FMU2Slave: runs whatever an SSD wires.

It knows FMUs and SSDs, not hydraulics. Each step k (t_k = start + k h, N = round((stop -
start) / h) steps):

- Gauss-Seidel (``order="gs"``): the components in SSD element order; each one's inputs are
  set from the latest outputs just before its doStep(t_k, h), and its outputs are read right
  after, so a component sees this step's outputs of the components before it (no loop delay
  along the order) and the previous step's of those after it.
- Jacobi (``order="jacobi"``): every component's inputs are set from the outputs read after
  step k-1 (after initialization for k = 0), then every component steps, then all outputs are
  read: one step of loop delay on every connection, as libcosim and ecos do.

Recording: row k holds the values at t_k. A component whose outputs feed only components after
it in the element order (a sampled-data stage such as a controller stepped before its plant)
is recorded after its doStep(t_k): its output u(t_k), held over [t_k, t_k + h]. Every other
component is recorded before its doStep(t_k): its state at t_k. Both orders use the same rule, so
their rows compare one to one. ``sampled`` overrides the choice.

Errors: a status worse than fmi2Warning raises ``SimulationError`` naming the instance, the FMI
function, the time and what the FMU logged (captured per instance by an fmpy logger callback);
``SimulationError.partial`` holds the rows completed before it. Ctrl-C ends the run after the
current step with ``SimulationInterrupted``, the same way. Instances are always terminated
and freed.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Collection, Iterator, Mapping, Sequence
from contextlib import ExitStack, contextmanager, suppress
from ctypes import CDLL, POINTER, c_double, c_int, c_size_t, c_uint, c_void_p
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ehss.cosim.fmi_values import fmi_integer_problem
from ehss.cosim.fmu_cache import extracted
from ehss.cosim.ssp import System, check_fmus, open_ssp

DEFAULT_STEP = 1e-3
ORDERS = ("gs", "jacobi")
_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")


class SimulationError(RuntimeError):
    """An FMU failed during a run; ``partial`` holds the rows completed before (or None)."""

    def __init__(self, message: str, partial: Result | None = None) -> None:
        super().__init__(message)
        self.partial = partial


class SimulationInterrupted(SimulationError):
    """The run was interrupted (Ctrl-C); ``partial`` holds the rows completed before."""


@dataclass
class Result:
    """Recorded values: ``values[k, j]`` is column ``names[j]`` ("component.variable") at
    ``time[k]``. ``complete`` is False for the part of a run that stopped early; then
    ``time_reached`` is the time every FMU had reached."""

    time: np.ndarray
    names: tuple[str, ...]
    values: np.ndarray
    complete: bool
    time_reached: float
    wall_time: float
    settings: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    step_times: dict[str, np.ndarray] | None = None  # [s] per doStep, when timing was asked

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.values[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"no recorded column '{name}'") from None

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def columns(self) -> dict[str, np.ndarray]:
        """Every column by name, ``time`` first."""
        return {"time": self.time, **{n: self.values[:, j] for j, n in enumerate(self.names)}}


# -- one FMU instance -----------------------------------------------------------------------


class _Instance:
    """An instantiated FMU with its log, its value references and its buffers."""

    def __init__(self, name: str, md: Any, unzip_dir: str) -> None:
        from fmpy.fmi2 import FMU2Slave

        from ehss.cosim.fmu_instance import logging_callbacks

        self.name = name
        self.md = md
        self.model = md.coSimulation.modelIdentifier
        self.variables = {v.name: v for v in md.modelVariables}
        self.log: deque[tuple[int, str]] = deque(maxlen=200)
        self.phase = "loaded"
        self.fmu = FMU2Slave(
            guid=md.guid, unzipDirectory=unzip_dir, modelIdentifier=self.model, instanceName=name
        )
        self._callbacks = logging_callbacks(self._logger)  # kept alive as long as the instance
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=False)
        self.phase = "instantiated"
        # the step's three calls, bound once without fmpy's argtypes: every argument is a
        # ctypes object converted once (see _unconverted)
        dll = self.fmu.dll
        self.c = c_void_p(self.fmu.component)
        self.get_real = _unconverted(dll, "fmi2GetReal")
        self.set_real = _unconverted(dll, "fmi2SetReal")
        self.do_step = _unconverted(dll, "fmi2DoStep")
        # the exchange plan, set by _wire before the loop
        self.sampled = False  # recorded after its step (see the module docstring)
        self.out_n = 0  # variables read after each step, into its slice of the shared array
        self.out_count = c_size_t(0)  # out_n as the calls' size_t
        self.out_vr: Any = None
        self.out_ptr: Any = None
        self.in_n = 0  # inputs set before each step, from the shared array
        self.in_count = c_size_t(0)
        self.in_vr: Any = None
        self.in_src: np.ndarray | None = None  # where to gather them from, if not in place
        self.in_buf = np.empty(0)
        self.in_ptr: Any = None

    def _logger(self, status: int, text: str) -> None:
        self.log.append((int(status), text))

    def messages(self) -> str:
        """What the FMU logged that explains a failure: its errors, else its last message."""
        bad = [m for s, m in self.log if s >= 2]
        picked = bad[-3:] if bad else [m for _, m in self.log][-1:]
        return "; ".join(picked) if picked else "(the FMU logged no message)"

    def failure(self, function: str, t: float, status: int | None) -> str:
        label = f" with status {_STATUS[status]}" if status is not None and status < 6 else ""
        return (
            f"FMU instance '{self.name}' ({self.model}): {function} failed{label} at "
            f"t = {t!r} s: {self.messages()}"
        )

    def real_vr(self, var: str, what: str) -> int:
        v = self.variables.get(var)
        if v is None:
            raise SimulationError(f"{what}: '{self.name}' ({self.model}) has no variable '{var}'")
        if v.type != "Real":
            raise SimulationError(
                f"{what}: {self.name}.{var} is {v.type}; only Real variables "
                "are exchanged and recorded"
            )
        return int(v.valueReference)

    def set_value(self, var: str, value: Any, what: str) -> None:
        """Set one parameter or start value (initialization mode), by its declared type."""
        v = self.variables.get(var)
        if v is None:
            raise SimulationError(f"{what}: '{self.name}' ({self.model}) has no variable '{var}'")
        vr = [int(v.valueReference)]
        if v.type == "Real":
            self.fmu.setReal(vr, [float(value)])
        elif v.type in ("Integer", "Enumeration"):
            problem = fmi_integer_problem(value)
            if problem is not None:  # never wrapped modulo 2**32 by ctypes
                whole = isinstance(value, float) and value.is_integer()
                shown = repr(int(value) if whole else value)
                raise SimulationError(f"{what}: {self.name}.{var} is {v.type}; {shown} {problem}")
            self.fmu.setInteger(vr, [int(float(value)) if not isinstance(value, int) else value])
        elif v.type == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        else:
            self.fmu.setString(vr, [str(value)])

    def close(self) -> None:
        """Terminate (if initialized) and free, whatever state the instance is in."""
        if self.phase == "initialized":
            with suppress(Exception):  # an FMU that fails to terminate is still freed
                self.fmu.terminate()
        from ehss.cosim.fmu_instance import release_logging

        if self.phase != "loaded":
            with suppress(Exception):
                self.fmu.freeInstance()
        release_logging(self._callbacks)
        self.phase = "freed"


def _unconverted(dll: CDLL, name: str) -> Any:
    """The FMU's function ``name`` as a ctypes function without argtypes (restype c_int, the
    fmi2Status), a new object beside fmpy's ``dll.<name>``.

    fmpy's functions convert every argument through their argtypes on each call (a c_void_p,
    c_size_t or c_double built per argument: about 0.6 us a call); this one passes the ctypes
    objects it is given as they are, so every argument must be one already of the C type
    (c_void_p, c_size_t, c_double, c_int, the arrays and pointers): a Python int would be
    passed as a C int. Like fmpy's, it is a CDLL function: the GIL is released around the
    call. fmpy's FMI call logging (``fmiCallLogger``) wraps only FMU2Slave's methods, which
    the step loop does not call (and the master offers no such logging)."""
    return dll[name]  # CDLL.__getitem__: a fresh function object, argtypes None


# -- plan of a run ------------------------------------------------------------------------


def _parameter_values(
    system: System, parameter_set: str | None
) -> tuple[str | None, dict[str, dict[str, Any]]]:
    names = system.parameter_set_names()
    if parameter_set is None:
        if len(names) > 1:
            raise SimulationError(
                f"system '{system.name}' has parameter sets {', '.join(names)}: choose one"
            )
        parameter_set = names[0] if names else None
    elif parameter_set not in names:
        known = ", ".join(names) if names else "none"
        raise SimulationError(
            f"system '{system.name}' has no parameter set '{parameter_set}' (it has: {known})"
        )
    values: dict[str, dict[str, Any]] = {}
    for comp in system.components:
        params = comp.parameter_sets.get(parameter_set, ()) if parameter_set else ()
        values[comp.name] = {p.name: p.value for p in params}
    return parameter_set, values


def _sampled_components(system: System) -> set[str]:
    """Components with outputs connected, all to components later in the element order."""
    position = {c.name: i for i, c in enumerate(system.components)}
    consumers: dict[str, list[str]] = {}
    for con in system.connections:
        consumers.setdefault(con.start_element, []).append(con.end_element)
    return {
        name for name, ends in consumers.items() if all(position[e] > position[name] for e in ends)
    }


def _default_record(instances: Sequence[_Instance]) -> list[str]:
    return [
        f"{inst.name}.{v.name}"
        for inst in instances
        for v in inst.md.modelVariables
        if v.causality == "output" and v.type == "Real"
    ]


@contextmanager
def _instances(system: System, descriptions: Mapping[str, Any]) -> Iterator[list[_Instance]]:
    """Every component instantiated, freed on exit. Each distinct FMU is extracted once per
    process and reused by later runs (``ehss.cosim.fmu_cache``): its binary is loaded once."""
    with ExitStack() as stack:
        unzipped: dict[Path, str] = {}
        instances: list[_Instance] = []
        stack.callback(lambda: [inst.close() for inst in reversed(instances)])
        for comp in system.components:
            fmu = system.fmu_path(comp.name).resolve()
            if fmu not in unzipped:
                unzipped[fmu] = str(fmu if fmu.is_dir() else extracted(fmu))
            try:
                instances.append(_Instance(comp.name, descriptions[comp.name], unzipped[fmu]))
            except Exception as err:
                raise SimulationError(
                    f"FMU instance '{comp.name}': cannot instantiate {fmu.name}: {err}"
                ) from None
        yield instances


# -- the run ------------------------------------------------------------------------------------


def simulate(
    system: System,
    *,
    parameter_set: str | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    order: str = "gs",
    step: float | None = None,
    start: float | None = None,
    stop: float | None = None,
    record: Sequence[str] | None = None,
    sampled: Collection[str] | None = None,
    quiet: bool = False,
    descriptions: Mapping[str, Any] | None = None,
    timing: bool = False,
) -> Result:
    """Run ``system`` with a fixed step and return the recorded values.

    ``parameter_set``: the set to apply (default: the only one; none if there is none);
    ``overrides`` ``{component: {variable: value}}`` are applied after it. ``step`` defaults to
    the SSD's baseStepSize, else 1e-3 s; ``start``/``stop`` to its DefaultExperiment.
    ``record``: "component.variable" names (default: every Real output of every component).
    ``sampled``: components recorded after their step (default: see the module docstring).
    ``descriptions``: the components' fmpy model descriptions, if already read by
    ``ehss.cosim.ssp.check_fmus`` (else the system is checked here).
    """
    if order not in ORDERS:
        raise SimulationError(f"order must be one of {', '.join(ORDERS)}, not {order!r}")
    h = float(step if step is not None else system.step_size or DEFAULT_STEP)
    t0 = float(start if start is not None else system.start_time)
    t_end = stop if stop is not None else system.stop_time
    if t_end is None:
        raise SimulationError(f"system '{system.name}' has no stopTime: give a stop time")
    if not (math.isfinite(h) and h > 0.0):
        raise SimulationError(f"step size {h!r} must be positive and finite")
    steps = (float(t_end) - t0) / h
    n = round(steps)
    if n < 1:
        raise SimulationError(f"stop time {t_end!r} leaves no step after start time {t0!r}")
    if abs(steps - n) > 1e-6:  # a fixed-step run ends on its grid, never a step past stop
        below, above = (f"{t0 + k * h:.12g}" for k in (math.floor(steps), math.ceil(steps)))
        raise SimulationError(
            f"stop time {t_end!r} is {steps:.6g} steps of {h!r} s after start time {t0!r}, "
            f"not a whole number: give a stop time on the step grid, such as {below} or {above}"
        )
    set_name, values = _parameter_values(system, parameter_set)
    overrides = {c: dict(v) for c, v in (overrides or {}).items()}
    for comp in overrides:
        system.component(comp)  # an unknown component is an error
    if descriptions is None:
        descriptions = check_fmus(system)
    settings = {
        "system": system.name,
        "parameter_set": set_name,
        "overrides": overrides,
        "order": order,
        "step": h,
        "start": t0,
        "stop": t0 + n * h,
        "steps": n,
    }
    with _instances(system, descriptions) as instances:
        return _run(
            system,
            instances,
            values,
            overrides,
            order,
            h,
            t0,
            n,
            record,
            sampled,
            quiet,
            settings,
            timing,
        )


def simulate_ssp(path: Path, **kwargs: Any) -> Result:
    """Open the SSP package (``.ssp`` or folder) at ``path``, check it and ``simulate`` it."""
    with open_ssp(Path(path), check=False) as system:
        descriptions = check_fmus(system)
        result = simulate(system, descriptions=descriptions, **kwargs)
    result.settings["ssp"] = str(path)
    return result


def _run(
    system: System,
    instances: list[_Instance],
    values: Mapping[str, Mapping[str, Any]],
    overrides: Mapping[str, Mapping[str, Any]],
    order: str,
    h: float,
    t0: float,
    n: int,
    record: Sequence[str] | None,
    sampled: Collection[str] | None,
    quiet: bool,
    settings: dict[str, Any],
    timing: bool = False,
) -> Result:
    by_name = {inst.name: inst for inst in instances}
    step_times = {inst.name: _time_steps(inst, n) for inst in instances} if timing else None
    after = set(sampled) if sampled is not None else _sampled_components(system)
    for name in after:
        if name not in by_name:
            raise SimulationError(f"sampled: system '{system.name}' has no component '{name}'")

    record = list(record) if record is not None else _default_record(instances)
    index, vals = _wire(system, instances, record, after)

    raw = np.empty((n + 1, len(index)))  # raw[j]: everything read after step j-1 (j=0: init)
    progress = [0]  # steps completed by every instance
    wall = time.perf_counter()

    def result(rows: int, error: str | None = None) -> Result:
        cols = []
        for col in record:
            comp, _, var = col.partition(".")
            j = index[(comp, var)]
            cols.append(raw[1 : rows + 1, j] if by_name[comp].sampled else raw[:rows, j])
        return Result(
            time=t0 + np.arange(rows) * h,
            names=tuple(record),
            values=np.column_stack(cols) if cols else np.empty((rows, 0)),
            complete=error is None,
            time_reached=t0 + rows * h,
            wall_time=time.perf_counter() - wall,
            settings={
                **settings,
                "record": list(record),
                "sampled": sorted(i.name for i in instances if i.sampled),
            },
            error=error,
            step_times=step_times,
        )

    try:
        with _sigint_between_steps() as stop_requested:
            _initialize(instances, values, overrides, t0, t0 + n * h)
            raw[0] = vals
            _loop(instances, vals, raw, order, h, t0, n, quiet, progress, stop_requested)
    except _StepFailure as fail:
        raise SimulationError(fail.message, result(fail.k, fail.message)) from None
    except KeyboardInterrupt:
        message = f"interrupted at t = {t0 + progress[0] * h!r} s"
        raise SimulationInterrupted(message, result(progress[0], message)) from None
    return result(n)


def _time_steps(inst: _Instance, n: int) -> np.ndarray:
    """Wrap the instance's fmi2DoStep so that each call's duration lands in the array returned."""
    durations = np.zeros(n)
    call = inst.do_step
    clock = time.perf_counter
    count = [0]

    def timed(c: Any, t: Any, h: Any, no_set_prior: Any) -> int:
        start = clock()
        status = call(c, t, h, no_set_prior)
        durations[count[0]] = clock() - start
        count[0] += 1
        return status

    inst.do_step = timed
    return durations


def _initialize(
    instances: list[_Instance],
    values: Mapping[str, Mapping[str, Any]],
    overrides: Mapping[str, Mapping[str, Any]],
    t0: float,
    t_end: float,
) -> None:
    """setupExperiment, enterInitializationMode, parameter set then overrides,
    exitInitializationMode for each instance; then every instance's first read."""
    for inst in instances:
        where = "fmi2SetupExperiment"
        try:
            inst.fmu.setupExperiment(startTime=t0, stopTime=t_end)
            where = "fmi2EnterInitializationMode"
            inst.fmu.enterInitializationMode()
            inst.phase = "initialized"
            for what, table in (("parameter set", values), ("override", overrides)):
                for var, value in table.get(inst.name, {}).items():
                    where = f"fmi2Set* of {what} value {var} = {value!r}"
                    inst.set_value(var, value, what)
            where = "fmi2ExitInitializationMode"
            inst.fmu.exitInitializationMode()
        except SimulationError:
            raise
        except Exception as err:  # fmpy's FMICallException: status > warning
            raise SimulationError(inst.failure(where, t0, getattr(err, "status", None))) from None
    for inst in instances:
        if inst.out_n:
            _check(
                inst,
                inst.get_real(inst.c, inst.out_vr, inst.out_count, inst.out_ptr),
                "fmi2GetReal",
                t0,
            )


def _wire(
    system: System, instances: list[_Instance], record: Sequence[str], after: Collection[str]
) -> tuple[dict[tuple[str, str], int], np.ndarray]:
    """Resolve value references and set up each instance's buffers; returns the position of
    every read variable in the shared array ``vals``, and ``vals``.

    Each instance reads its connected outputs and recorded variables with one fmi2GetReal
    straight into its contiguous slice of ``vals``, and sets its inputs with one fmi2SetReal.
    Its inputs are ordered by where their sources sit in ``vals``: when they are one contiguous
    run there (the usual case: a component's inputs fed by another's outputs), fmi2SetReal reads
    them straight from ``vals``; otherwise from a buffer gathered out of it with a precomputed
    index (``in_src``).
    """
    by_name = {inst.name: inst for inst in instances}
    wanted: dict[str, list[str]] = {inst.name: [] for inst in instances}
    for con in system.connections:
        if con.start_connector not in wanted[con.start_element]:
            wanted[con.start_element].append(con.start_connector)
    for col in record:
        comp, _, var = col.partition(".")
        if comp not in by_name or not var:
            raise SimulationError(f"record: '{col}' is not 'component.variable' of this system")
        if var not in wanted[comp]:
            wanted[comp].append(var)
    index: dict[tuple[str, str], int] = {}
    for inst in instances:
        for var in wanted[inst.name]:
            inst.real_vr(var, "record")
            index[(inst.name, var)] = len(index)
    vals = np.zeros(len(index))
    for inst in instances:
        names = wanted[inst.name]
        lo = index[(inst.name, names[0])] if names else 0
        inst.out_n = len(names)
        inst.out_count = c_size_t(inst.out_n)
        inst.out_vr = (c_uint * max(1, len(names)))(*[inst.real_vr(v, "record") for v in names])
        inst.out_ptr = vals[lo:].ctypes.data_as(POINTER(c_double))
        feeds = sorted(
            (c for c in system.connections if c.end_element == inst.name),
            key=lambda c: index[(c.start_element, c.start_connector)],
        )
        inst.in_n = len(feeds)
        inst.in_count = c_size_t(inst.in_n)
        inst.in_vr = (c_uint * max(1, len(feeds)))(
            *[inst.real_vr(c.end_connector, "connection") for c in feeds]
        )
        src = [index[(c.start_element, c.start_connector)] for c in feeds]
        first = src[0] if src else 0
        if src == list(range(first, first + len(src))):
            inst.in_src, inst.in_buf = None, np.empty(0)  # one run of vals: read in place
            inst.in_ptr = vals[first:].ctypes.data_as(POINTER(c_double))
        else:
            inst.in_src = np.array(src, dtype=np.intp)
            inst.in_buf = np.zeros(len(feeds))
            inst.in_ptr = inst.in_buf.ctypes.data_as(POINTER(c_double))
        inst.sampled = inst.name in after

    return index, vals


@contextmanager
def _sigint_between_steps() -> Iterator[list[bool]]:
    """Defer Ctrl-C to the end of the current step.

    Most of a run's time is spent inside the FMUs, and a KeyboardInterrupt raised in an FMU's
    own Python code (pythonfmu runs in this interpreter) kills that instance with fmi2Fatal.
    So the first SIGINT only sets the flag this yields, which the loop checks after each step;
    a second one interrupts at once. Outside the main thread signals stay as they are.
    """
    flag = [False]
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = signal.getsignal(signal.SIGINT)

    def note(signum: int, frame: Any) -> None:
        if flag[0]:
            raise KeyboardInterrupt
        flag[0] = True

    signal.signal(signal.SIGINT, note)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


class _StepFailure(Exception):
    def __init__(self, k: int, message: str) -> None:
        super().__init__(message)
        self.k, self.message = k, message


def _check(inst: _Instance, status: int, function: str, t: float) -> None:
    if status > 1:
        raise SimulationError(inst.failure(function, t, status))


def _loop(
    instances: list[_Instance],
    vals: np.ndarray,
    raw: np.ndarray,
    order: str,
    h: float,
    t0: float,
    n: int,
    quiet: bool,
    progress: list[int],
    stop_requested: list[bool],
) -> None:
    """The step loop: no allocation, no name lookups; ``progress[0]`` counts completed steps.
    A Ctrl-C noted in ``stop_requested`` ends it between two steps (KeyboardInterrupt)."""
    from tqdm import tqdm

    disable = quiet or not sys.stderr.isatty()
    chunk = max(1, n // 500)
    gs = order == "gs"
    take = vals.take
    # everything a step reads of an instance, bound once
    plan = [
        (
            inst,
            inst.c,
            inst.in_n,
            inst.in_src,
            inst.in_buf,
            inst.set_real,
            inst.in_vr,
            inst.in_count,
            inst.in_ptr,
            inst.do_step,
            inst.out_n if gs else 0,
            inst.get_real,
            inst.out_vr,
            inst.out_count,
            inst.out_ptr,
        )
        for inst in instances
    ]
    reads = [
        (inst, inst.c, inst.get_real, inst.out_vr, inst.out_count, inst.out_ptr)
        for inst in instances
        if inst.out_n and not gs
    ]
    # doStep's arguments as the C types: the time set in place each step, h and fmi2True
    t_arg, h_arg, no_set_prior = c_double(t0), c_double(h), c_int(1)
    with tqdm(
        total=n, unit="step", delay=1.0, disable=disable, file=sys.stderr, leave=False
    ) as bar:
        for k in range(n):
            t = t0 + k * h
            t_arg.value = t
            for entry in plan:
                (inst, c, in_n, src, buf, set_real, in_vr, in_count, in_ptr, do_step, out_n,
                 get_real, out_vr, out_count, out_ptr) = entry  # fmt: skip
                if in_n:
                    if src is not None:
                        take(src, None, buf)
                    status = set_real(c, in_vr, in_count, in_ptr)
                    if status > 1:
                        raise _StepFailure(k, inst.failure("fmi2SetReal", t, status))
                status = do_step(c, t_arg, h_arg, no_set_prior)
                if status > 1:
                    raise _StepFailure(k, inst.failure("fmi2DoStep", t, status))
                if out_n:
                    status = get_real(c, out_vr, out_count, out_ptr)
                    if status > 1:
                        raise _StepFailure(k, inst.failure("fmi2GetReal", t, status))
            for inst, c, get_real, out_vr, out_count, out_ptr in reads:  # Jacobi: after each step
                status = get_real(c, out_vr, out_count, out_ptr)
                if status > 1:
                    raise _StepFailure(k, inst.failure("fmi2GetReal", t, status))
            raw[k + 1] = vals
            progress[0] = k + 1
            if stop_requested[0]:
                raise KeyboardInterrupt
            if k % chunk == 0:
                bar.update(k + 1 - bar.n)
