"""What the study scripts in scripts/ share: their common options, the worker pool that runs
their cases, NAME=VALUE parameter overrides, and the step-cost measurement of a controller core.

A script imports it as a sibling module (``python scripts/x.py`` puts scripts/ on the path):

    from study_runner import run_all, study_parser

    parser = study_parser(__doc__, stop=10.0, jobs=2)
    ...
    results = run_all(run_case, cases, args.jobs)
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

Case = TypeVar("Case")
Out = TypeVar("Out")


def study_parser(
    doc: str | None, *, stop: float | None = None, jobs: int | None = None
) -> argparse.ArgumentParser:
    """A parser described by the first line of ``doc`` with the options every study shares:
    ``--stop`` [s] when ``stop`` is given (its default), ``--jobs`` worker processes when ``jobs``
    is given (its default; 1 runs the cases in this process)."""
    first = (doc or "").strip().splitlines()
    parser = argparse.ArgumentParser(
        description=first[0] if first else None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    if stop is not None:
        parser.add_argument(
            "--stop", type=float, default=stop, help=f"stop time of each run [s] ({stop:g})"
        )
    if jobs is not None:
        parser.add_argument(
            "--jobs", type=_positive_int, default=jobs, help=f"worker processes ({jobs})"
        )
    return parser


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {value}")
    return value


def run_all(fn: Callable[[Case], Out], cases: Iterable[Case], jobs: int) -> Iterator[Out]:
    """``fn`` of every case, yielded in the order of ``cases`` as soon as each is done (so a
    script can print a table line by line): in this process when ``jobs`` is 1, else in
    ``jobs`` worker processes (``fn`` and the cases must then pickle)."""
    cases = list(cases)
    if jobs <= 1 or len(cases) <= 1:
        yield from map(fn, cases)
        return
    with ProcessPoolExecutor(min(jobs, len(cases))) as pool:
        yield from pool.map(fn, cases)


def assignments(
    parser: argparse.ArgumentParser,
    option: str,
    items: Sequence[str],
    check: Callable[[dict[str, float]], Any] | None = None,
    extra: dict[str, float] | None = None,
) -> dict[str, float]:
    """``NAME=VALUE`` items of ``option`` as a dict of floats, updated with ``extra`` (values
    derived from other options); ``check`` (a core's constructor, say) is called on the result.
    A malformed item or a value ``check`` refuses ends the script with one line naming the
    option (``parser.error``)."""
    values: dict[str, float] = {}
    try:
        for item in items:
            name, sep, text = item.partition("=")
            if not sep or not name:
                raise ValueError(f"expected NAME=VALUE, not {item!r}")
            values[name] = float(text)
        values |= extra or {}
        if check is not None:
            check(values)
    except (TypeError, ValueError) as exc:
        parser.error(f"{option}: {exc}")
    return values


def step_cost(
    controller: Any, samples: Iterable[tuple[float, float, float]]
) -> tuple[float, float]:
    """Median and 99th percentile [us] of ``controller.step(t, theta, p_L)`` over ``samples``."""
    costs = []
    for t, theta, p_L in samples:
        start = time.perf_counter_ns()
        controller.step(t, theta, p_L)
        costs.append(time.perf_counter_ns() - start)
    if not costs:
        raise ValueError("step_cost needs at least one sample")
    costs.sort()
    return statistics.median(costs) / 1e3, costs[int(0.99 * (len(costs) - 1))] / 1e3
