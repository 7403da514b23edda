"""The cost of one FMI call on our FMUs, as the master makes it (the FMU's functions without
argtypes, ``ehss.cosim.master._unconverted``, on ctypes arguments converted once and
preallocated ctypes arrays): fmi2SetReal of every input, fmi2DoStep of 1 ms and fmi2GetReal of
every output, each timed alone, and "entry": fmi2SetReal on no instance, which the status shim
refuses at once (what ctypes and the call into the shim cost). Not a test: docs/performance.md
quotes it.

``python -m tests.fmi_call_cost FMU [FMU ...] [--steps N] [--repeat R] [--binding B]`` prints,
per FMU, the best over R runs of the median per call [us]. ``--binding fmpy`` makes the calls
through fmpy's CDLL functions instead (their argtypes convert every argument on each call, as
the master did before). ``EHSS_DIRECT_PATH=0`` in the environment keeps the status shim's calls
on pythonfmu's path (fmu_support/direct_path.c).
"""

from __future__ import annotations

import argparse
import ctypes
import statistics
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from ehss.cosim.master import _unconverted


def _medians(path: str, steps: int, binding: str) -> dict[str, float]:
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
    dll, c, h = fmu.dll, fmu.component, 1e-3
    n_in, n_out = len(inputs), len(outputs)
    if binding == "fmpy":
        set_real, get_real, do_step = dll.fmi2SetReal, dll.fmi2GetReal, dll.fmi2DoStep
        t_arg, h_arg, no_set_prior, none = None, h, 1, None
    else:
        set_real, get_real, do_step = (
            _unconverted(dll, name) for name in ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep")
        )
        c, n_in, n_out = ctypes.c_void_p(c), ctypes.c_size_t(n_in), ctypes.c_size_t(n_out)
        t_arg, h_arg = ctypes.c_double(0.0), ctypes.c_double(h)
        no_set_prior, none = ctypes.c_int(1), ctypes.c_void_p(None)
    clock = time.perf_counter_ns
    times: dict[str, list[int]] = {"setReal": [], "doStep": [], "getReal": [], "entry": []}
    for k in range(steps):
        if t_arg is not None:  # the master sets the time in place once a step
            t_arg.value = k * h
        t = clock()
        set_real(none, in_vr, n_in, in_val)  # no instance: the shim returns at once
        t0 = clock()
        s1 = set_real(c, in_vr, n_in, in_val)
        t1 = clock()
        s2 = do_step(c, k * h if t_arg is None else t_arg, h_arg, no_set_prior)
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
    parser.add_argument("--binding", choices=("master", "fmpy"), default="master")
    args = parser.parse_args()
    for path in args.fmus:
        runs = [_medians(path, args.steps, args.binding) for _ in range(args.repeat)]
        best = {name: min(r[name] for r in runs) for name in runs[0]}
        print(path, " ".join(f"{name} {us:.2f}" for name, us in best.items()))


if __name__ == "__main__":
    main()
