"""What one step of the two cores costs, and where it goes: the ARC default closed loop run
monolithically (the cores called directly, as ehss/monolithic.py does) for 5 s on the slow
scenario.

Prints, best of ``--repeat`` runs (timings per call with perf_counter), the median and mean of:
the ARC core step; the part of it in its two differentiators (27), (28), timed directly with each
call wrapped (the wrappers' own cost is in the ARC step too); its published diagnostics (what the
controller FMU copies out after a step); and the plant core step. Then the differentiators' share
of the ARC step within each run, and a cProfile of one run: each module's share of the own time
(tottime) of the two cores, and the functions that cost most, per 1 ms step. cProfile charges
every call, so it understates the differentiators, whose loops make none.

    .venv/bin/python scripts/core_profile.py [--repeat 5] [--stop 5] [--diff-substeps N]
        [--set NAME=VALUE ...]

``--diff-substeps`` sets the ARC's Livne-Levant sub-steps per sample (default: the ARC's own),
``--set`` any other ARC parameter (``--set gain_memory=0``: without the plant-gain estimate);
the last line is the monolithic real-time factor of the loop without the per-call timers,
best of ``--repeat``.
"""

from __future__ import annotations

import cProfile
import pstats
import statistics
import time
from collections import defaultdict
from collections.abc import Callable

from study_runner import assignments, study_parser

from controller_fmu.arc import ArcController
from controller_fmu.trajectories import SCENARIOS
from plant_fmu.model import EhssPlant

H = 1e-3


def published(ctrl: ArcController) -> object:
    """What the controller FMU publishes after a step (controller_fmu/slaves.py): the step's
    diagnostics, and for the weight norms only the sum its finiteness check reads."""
    return ctrl.diag, ctrl.networks.squared_weights()


def arc(overrides: dict[str, float]) -> ArcController:
    """The ARC default on the slow scenario with the given parameter overrides."""
    return ArcController(**(SCENARIOS["slow"] | overrides))


def _timed_differentiators(ctrl: ArcController, spent: list[float]) -> None:
    """Wrap the ARC's two differentiators' ``update`` so that each call's duration is added to
    ``spent[0]`` (timed directly: cProfile, which charges every call, understates a loop that
    makes none)."""
    clock = time.perf_counter
    for differentiator in (ctrl.diff_theta, ctrl.diff_x3):
        update = differentiator.update

        def timed(
            *args: float, _update: Callable[..., list[float]] = update, **kwargs: float
        ) -> list[float]:
            start = clock()
            z = _update(*args, **kwargs)
            spent[0] += clock() - start
            return z

        differentiator.update = timed  # type: ignore[method-assign]


def timed_run(seconds: float, overrides: dict[str, float]) -> dict[str, list[float]]:
    plant, ctrl = EhssPlant(), arc(overrides)
    clock = time.perf_counter
    spent = [0.0]
    _timed_differentiators(ctrl, spent)
    times: dict[str, list[float]] = {
        "arc": [],
        "(27), (28)": [],
        "diagnostics": [],
        "plant": [],
    }
    for k in range(round(seconds / H)):
        t = k * H
        theta, p_L = plant.measurement(t)
        spent[0] = 0.0
        t0 = clock()
        u = ctrl.step(t, theta, p_L)
        t1 = clock()
        published(ctrl)
        t2 = clock()
        plant.step(t, H, u)
        t3 = clock()
        times["arc"].append(t1 - t0)
        times["(27), (28)"].append(spent[0])
        times["diagnostics"].append(t2 - t1)
        times["plant"].append(t3 - t2)
    return times


def plain_run(seconds: float, overrides: dict[str, float]) -> float:
    """Wall time of the loop without per-call timers [s]."""
    plant, ctrl = EhssPlant(), arc(overrides)
    start = time.perf_counter()
    for k in range(round(seconds / H)):
        t = k * H
        theta, p_L = plant.measurement(t)
        u = ctrl.step(t, theta, p_L)
        published(ctrl)
        plant.step(t, H, u)
    return time.perf_counter() - start


def profile(seconds: float, top: int, overrides: dict[str, float]) -> None:
    plant, ctrl = EhssPlant(), arc(overrides)
    n = round(seconds / H)

    def loop() -> None:
        for k in range(n):
            t = k * H
            theta, p_L = plant.measurement(t)
            u = ctrl.step(t, theta, p_L)
            published(ctrl)
            plant.step(t, H, u)

    prof = cProfile.Profile()
    prof.runcall(loop)
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    by_module: dict[str, float] = defaultdict(float)
    rows = []
    for (path, line, name), (_, calls, tottime, _, _) in stats.items():
        module = path.rsplit("/", 2)
        where = "/".join(module[-2:]) if len(module) > 1 else path
        by_module[where] += tottime
        rows.append((tottime, calls, f"{where}:{line}({name})"))
    total = sum(by_module.values())
    print(f"\ncProfile, own time per 1 ms step (profiled: {total / n * 1e6:.1f} us per step)")
    for where, tottime in sorted(by_module.items(), key=lambda kv: -kv[1])[:top]:
        print(f"  {tottime / n * 1e6:7.2f} us  {100 * tottime / total:5.1f} %  {where}")
    print("functions:")
    for tottime, calls, name in sorted(rows, reverse=True)[:top]:
        print(f"  {tottime / n * 1e6:7.2f} us  {calls / n:6.2f} calls/step  {name}")


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=5.0)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--top", type=int, default=12)
    parser.add_argument("--diff-substeps", type=int, default=None)
    parser.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help="an ARC parameter"
    )
    args = parser.parse_args(argv)
    if args.diff_substeps is not None and args.diff_substeps < 1:
        parser.error(f"--diff-substeps {args.diff_substeps} must be at least 1")
    substeps = {} if args.diff_substeps is None else {"diff_substeps": args.diff_substeps}
    overrides = assignments(parser, "--set", args.set, arc, substeps)
    best: dict[str, tuple[float, float]] = {}
    shares = []  # the differentiators' share of the ARC step, within each run
    for _ in range(args.repeat):
        times = timed_run(args.stop, overrides)
        shares.append(statistics.median(times["(27), (28)"]) / statistics.median(times["arc"]))
        for part, values in times.items():
            median, mean = statistics.median(values) * 1e6, statistics.fmean(values) * 1e6
            if part not in best or median < best[part][0]:
                best[part] = (median, mean)
    print(f"per 1 ms step, best median of {args.repeat} runs of {args.stop} s [us]:")
    for part, (median, mean) in best.items():
        print(f"  {part:12s} median {median:6.1f}  mean {mean:6.1f}")
    print(
        f"  (27), (28) in the ARC step, median over median within each run: "
        f"{100 * min(shares):.0f}-{100 * max(shares):.0f} %"
    )
    profile(args.stop, args.top, overrides)
    wall = min(plain_run(args.stop, overrides) for _ in range(args.repeat))
    print(f"monolithic RTF (no timers), best of {args.repeat}: {args.stop / wall:.2f}")


if __name__ == "__main__":
    main()
