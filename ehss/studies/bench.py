"""``ehss bench``: what a closed loop costs, co-simulated and monolithic.

For each controller loop (plant + controller FMUs of ``fmus/<loop>_slow.ssp`` under our
master, Gauss-Seidel, 1 kHz, 10 s): the real-time factor (simulated seconds per wall second,
median of ``runs``); each FMU's doStep cost (median and p99, from one extra timed run); the
master's own overhead per step (wall time less the doSteps: input/output exchange, recording,
the loop); the same loop run monolithically (the cores called directly,
ehss/components/monolithic.py) and the ratio of the two wall times; and the peak resident memory of
the process that ran the loop (each loop runs in a fresh process, so the figures don't mix).
"""

from __future__ import annotations

import multiprocessing
import resource
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from ehss.components import catalogue
from ehss.files import atomic

LOOPS = catalogue.names()
SCENARIO = "slow"


def _controller_core(loop: str) -> Any:
    from controller_fmu.trajectories import SCENARIOS

    return catalogue.load(catalogue.controller(loop).core)(**SCENARIOS[SCENARIO])


def _bench_loop(loop: str, fmus_dir: str, runs: int, stop: float, step: float) -> dict:
    """One loop's figures; runs in its own process."""
    from ehss.components.monolithic import run_closed_loop
    from ehss.cosim.master import simulate_ssp
    from plant_fmu.model import EhssPlant

    ssp = Path(fmus_dir) / f"{loop}_{SCENARIO}.ssp"
    if not ssp.exists():
        raise FileNotFoundError(f"{ssp} not found: run `ehss build` first")
    n = round(stop / step)
    cosim = [simulate_ssp(ssp, stop=stop, step=step, quiet=True).wall_time for _ in range(runs)]
    timed = simulate_ssp(ssp, stop=stop, step=step, quiet=True, timing=True)
    assert timed.step_times is not None
    times = {name: np.asarray(v) * 1e6 for name, v in timed.step_times.items()}
    ctrl = next(v for name, v in times.items() if name != "plant")
    plant = times["plant"]
    monolithic = []
    for _ in range(runs):
        start = time.perf_counter()
        run_closed_loop(EhssPlant(), _controller_core(loop), stop, step)
        monolithic.append(time.perf_counter() - start)
    wall, mono = statistics.median(cosim), statistics.median(monolithic)
    master_us = (timed.wall_time * 1e6 - ctrl.sum() - plant.sum()) / n
    return {
        "rtf": stop / wall,
        "ctrl_step_us_p50": float(np.median(ctrl)),
        "ctrl_step_us_p99": float(np.percentile(ctrl, 99)),
        "plant_step_us_p50": float(np.median(plant)),
        "plant_step_us_p99": float(np.percentile(plant, 99)),
        "master_us_per_step": float(master_us),
        "monolithic_rtf": stop / mono,
        "fmi_overhead_ratio": wall / mono,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def run_bench(
    fmus_dir: Path | str = "fmus",
    loops: tuple[str, ...] = LOOPS,
    runs: int = 5,
    stop: float = 10.0,
    step: float = 1e-3,
) -> dict[str, Any]:
    """Benchmark each loop in a fresh process; ``{"loops": {loop: figures}, "settings": ...}``."""
    unknown = set(loops) - set(LOOPS)
    if unknown:
        raise ValueError(f"unknown loop(s) {', '.join(sorted(unknown))}; known: {', '.join(LOOPS)}")
    if runs < 1 or stop <= 0 or step <= 0:
        raise ValueError("runs must be >= 1, stop and step > 0")
    # one worker process per loop (maxtasksperchild=1), from one pool that is closed and joined:
    # a pool per loop left behind by its context manager's terminate() leaks its semaphores,
    # which the resource tracker reports at exit
    pool = multiprocessing.get_context("spawn").Pool(1, maxtasksperchild=1)
    try:
        figures = {
            loop: pool.apply(_bench_loop, (loop, str(fmus_dir), runs, stop, step)) for loop in loops
        }
    except BaseException:
        pool.terminate()  # Ctrl-C or a failed loop: do not wait for the worker
        raise
    else:
        pool.close()
    finally:
        pool.join()
    return {
        "loops": figures,
        "settings": {"scenario": SCENARIO, "order": "gs", "stop": stop, "step": step, "runs": runs},
    }


COLUMNS = (
    ("rtf", "RTF", "{:.1f}"),
    ("ctrl_step_us_p50", "ctrl p50 [us]", "{:.1f}"),
    ("ctrl_step_us_p99", "ctrl p99 [us]", "{:.1f}"),
    ("plant_step_us_p50", "plant p50 [us]", "{:.1f}"),
    ("plant_step_us_p99", "plant p99 [us]", "{:.1f}"),
    ("master_us_per_step", "master [us/step]", "{:.1f}"),
    ("monolithic_rtf", "monolithic RTF", "{:.1f}"),
    ("fmi_overhead_ratio", "co-sim / monolithic", "{:.2f}"),
    ("peak_rss_mb", "peak RSS [MB]", "{:.0f}"),
)


def table(report: dict[str, Any]) -> str:
    """The benchmark as a Markdown table."""
    lines = [
        "| loop | " + " | ".join(title for _, title, _ in COLUMNS) + " |",
        "| --- |" + " --- |" * len(COLUMNS),
    ]
    for loop, figures in report["loops"].items():
        cells = [fmt.format(figures[key]) for key, _, fmt in COLUMNS]
        lines.append(f"| {loop} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_json(report: dict[str, Any], path: Path | str) -> Path:
    return atomic.write_json(report, Path(path))
