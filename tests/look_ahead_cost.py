"""The cost of one look-ahead step of the delay compensation (controller_fmu/delay.py
``command_ahead``), the same state for every tree that runs it: each controller driven from its
readback for 1 s in Jacobi order (the plant core fed Python floats), then the look-ahead on the
plant's next sample timed from that state. It times what the tree's ``command_ahead`` calls:
``step_ahead`` where the core has it, else ``copy_for_prediction().step`` (the ARC before
``step_ahead``), else a step of ``copy.deepcopy``. Not a test: docs/performance.md quotes it.

``python -m tests.look_ahead_cost [CONTROLLER ...] [--calls N] [--repeat R]`` prints, per
controller, the best over R rounds of N calls [us] and the look-ahead's command (the same double
in every tree that runs the same law).
"""

from __future__ import annotations

import argparse
import copy
import timeit
from typing import Any

from controller_fmu.arc import ArcController, RbfSmcController
from controller_fmu.eso_bc import EsoBcController
from controller_fmu.pid import PidController
from controller_fmu.readback import ReadbackLoop
from controller_fmu.trajectories import SLOW
from plant_fmu.model import EhssPlant

H = 1e-3
CONTROLLERS = {  # each with its default predictor
    "arc": (ArcController, "arx"),
    "rbf_smc": (RbfSmcController, "model"),
    "eso_bc": (EsoBcController, "arx"),
    "pid": (PidController, "arx"),
}


def _compensating(name: str) -> tuple[Any, tuple[float, float, float]]:
    """The core after 1 s of its loop in Jacobi order, and the look-ahead's arguments."""
    cls, predictor = CONTROLLERS[name]
    loop = ReadbackLoop(cls(**SLOW), predictor)
    plant, u_held = EhssPlant(), 0.0
    for k in range(round(1.0 / H)):
        t = k * H
        u = float(loop.step(t, *plant.measurement(t), plant.u_applied, H))
        plant.step(t, H, u_held)
        u_held = u
    core = loop.core
    t = core.t_prev + H
    theta, p_L = plant.measurement(t)
    return core, (t, float(theta), float(p_L))


def look_ahead_cost(name: str, calls: int, repeat: int) -> tuple[str, float, float]:
    """(what is timed, best time per call [us], the look-ahead's command)."""
    core, args = _compensating(name)
    if hasattr(core, "step_ahead"):
        kind, look_ahead = "step_ahead", lambda: core.step_ahead(*args)
    elif hasattr(core, "copy_for_prediction"):
        kind, look_ahead = (
            "copy_for_prediction + step",
            lambda: core.copy_for_prediction().step(*args),
        )
    else:
        kind, look_ahead = "deepcopy + step", lambda: copy.deepcopy(core).step(*args)
    u = look_ahead()
    best = min(timeit.repeat(look_ahead, number=calls, repeat=repeat)) / calls
    return kind, best * 1e6, u


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "controllers", nargs="*", help=f"of {', '.join(CONTROLLERS)} (default: all)"
    )
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    unknown = sorted(set(args.controllers) - set(CONTROLLERS))
    if unknown:
        parser.error(f"no controller {', '.join(unknown)}; choose from {', '.join(CONTROLLERS)}")
    for name in args.controllers or CONTROLLERS:
        kind, us, u = look_ahead_cost(name, args.calls, args.repeat)
        print(f"{name}: {kind} {us:.1f} us (u = {u!r})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
