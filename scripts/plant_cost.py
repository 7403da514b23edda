"""Cost and accuracy of the plant FMU's integrator (issue 2): microseconds per 1 ms doStep under
fmpy (median and p99 of a 10 s run with u = 2 sin(2 pi t) V, disturbances on), and the max
|theta| error of the default tolerance against rel_tol = 1e-12 over 2 s.

    .venv/bin/python scripts/plant_cost.py [--fmu fmus/EhssPlant.fmu]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from ehss.fmu_instance import instance
from fmu_support.timegrid import snapped_interval
from plant_fmu.model import EhssPlant

H = 1e-3


def u_test(t: float) -> float:
    return 2.0 * math.sin(2.0 * math.pi * t)


def fmu_step_times(path: str, c_f: float, seconds: float = 10.0) -> np.ndarray:
    times = []
    with instance(path) as fmu:
        fmu.initialize(c_f=c_f)
        vr_u = [fmu.vr["u"]]
        for k in range(round(seconds / H)):
            t = k * H
            fmu.fmu.setReal(vr_u, [u_test(t)])
            start = time.perf_counter()
            fmu.fmu.doStep(t, H)
            times.append(time.perf_counter() - start)
    return np.array(times) * 1e6


def core_error(c_f: float, seconds: float = 2.0) -> float:
    def run(**params: float) -> np.ndarray:
        plant = EhssPlant(c_f=c_f, **params)
        out = []
        for k in range(round(seconds / H)):
            t, h = snapped_interval(k * H, H)
            plant.step(t, h, u_test(k * H))
            out.append(plant.theta)
        return np.array(out)

    return float(np.max(np.abs(run() - run(rel_tol=1e-12))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", default="fmus/EhssPlant.fmu")
    args = parser.parse_args()
    print("| c_f [s/rad] | doStep median [us] | doStep p99 [us] | max error vs 1e-12 [rad] |")
    print("| --- | --- | --- | --- |")
    for c_f in (0.0, 100.0):
        us = fmu_step_times(args.fmu, c_f)
        print(
            f"| {c_f:g} | {np.median(us):.1f} | {np.percentile(us, 99):.1f} | "
            f"{core_error(c_f):.2e} |"
        )


if __name__ == "__main__":
    main()
