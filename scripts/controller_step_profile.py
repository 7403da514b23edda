"""Where the ARC controller FMU's doStep goes, part by part, in the ARC slow loop.

The controller's inputs of the ARC loop (``--ssp``, default ``fmus/arc_slow.ssp``, Gauss-Seidel,
``--stop`` s: theta, p_L and the readback u_applied) are recorded once and replayed, one set per
1 ms step, into one fresh ARC (the slow scenario's parameters) per layer; the layers step in
lockstep, one step of each per 1 ms step, their order rotated from step to step (the load of a
shared machine drifts within seconds: each step's layers see the same load), each timed with
``perf_counter_ns`` at the slave's snapped times; every layer's command is checked equal to
the loop's (the replay is bit for bit). The layers, in the order the slave calls them:

- ``FMI doStep``: the controller FMU's (``--fmu``) fmi2DoStep as the master calls it
  (``ehss.cosim.master``'s binding, the status shim's direct path), timed around the call;
- ``slave do_step``: the slave's Python method (``controller_fmu/slaves.py`` on
  ``fmu_support/slave.py``) in this process, without the FMU;
- its parts, called one by one as ``TableSlave._step`` calls them: ``advance`` (the readback
  loop and the core's step), ``publish`` (the step's diagnostics copied into the outputs), the
  finiteness check of the outputs (with the sum of the squared weights for the weight norms);
- the readback loop's step (``controller_fmu/readback.py``), its ``DelayDetector.update`` alone
  (on a twin detector fed the same values), and the core's step (``controller_fmu/arc.py``)
  called directly as the loop calls it (delay 0 in this order: its command set to the
  readback).

Prints the median per step [us] of each, best of ``--repeat`` lockstep rounds, and the
differences that make the breakdown.

    .venv/bin/python scripts/controller_step_profile.py [--stop 10] [--repeat 5]
        [--ssp fmus/arc_slow.ssp] [--fmu fmus/ArcController.fmu]
"""

from __future__ import annotations

import ctypes
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from plant_step_profile import H, _best, initialized_slave, slave_parts_ns
from study_runner import study_parser

from controller_fmu.readback import DelayDetector
from controller_fmu.slaves import ArcControllerSlave
from ehss.components.packages import load_table
from ehss.cosim.fmu_instance import Instance, instance
from ehss.cosim.master import _unconverted, simulate_ssp
from fmu_support.slave import _NS

INPUTS = ("theta", "p_L", "u_applied")
clock = time.perf_counter_ns
Inputs = list[tuple[float, float, float, float]]  # theta, p_L, u_applied; the loop's u


def snapped(k: int) -> float:
    """The start of step k as the slave snaps it (fmu_support/slave.py)."""
    return round(k * H * _NS) / _NS


def same(k: int, layer: str, u: float, recorded: float) -> None:
    if u != recorded:
        raise RuntimeError(f"step {k}: the {layer}'s u {u!r} is not the loop's {recorded!r}")


def _median_us(ns: list[int]) -> float:
    return statistics.median(ns) / 1e3


Layer = Callable[[int, float, float, float, float], dict[str, int]]  # one step -> times [ns]


def fmi_layer(fmu: Instance) -> Layer:
    """fmi2DoStep of the controller FMU through the master's binding, timed around the call."""
    dll = fmu.fmu.dll
    vr = (ctypes.c_uint * 3)(*[fmu.vr[n] for n in INPUTS])
    value = (ctypes.c_double * 3)()
    set_real, do_step = _unconverted(dll, "fmi2SetReal"), _unconverted(dll, "fmi2DoStep")
    get_real = _unconverted(dll, "fmi2GetReal")
    c, n, one = ctypes.c_void_p(fmu.fmu.component), ctypes.c_size_t(3), ctypes.c_size_t(1)
    t_arg, h_arg, true = ctypes.c_double(0.0), ctypes.c_double(H), ctypes.c_int(1)
    out_vr, out = (ctypes.c_uint * 1)(fmu.vr["u"]), (ctypes.c_double * 1)()
    perf = time.perf_counter

    def step(k: int, theta: float, p_L: float, u_applied: float, u: float) -> dict[str, int]:
        value[0], value[1], value[2] = theta, p_L, u_applied
        t_arg.value = k * H
        if set_real(c, vr, n, value):
            raise RuntimeError(f"fmi2SetReal failed at step {k}: {fmu.messages[-1:]}")
        start = perf()
        status = do_step(c, t_arg, h_arg, true)
        elapsed = round((perf() - start) * 1e9)
        if status or get_real(c, out_vr, one, out):
            raise RuntimeError(f"fmi2DoStep failed at step {k}: {fmu.messages[-1:]}")
        same(k, "FMU", out[0], u)
        return {"fmi": elapsed}

    return step


def _slave(ctrl: dict[str, float]) -> ArcControllerSlave:
    return initialized_slave(ArcControllerSlave, ctrl)


def slave_layer(ctrl: dict[str, float]) -> Layer:
    """The slave's do_step, in this process (the inputs set through its set_real)."""
    slave = _slave(ctrl)
    vr = [v.value_reference for name in INPUTS for v in slave.vars.values() if v.name == name]

    def step(k: int, theta: float, p_L: float, u_applied: float, u: float) -> dict[str, int]:
        slave.set_real(vr, [theta, p_L, u_applied])
        start = clock()
        slave.do_step(k * H, H)
        elapsed = clock() - start
        same(k, "slave", slave.u, u)
        return {"slave": elapsed}

    return step


def parts_layer(ctrl: dict[str, float]) -> Layer:
    """What TableSlave._step calls, one by one: advance, publish, the outputs' check."""
    slave = _slave(ctrl)

    def step(k: int, theta: float, p_L: float, u_applied: float, u: float) -> dict[str, int]:
        slave.theta, slave.p_L, slave.u_applied = theta, p_L, u_applied
        parts = slave_parts_ns(slave, k)
        same(k, "slave's advance", slave.u, u)
        return parts

    return step


def loop_layer(ctrl: dict[str, float]) -> Layer:
    """The readback loop's step, and its detector's update alone (a twin detector fed the same
    values)."""
    loop = _slave(ctrl).core
    twin = DelayDetector(loop.detector.tolerance)

    def step(k: int, theta: float, p_L: float, u_applied: float, u: float) -> dict[str, int]:
        t, y_prev, y_before = snapped(k), loop.y_prev, loop.y_before
        a = clock()
        u_loop = loop.step(t, theta, p_L, u_applied, H)
        b = clock()
        twin.update(u_applied, y_prev, y_before)
        c = clock()
        if k >= DelayDetector.CONFIRM and loop.delay != 0:
            raise RuntimeError(f"step {k}: the readback shows delay {loop.delay}, not 0")
        same(k, "readback loop", u_loop, u)
        return {"readback loop step": b - a, "detector update": c - b}

    return step


def core_layer(ctrl: dict[str, float]) -> Layer:
    """The core's step called directly as the readback loop calls it at delay 0 (its command
    set to the readback)."""
    core = _slave(ctrl).core.core

    def step(k: int, theta: float, p_L: float, u_applied: float, u: float) -> dict[str, int]:
        if k >= DelayDetector.CONFIRM:  # before, the loop's detector has not decided yet
            core.u = u_applied
        t = snapped(k)
        a = clock()
        u_core = core.step(t, theta, p_L)
        elapsed = clock() - a
        same(k, "core", u_core, u)
        return {"core": elapsed}

    return step


def lockstep_pass(fmu_path: Path, inputs: Inputs, ctrl: dict[str, float]) -> dict[str, float]:
    """Every layer on its own instance, stepped in lockstep (one step of each per 1 ms step,
    the order rotated from step to step): the load of a shared machine drifts within seconds,
    so each step's layers see the same load. The medians per step [us], the timer's own cost
    taken off."""
    with instance(fmu_path, "ctrl") as fmu:
        fmu.initialize(**ctrl)
        layers = [fmi_layer(fmu), slave_layer(ctrl), parts_layer(ctrl), loop_layer(ctrl)]
        layers.append(core_layer(ctrl))
        times: dict[str, list[int]] = {}
        empty = []
        for k, sample in enumerate(inputs):
            r = k % len(layers)
            for layer in layers[r:] + layers[:r]:
                for name, ns in layer(k, *sample).items():
                    times.setdefault(name, []).append(ns)
            start = clock()
            empty.append(clock() - start)
    overhead = statistics.median(empty)
    return {name: _median_us([n - overhead for n in ns]) for name, ns in times.items()}


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=10.0)
    parser.add_argument("--repeat", type=int, default=5, help="rounds (5)")
    parser.add_argument("--ssp", type=Path, default=Path("fmus/arc_slow.ssp"))
    parser.add_argument("--fmu", type=Path, default=Path("fmus/ArcController.fmu"))
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat must be at least 1, not {args.repeat}")
    names = [f"ctrl.{n}" for n in (*INPUTS, "u")]
    run = simulate_ssp(args.ssp, stop=args.stop, record=names, quiet=True)
    columns = [np.asarray(run[n], dtype=float).tolist() for n in names]
    inputs: Inputs = list(zip(*columns, strict=True))
    ctrl = {k: float(v) for k, v in load_table()["scenarios"]["slow"]["ctrl"].items()}
    best = _best([lockstep_pass(args.fmu, inputs, ctrl) for _ in range(args.repeat)])
    fmi, slave, core = best["fmi"], best["slave"], best["core"]
    inside = best["advance"] + best["publish"] + best["outputs check"]
    print(f"ARC slow loop's inputs, 0-{args.stop:g} s; median per step [us], best of {args.repeat}")
    print("| part | us |")
    print("| --- | ---: |")
    rows = [
        ("FMI doStep (master's binding)", fmi),
        ("  the FMI call itself (FMI doStep - slave do_step)", fmi - slave),
        ("slave do_step", slave),
        ("  do_step's checks (do_step - its parts)", slave - inside),
        ("  advance (the readback loop and the core, through the slave)", best["advance"]),
        ("  publish (6 diagnostics copied)", best["publish"]),
        ("  outputs check (7 outputs and the squared weights)", best["outputs check"]),
        ("readback loop step", best["readback loop step"]),
        (
            "  the loop around the core (loop step - core step)",
            best["readback loop step"] - core,
        ),
        ("  of it, DelayDetector.update", best["detector update"]),
        ("core step (ArcController.step)", core),
        ("FMI doStep - core step (all around the core)", fmi - core),
    ]
    for label, us in rows:
        print(f"| {label} | {us:.2f} |")


if __name__ == "__main__":
    main()
