"""The cost of one FMI call on our FMUs, as the master makes it (fmpy's CDLL functions on
preallocated ctypes arrays): fmi2SetReal of every input, fmi2DoStep of 1 ms and fmi2GetReal of
every output, each timed alone, and "entry": fmi2SetReal on no instance, which the status shim
refuses at once (what ctypes and the call into the shim cost). Not a test: docs/performance.md
quotes it.

``python -m tests.fmi_call_cost FMU [FMU ...] [--steps N] [--repeat R]`` prints, per FMU, the
best over R runs of the median per call [us]. ``EHSS_DIRECT_PATH=0`` in the environment keeps
the status shim's calls on pythonfmu's path (fmu_support/direct_path.c).
"""

from __future__ import annotations

import argparse
import ctypes
import statistics
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def _medians(path: str, steps: int) -> dict[str, float]:
    folder = extract(path)
    md = read_model_description(folder)
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=folder,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="cost",
    )
    fmu.instantiate(loggingOn=False)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    in_vr = (ctypes.c_uint * len(inputs))(*[v.valueReference for v in inputs])
    in_val = (ctypes.c_double * len(inputs))(*[float(v.start or 0.0) for v in inputs])
    out_vr = (ctypes.c_uint * len(outputs))(*[v.valueReference for v in outputs])
    out_val = (ctypes.c_double * len(outputs))()
    dll, c = fmu.dll, fmu.component
    set_real, get_real, do_step = dll.fmi2SetReal, dll.fmi2GetReal, dll.fmi2DoStep
    clock = time.perf_counter_ns
    times: dict[str, list[int]] = {"setReal": [], "doStep": [], "getReal": [], "entry": []}
    n_in, n_out, h = len(inputs), len(outputs), 1e-3
    for k in range(steps):
        t = clock()
        set_real(None, in_vr, n_in, in_val)  # no instance: the shim returns at once
        t0 = clock()
        s1 = set_real(c, in_vr, n_in, in_val)
        t1 = clock()
        s2 = do_step(c, k * h, h, 1)
        t2 = clock()
        s3 = get_real(c, out_vr, n_out, out_val)
        t3 = clock()
        if s1 or s2 or s3:
            raise RuntimeError(f"{path}: a call failed at step {k} ({s1}, {s2}, {s3})")
        times["setReal"].append(t1 - t0)
        times["doStep"].append(t2 - t1)
        times["getReal"].append(t3 - t2)
        times["entry"].append(t0 - t)
    fmu.terminate()
    fmu.freeInstance()
    return {name: statistics.median(ns) / 1e3 for name, ns in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmus", nargs="+")
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    for path in args.fmus:
        runs = [_medians(path, args.steps) for _ in range(args.repeat)]
        best = {name: min(r[name] for r in runs) for name in runs[0]}
        print(path, " ".join(f"{name} {us:.2f}" for name, us in best.items()))


if __name__ == "__main__":
    main()
