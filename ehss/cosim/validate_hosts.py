"""One FMU on its reference inputs in other hosts than ``fmpy.simulate_fmu``, recorded as it
records: row 0 holds the outputs after initialization, row k those after k steps, the inputs of
row k - 1 applied before step k (the inputs are given at the step points, so no host has to
interpolate them).

Hosts (``FMU_HOSTS``): ``fmpy`` (``fmpy.simulate_fmu``, what ``ehss validate`` runs),
``libcosim`` (libcosimpy: one local slave, the inputs set by an override manipulator, integer
nanosecond time) and ``ecospy`` (ecos's engine through ecospy, in this process). These are what
``ehss validate --spread`` compares to measure the legitimate spread of a result.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

FMU_HOSTS = ("fmpy", "libcosim", "ecospy")


def _as_result(times: np.ndarray, names: Sequence[str], values: np.ndarray) -> np.ndarray:
    """A structured array like fmpy's result: ``time`` then ``names``."""
    dtype = [("time", float), *((n, float) for n in names)]
    out = np.empty(len(times), dtype=dtype)
    out["time"] = times
    for j, name in enumerate(names):
        out[name] = values[:, j]
    return out


def _input_rows(inputs: np.ndarray | None, times: np.ndarray) -> dict[str, np.ndarray]:
    """Each input column at the step points (linear interpolation, exact on a matching grid)."""
    if inputs is None:
        return {}
    return {n: np.interp(times, inputs["time"], inputs[n]) for n in inputs.dtype.names[1:]}


def _steps(opts: Mapping[str, float]) -> tuple[int, float]:
    h = float(opts["StepSize"])
    n = round((opts["StopTime"] - opts["StartTime"]) / h)
    if n < 1:
        raise ValueError(f"StopTime - StartTime leaves no step of {h!r} s")
    return n, h


def run_libcosim(
    fmu: Path,
    inputs: np.ndarray | None,
    opts: Mapping[str, float],
    outputs: Sequence[str],
    start_values: Mapping[str, float] | None = None,
) -> np.ndarray:
    """``fmu`` alone in libcosim, its inputs overridden before each step. libcosim's observers
    see a slave's values only after a step, so row 0 (the outputs after initialization, before
    any step) is taken from fmpy; rows 1 .. N are libcosim's."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    n, h = _steps(opts)
    start = float(opts["StartTime"])
    times = start + np.arange(n + 1) * h
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(round(h * 1e9))
    index = execution.add_local_slave(CosimLocalSlave(str(Path(fmu).resolve()), "m"))
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    missing = [name for name in (*outputs, *(start_values or {})) if name not in refs]
    if missing:
        raise ValueError(f"{Path(fmu).name} has no variable(s) {', '.join(missing)}")
    for name, value in (start_values or {}).items():
        execution.real_initial_value(index, refs[name], float(value))
    override = CosimManipulator.create_override()
    execution.add_manipulator(override)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    signals = _input_rows(inputs, times)
    in_refs = [refs[name] for name in signals]
    out_refs = [refs[name] for name in outputs]
    for ref, column in zip(in_refs, signals.values(), strict=True):
        execution.real_initial_value(index, ref, float(column[0]))  # initialization sees t_0
    values = np.empty((n + 1, len(outputs)))
    for k in range(n):
        if signals:
            override.slave_real_values(index, in_refs, [float(s[k]) for s in signals.values()])
        if not execution.step():
            raise RuntimeError(f"libcosim: step {k + 1} of {Path(fmu).name} failed")
        values[k + 1] = observer.last_real_values(index, out_refs)
    values[0] = _initial_outputs(fmu, inputs, opts, outputs, start_values)  # not observable
    del observer, override, execution
    return _as_result(times, outputs, values)


def _initial_outputs(
    fmu: Path,
    inputs: np.ndarray | None,
    opts: Mapping[str, float],
    outputs: Sequence[str],
    start_values: Mapping[str, float] | None,
) -> np.ndarray:
    from ehss.cosim.validate import simulate

    one = dict(opts) | {"StopTime": opts["StartTime"] + opts["StepSize"]}
    row = simulate(fmu, inputs, one, list(outputs), start_values)[0]
    return np.array([row[name] for name in outputs])


def run_ecospy(
    fmu: Path,
    inputs: np.ndarray | None,
    opts: Mapping[str, float],
    outputs: Sequence[str],
    start_values: Mapping[str, float] | None = None,
) -> np.ndarray:
    """``fmu`` alone in ecos's engine (ecospy), its inputs set before each step."""
    import ctypes

    from ehss.cosim.hosts import tbb_folder

    folder = tbb_folder()
    if folder is not None:
        ctypes.CDLL(str(folder / "libtbb.so.12"), mode=ctypes.RTLD_GLOBAL)
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    n, h = _steps(opts)
    start = float(opts["StartTime"])
    times = start + np.arange(n + 1) * h
    EcosLib.set_log_level("warn")
    structure = EcosSimulationStructure()
    structure.add_model("m", str(Path(fmu).resolve()))
    if start_values:
        structure.add_parameter_set("p", {f"m::{k}": float(v) for k, v in start_values.items()})
    sim = EcosSimulation(structure=structure, step_size=h)
    signals = _input_rows(inputs, times)
    values = np.empty((n + 1, len(outputs)))
    try:
        for name, column in signals.items():
            sim.set_real(f"m::{name}", float(column[0]))
        if not sim.init(start_time=start, parameter_set="p" if start_values else None):
            raise RuntimeError(f"ecospy: init failed: {EcosLib.get_last_error()}")
        for k in range(n + 1):
            if k > 0:
                for name, column in signals.items():
                    sim.set_real(f"m::{name}", float(column[k - 1]))
                sim.step()
            values[k] = [sim.get_real(f"m::{name}") for name in outputs]
        sim.terminate()
    finally:
        sim.free()
    return _as_result(times, outputs, values)


def run_on(
    host: str,
    fmu: Path,
    inputs: np.ndarray | None,
    opts: Mapping[str, float],
    outputs: Sequence[str],
    start_values: Mapping[str, Any] | None = None,
) -> np.ndarray:
    """``fmu`` on ``inputs`` in ``host`` (one of ``FMU_HOSTS``)."""
    if host == "fmpy":
        from ehss.cosim.validate import simulate

        return simulate(fmu, inputs, opts, list(outputs), start_values)
    if host == "libcosim":
        return run_libcosim(fmu, inputs, opts, outputs, start_values)
    if host == "ecospy":
        return run_ecospy(fmu, inputs, opts, outputs, start_values)
    raise ValueError(f"unknown host {host!r} (known: {', '.join(FMU_HOSTS)})")
