"""SIGTERM handled as Ctrl-C, so that a terminated command cleans up as an interrupted one does."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_ACTIVE: list[list[bool]] = []  # the flags of the blocks now running, outermost first


@contextmanager
def sigterm_as_sigint() -> Iterator[list[bool]]:
    """While the block runs, SIGTERM does what Ctrl-C would do at that moment: it calls the
    current SIGINT handler (the master's, which ends a run after its current step, or Python's,
    which raises KeyboardInterrupt), or raises KeyboardInterrupt where SIGINT is ignored or left
    to the default. Temporary folders are then removed and partial results written, as after
    Ctrl-C, instead of the process dying at once. Yields a flag, ``[True]`` once SIGTERM came.
    Outside the main thread (where signals cannot be set) nothing changes."""
    received = [False]
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def relay(signum: int, frame: Any) -> None:
        for flag in _ACTIVE:  # every enclosing block learns of it too
            flag[0] = True
        handler = signal.getsignal(signal.SIGINT)
        if callable(handler):
            handler(signal.SIGINT, frame)
        else:  # SIG_IGN or SIG_DFL: a SIGTERM must still end the command
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, relay)
    _ACTIVE.append(received)
    try:
        yield received
    finally:
        _ACTIVE.pop()  # blocks nest: this one is the last
        signal.signal(signal.SIGTERM, previous)
