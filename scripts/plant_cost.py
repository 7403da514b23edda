"""Cost and accuracy of the plant FMU's integrator: microseconds per 1 ms doStep under
fmpy (median and p99 of a ``--stop`` s run, 10 by default, with u = 2 sin(2 pi t) V,
disturbances on), and the max |theta| error of the default tolerance against rel_tol = 1e-12 over
2 s (or ``--stop`` if shorter). With --stiffness: the
integrator's trial steps per 1 ms step (mean and worst of 300 steps, 20 beyond the limit,
u = 5 sin(2 pi t) V) for parameter sets towards the stiffness limit of plant_fmu/stiffness.py,
and their largest rate. With --tolerances: the doStep cost at rel_tol 1e-6 ... 1e-12 in the
ARC's slow loop on the true-friction plant (its command u, recorded once from
fmus/arc_slow.ssp in Gauss-Seidel order, replayed into a fresh plant FMU per run): the median
doStep of a run, best of 5 runs in alternated order, and its ratio to rel_tol 1e-6.

    .venv/bin/python scripts/plant_cost.py [--fmu fmus/EhssPlant.fmu] [--stop 10] [--stiffness]
    .venv/bin/python scripts/plant_cost.py --tolerances --stop 20
"""

from __future__ import annotations

import math
import time

import numpy as np
from study_runner import study_parser

from ehss.cosim.fmu_instance import instance
from fmu_support.timegrid import snapped_interval
from plant_fmu.integrator import DormandPrince
from plant_fmu.model import EhssPlant
from plant_fmu.stiffness import MAX_RATE, rates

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


STIFF_CASES: tuple[dict[str, float], ...] = (
    {},
    {"rel_tol": 1e-14},
    {"J": 1e-5},
    {"c_f": 3e4},
    {"J": 1e-6},
    {"c_f": 3e5},
    {"c_f": 1e6},
)


def trial_steps(steps: int = 300, **params: float) -> str:
    """Mean and worst trial steps per 1 ms step of the plant core, or where it gave up."""
    plant = EhssPlant.__new__(EhssPlant)  # skip the stiffness refusal: measure what it refuses
    plant.params = {**EhssPlant().params, **params}
    plant._coefficients()
    rtol = plant.params["rel_tol"]
    solver = DormandPrince(rtol, (rtol, rtol, rtol * plant.params["P_s"]))
    count = [0]
    trial = solver.trial

    def counted(*args: object) -> object:
        count[0] += 1
        return trial(*args)

    solver.trial = counted  # type: ignore[method-assign]
    plant._solver = solver
    plant.reset()
    per_step = []
    for k in range(steps):
        before = count[0]
        try:
            plant.step(k * H, H, 5.0 * math.sin(2.0 * math.pi * k * H))
        except FloatingPointError:
            return f"gave up in step {k}"
        per_step.append(count[0] - before)
    return f"{np.mean(per_step):.1f} / {max(per_step)}"


def stiffness_table() -> None:
    print("| parameters | largest rate [1/s] | trial steps per 1 ms step (mean / worst) |")
    print("| --- | --- | --- |")
    for params in STIFF_CASES:
        rate = max(rates({**EhssPlant().params, **params}).values())
        label = ", ".join(f"{k} = {v:g}" for k, v in params.items()) or "Table 1"
        steps = 300 if rate <= MAX_RATE else 20  # beyond the limit a step can take seconds
        print(f"| {label} | {rate:.3g} | {trial_steps(steps, **params)} |")


TOLERANCES = tuple(10.0**-k for k in range(6, 13))
ROUNDS = 5


def replayed_step_median(path: str, u: np.ndarray, plant: dict[str, float]) -> float:
    """Median doStep [us] of a fresh plant FMU driven by the command ``u`` (one per 1 ms)."""
    times = []
    with instance(path) as fmu:
        fmu.initialize(**plant)
        vr_u = [fmu.vr["u"]]
        for k in range(len(u) - 1):
            fmu.fmu.setReal(vr_u, [float(u[k])])
            start = time.perf_counter()
            fmu.fmu.doStep(k * H, H)
            times.append(time.perf_counter() - start)
    return float(np.median(times)) * 1e6


def tolerance_table(path: str, stop: float) -> None:
    from pathlib import Path

    from ehss.components.packages import load_table
    from ehss.cosim.master import simulate_ssp

    run = simulate_ssp(Path("fmus/arc_slow.ssp"), stop=stop, record=["ctrl.u"], quiet=True)
    plant = {k: float(v) for k, v in load_table()["scenarios"]["slow"]["plant"].items()}
    best = dict.fromkeys(TOLERANCES, math.inf)
    for r in range(ROUNDS):
        for tol in TOLERANCES if r % 2 == 0 else TOLERANCES[::-1]:
            us = replayed_step_median(path, run["ctrl.u"], {**plant, "rel_tol": tol})
            best[tol] = min(best[tol], us)
    print(f"ARC slow loop's command, c_f = 0, 0-{stop:g} s; best of {ROUNDS} run medians")
    print("| rel_tol | doStep median [us] | / rel_tol 1e-6 |")
    print("| ---: | ---: | ---: |")
    for tol in TOLERANCES:
        print(f"| {tol:g} | {best[tol]:.1f} | {best[tol] / best[TOLERANCES[0]]:.2f} |")


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=10.0)
    parser.add_argument("--fmu", default="fmus/EhssPlant.fmu")
    parser.add_argument("--stiffness", action="store_true", help="trial steps near the limit")
    parser.add_argument("--tolerances", action="store_true", help="doStep cost per rel_tol")
    args = parser.parse_args(argv)
    if args.tolerances:
        tolerance_table(args.fmu, args.stop)
        return
    if args.stiffness:
        stiffness_table()
        return
    print("| c_f [s/rad] | doStep median [us] | doStep p99 [us] | max error vs 1e-12 [rad] |")
    print("| --- | --- | --- | --- |")
    for c_f in (0.0, 100.0):
        us = fmu_step_times(args.fmu, c_f, args.stop)
        print(
            f"| {c_f:g} | {np.median(us):.1f} | {np.percentile(us, 99):.1f} | "
            f"{core_error(c_f, min(2.0, args.stop)):.2e} |"
        )


if __name__ == "__main__":
    main()
