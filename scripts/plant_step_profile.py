"""Where the plant FMU's doStep goes, part by part, in the ARC slow loop.

The ARC loop's command u (``--ssp``, default ``fmus/arc_slow.ssp``, Gauss-Seidel, ``--stop`` s)
is recorded once and replayed, one value per 1 ms step, into a fresh plant (the slow
scenario's parameters) per pass; each pass times one layer of the same trajectory per step
with ``perf_counter_ns`` (the replay is deterministic, so every pass steps through the same
states):

- ``FMI doStep``: the plant FMU's (``--fmu``) fmi2DoStep as the master calls it
  (``ehss.cosim.master``'s binding), timed around the call as ``ehss bench`` times it;
- ``slave do_step``: the slave's Python method (``plant_fmu/slave.py`` on
  ``fmu_support/slave.py``) in this process, without the FMU;
- its parts, called one by one as ``TableSlave._step`` calls them: ``advance`` (the core's
  step), ``publish``, the finiteness check of the outputs;
- the core's step (``plant_fmu/model.py``) and the integrator's ``integrate`` inside it
  (``plant_fmu/integrator.py``); the run's trial steps replayed on the plant and on a
  right-hand side that returns a constant: the right-hand side's own work per trial, and the
  stages' arithmetic with the calls.

Prints the median per step [us] of each, best of ``--repeat`` rounds (every pass once per
round, the order rotated), and the differences that make the breakdown (the FMI call's own
cost, do_step's checks, the step's code around ``integrate``).

    .venv/bin/python scripts/plant_step_profile.py [--stop 10] [--repeat 5]
        [--ssp fmus/arc_slow.ssp] [--fmu fmus/EhssPlant.fmu] [--binding master|fmpy]
        [--fmi-only]

``--fmi-only`` times the FMI doStep alone, of any build of the plant FMU (another commit's
``fmus/EhssPlant.fmu``, with ``--binding fmpy`` as the master called it there), on the command
recorded with this tree's loop.
"""

from __future__ import annotations

import ctypes
import math
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from study_runner import study_parser

from ehss.components.packages import load_table
from ehss.cosim.fmu_instance import instance
from ehss.cosim.master import _unconverted, simulate_ssp
from fmu_support.slave import _NS
from plant_fmu.integrator import DormandPrince
from plant_fmu.model import EhssPlant
from plant_fmu.slave import EhssPlantSlave

H = 1e-3
clock = time.perf_counter_ns


def _median_us(ns: list[int]) -> float:
    return statistics.median(ns) / 1e3


def fmi_pass(fmu_path: Path, u: np.ndarray, plant: dict[str, float], binding: str) -> float:
    """fmi2DoStep of the plant FMU, timed around the call: through the master's binding (its
    arguments ctypes objects converted once), or ``binding`` "fmpy": fmpy's functions, which
    convert them on each call (how the master called them before)."""
    times = []
    with instance(fmu_path, "plant") as fmu:
        fmu.initialize(**plant)
        dll = fmu.fmu.dll
        vr, value = (ctypes.c_uint * 1)(fmu.vr["u"]), (ctypes.c_double * 1)()
        if binding == "fmpy":
            set_real, do_step = dll.fmi2SetReal, dll.fmi2DoStep
            c, one, t_arg, h_arg, true = fmu.fmu.component, 1, None, H, 1
        else:
            set_real, do_step = _unconverted(dll, "fmi2SetReal"), _unconverted(dll, "fmi2DoStep")
            c, one = ctypes.c_void_p(fmu.fmu.component), ctypes.c_size_t(1)
            t_arg, h_arg, true = ctypes.c_double(0.0), ctypes.c_double(H), ctypes.c_int(1)
        perf = time.perf_counter
        for k in range(len(u)):
            value[0] = u[k]
            if t_arg is not None:
                t_arg.value = k * H
            if set_real(c, vr, one, value):
                raise RuntimeError(f"fmi2SetReal failed at step {k}")
            t = k * H if t_arg is None else t_arg
            start = perf()
            status = do_step(c, t, h_arg, true)
            times.append(round((perf() - start) * 1e9))
            if status:
                raise RuntimeError(f"fmi2DoStep failed at step {k}: {fmu.messages[-1:]}")
    return _median_us(times)


def initialized_slave(cls: Any, values: dict[str, float]) -> Any:
    """A slave of ``cls`` called directly (no FMU), its parameters set, initialized."""
    slave = cls(instance_name="probe", resources="/tmp", visible=False, logger=None)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    for name, value in values.items():
        setattr(slave, name, value)
    slave.exit_initialization_mode()
    return slave


def _slave(plant: dict[str, float]) -> EhssPlantSlave:
    return initialized_slave(EhssPlantSlave, plant)


def slave_pass(u: np.ndarray, plant: dict[str, float]) -> float:
    """The slave's do_step, in this process."""
    slave, times = _slave(plant), []
    vr = [v.value_reference for v in slave.vars.values() if v.name == "u"]
    for k in range(len(u)):
        slave.set_real(vr, [float(u[k])])
        start = clock()
        slave.do_step(k * H, H)
        times.append(clock() - start)
    return _median_us(times)


def slave_parts_ns(slave: Any, k: int) -> dict[str, int]:
    """Step k of what TableSlave._step calls, each part timed: advance, publish, the outputs'
    finiteness check [ns] (the slave's inputs already set)."""
    start_ns, end_ns = round(k * H * _NS), round((k * H + H) * _NS)
    t0 = start_ns / _NS
    a = clock()
    slave.advance(t0, end_ns / _NS - t0)
    b = clock()
    slave._next_ns = end_ns
    slave.publish()
    c = clock()
    math.isfinite(sum(slave._outputs(slave)))
    d = clock()
    return {"advance": b - a, "publish": c - b, "outputs check": d - c}


def parts_pass(u: np.ndarray, plant: dict[str, float]) -> dict[str, float]:
    """What TableSlave._step calls, one by one: advance, publish, the outputs' check."""
    slave = _slave(plant)
    times: dict[str, list[int]] = {"advance": [], "publish": [], "outputs check": []}
    for k in range(len(u)):
        slave.u = float(u[k])
        for name, ns in slave_parts_ns(slave, k).items():
            times[name].append(ns)
    return {name: _median_us(ns) for name, ns in times.items()}


class _TimedSolver(DormandPrince):
    """The plant's integrator with each integrate call timed and its evaluations counted."""

    def __init__(self, solver: DormandPrince, times: list[int]) -> None:
        super().__init__(solver.rel_tol, solver.abs_tol)
        self.times = times

    def integrate(self, *args: Any) -> Any:
        start = clock()
        result = super().integrate(*args)
        self.times.append(clock() - start)
        return result


def core_pass(u: np.ndarray, plant: dict[str, float]) -> dict[str, float]:
    """The core's step, and the integrate call inside it (its timer's own cost taken off)."""
    core, step_ns, integrate_ns = EhssPlant(**plant), [], []
    timed = EhssPlant(**plant)
    timed._solver = _TimedSolver(timed._solver, integrate_ns)
    empty = []
    for k in range(len(u)):
        t, uk = k * H, float(u[k])
        a = clock()
        core.step(t, H, uk)
        b = clock()
        step_ns.append(b - a)
        timed.step(t, H, uk)
        c = clock()
        empty.append(clock() - c)
    overhead = statistics.median(empty)
    return {
        "core step": _median_us(step_ns),
        "integrate": _median_us([n - overhead for n in integrate_ns]),
    }


class _ConstantRhs:
    """Stands for the plant in a trial: a right-hand side that returns a constant."""

    @staticmethod
    def derivative(
        t: float, omega: float, p_L: float, u: float, mode: int
    ) -> tuple[float, float, float]:
        return 0.5, -0.25, 1e3


def trial_split(u: np.ndarray, plant: dict[str, float]) -> dict[str, float]:
    """The integrator's trial steps of the run, recorded, then replayed twice: on the plant,
    and on a right-hand side that returns a constant at once (the same calls and the same
    stage arithmetic: float operations cost the same whatever the values). Per trial [us]; the
    difference is the right-hand side's own work (seven evaluations, or six with the first
    stage given); the median of the trials, its timer's own cost taken off."""
    core = EhssPlant(**plant)
    solver, trials = core._solver, []
    trial = solver.trial

    def recording(*args: Any) -> Any:
        trials.append(args)
        return trial(*args)

    solver.trial = recording  # type: ignore[method-assign]
    per_step, evaluations = [], [0]
    derivative = core.derivative

    def counted(*args: Any) -> Any:
        evaluations[0] += 1
        return derivative(*args)

    core.derivative = counted  # type: ignore[method-assign]
    for k in range(len(u)):
        before = len(trials)
        core.step(k * H, H, float(u[k]))
        per_step.append(len(trials) - before)
    del core.derivative  # the plant's own method again
    # 2,000 trials spread over the run, replayed 5 times (a sample that stays in the cache)
    sample = [a[1:] for a in trials[:: max(1, len(trials) // 2000)]] * 5
    stub = _ConstantRhs()
    cost, empty = {}, []
    for name, system in (("plant", core), ("constant", stub)):
        times = []
        for args in sample:
            start = clock()
            trial(system, *args)
            times.append(clock() - start)
            start = clock()
            empty.append(clock() - start)
        cost[name] = (statistics.median(times) - statistics.median(empty)) / 1e3
    return {
        "trials per step (median)": statistics.median(per_step),
        "trials per step (mean)": statistics.mean(per_step),
        "evaluations per step (mean)": evaluations[0] / len(u),
        "trial": cost["plant"],
        "trial, constant right-hand side": cost["constant"],
    }


def _best(results: list[Any]) -> Any:
    if isinstance(results[0], dict):
        return {k: min(r[k] for r in results) for k in results[0]}
    if isinstance(results[0], tuple):
        return tuple(min(r[i] for r in results) for i in range(len(results[0])))
    return min(results)


def rounds(repeat: int, passes: dict[str, Callable[[], Any]]) -> dict[str, Any]:
    """Every pass once per round, the order rotated from round to round (the load of a shared
    machine drifts within seconds); the best of the rounds per pass."""
    names = list(passes)
    results: dict[str, list[Any]] = {name: [] for name in names}
    for r in range(repeat):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            results[name].append(passes[name]())
    return {name: _best(values) for name, values in results.items()}


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=10.0)
    parser.add_argument("--repeat", type=int, default=5, help="rounds (5)")
    parser.add_argument("--ssp", type=Path, default=Path("fmus/arc_slow.ssp"))
    parser.add_argument("--fmu", type=Path, default=Path("fmus/EhssPlant.fmu"))
    parser.add_argument(
        "--binding", choices=("master", "fmpy"), default="master", help="of the FMI doStep"
    )
    parser.add_argument(
        "--fmi-only", action="store_true", help="only the FMI doStep (of any plant FMU build)"
    )
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat must be at least 1, not {args.repeat}")
    run = simulate_ssp(args.ssp, stop=args.stop, record=["ctrl.u"], quiet=True)
    u = np.asarray(run["ctrl.u"], dtype=float)
    plant = {k: float(v) for k, v in load_table()["scenarios"]["slow"]["plant"].items()}
    if args.fmi_only:
        us = _best([fmi_pass(args.fmu, u, plant, args.binding) for _ in range(args.repeat)])
        label = f"{args.fmu} FMI doStep ({args.binding}'s binding)"
        print(f"{label} median {us:.2f} us, best of {args.repeat}")
        return
    best = rounds(
        args.repeat,
        {
            "fmi": lambda: fmi_pass(args.fmu, u, plant, args.binding),
            "slave": lambda: slave_pass(u, plant),
            "parts": lambda: parts_pass(u, plant),
            "core": lambda: core_pass(u, plant),
            "trial": lambda: trial_split(u, plant),
        },
    )
    fmi, slave, parts, core = best["fmi"], best["slave"], best["parts"], best["core"]
    split = best["trial"]
    inside = sum(parts.values())
    rhs_own = split["trial"] - split["trial, constant right-hand side"]
    print(f"ARC slow loop's u, 0-{args.stop:g} s; median per step [us], best of {args.repeat}")
    print("| part | us |")
    print("| --- | ---: |")
    rows = [
        (f"FMI doStep ({args.binding}'s binding)", fmi),
        ("  the FMI call itself (FMI doStep - slave do_step)", fmi - slave),
        ("slave do_step", slave),
        ("  do_step's checks (do_step - its parts)", slave - inside),
        ("  advance (the core's step, through the slave)", parts["advance"]),
        ("  publish", parts["publish"]),
        ("  outputs check", parts["outputs check"]),
        ("core step", core["core step"]),
        ("  step's code around integrate", core["core step"] - core["integrate"]),
        ("  integrate", core["integrate"]),
        ("one trial step (DOPRI5, 6-7 evaluations)", split["trial"]),
        ("  the right-hand side's own work (trial - trial on a constant one)", rhs_own),
        ("  the stages' arithmetic and the calls", split["trial, constant right-hand side"]),
    ]
    for label, us in rows:
        print(f"| {label} | {us:.2f} |")
    print(
        f"trials per step: median {split['trials per step (median)']:g}, mean "
        f"{split['trials per step (mean)']:.2f}; right-hand-side evaluations per step: mean "
        f"{split['evaluations per step (mean)']:.2f}"
    )


if __name__ == "__main__":
    main()
