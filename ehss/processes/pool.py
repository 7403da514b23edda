"""Independent jobs in a pool of spawned processes, with Ctrl-C left to the parent.

The one process pool of the host side (the reproduction's runs, a sweep's samples). Workers
ignore SIGINT: a Ctrl-C reaches the parent alone, whose ``KeyboardInterrupt`` shuts the pool
down, cancelling the jobs not started and waiting for the running ones to end.
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from typing import Any


def _start(initializer: Callable[..., None] | None, initargs: tuple[Any, ...]) -> None:
    """A worker's initializer: Ctrl-C to the parent, then the caller's own."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if initializer is not None:
        initializer(*initargs)


def run_pooled(
    fn: Callable[..., Any],
    jobs: Iterable[tuple[Any, ...]],
    workers: int,
    initializer: Callable[..., None] | None = None,
    initargs: tuple[Any, ...] = (),
) -> Iterator[Any]:
    """``fn(*args)`` for each ``args`` of ``jobs``, yielded as each finishes, in a pool of
    ``workers`` spawned processes (``fn``, ``initializer`` and the arguments must pickle);
    ``workers`` = 1 runs them in this process, in order. An exception of a job is raised here."""
    if workers == 1:
        for args in jobs:
            yield fn(*args)
        return
    pool = ProcessPoolExecutor(
        workers,
        mp_context=get_context("spawn"),
        initializer=_start,
        initargs=(initializer, initargs),
    )
    try:
        pending = {pool.submit(fn, *args) for args in jobs}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
