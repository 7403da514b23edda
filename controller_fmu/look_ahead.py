"""A step of a core that leaves the core as it was: the look-ahead of the delay compensation.

The compensation of one step of loop delay (controller_fmu/delay.py) steps the core once more on
predicted samples and keeps only the command. Instead of stepping a deep copy of the core, the
core saves the attributes of every object whose attributes its step rebinds, steps itself, and
puts them back: floats, tuples and lists that a step replaces (never changes in place) come
back as the same objects, so the core's state after the look-ahead is the one before, and the
look-ahead's command is the copy's, bit for bit (tests/test_look_ahead.py). Whatever a step
changes in place has to be left out of the look-ahead step by the core (the ARC's weights) or be
a work buffer that every step fills before it reads it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any


def step_restored(
    step: Callable[..., float], parts: Iterable[Any], *args: Any, **kwargs: Any
) -> float:
    """``step(*args, **kwargs)``, then every object of ``parts`` given back exactly the
    attributes it had before (also when the step raises)."""
    saved = [(vars(part), vars(part).copy()) for part in parts]
    try:
        return step(*args, **kwargs)
    finally:
        # emptied and refilled: also what the step set for the first time goes, and what it
        # deleted comes back (and an update into an empty dict copies it whole, the cheaper)
        for attributes, before in saved:
            attributes.clear()
            attributes.update(before)
