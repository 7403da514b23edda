"""The step loop's three FMI calls go to the FMU's functions bound without fmpy's argtypes, every
argument a ctypes object of its C type, and a failing status still raises with the FMU's message."""

from __future__ import annotations

import ctypes
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ehss.cosim import master
from ehss.cosim.master import SimulationError, simulate_ssp
from tests.cosim.conftest import recurrence

N = 50
_CTYPES = (ctypes._SimpleCData, ctypes.Array, ctypes._Pointer)  # converted once, passed as is


class _Spy:
    """Wraps ``master._unconverted``: checks what it binds, counts the calls and their statuses
    per (instance, function), and that every argument is a ctypes object."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.calls: Counter[str] = Counter()
        self.statuses: list[tuple[str, int]] = []
        self.bound: list[Any] = []
        bind = master._unconverted

        def spying(dll: ctypes.CDLL, name: str) -> Any:
            function = bind(dll, name)
            self.bound.append((dll, name, function))

            def call(*args: Any) -> int:
                assert all(isinstance(a, _CTYPES) for a in args), (name, args)
                status = function(*args)
                self.calls[name] += 1
                self.statuses.append((name, status))
                return status

            return call

        monkeypatch.setattr(master, "_unconverted", spying)


@pytest.mark.parametrize("order", ["gs", "jacobi"])
def test_the_step_loop_calls_the_fmus_functions_without_argtypes(
    tiny_ssp: Path, order: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    spy = _Spy(monkeypatch)
    result = simulate_ssp(tiny_ssp, quiet=True, order=order, stop=N * 1e-3)
    names = sorted(name for _, name, _ in spy.bound)
    assert names == sorted(["fmi2SetReal", "fmi2DoStep", "fmi2GetReal"] * 2)  # two instances
    for dll, name, function in spy.bound:
        assert function.argtypes is None and function.restype is ctypes.c_int
        assert getattr(dll, name).argtypes is not None  # fmpy's own, converting
        address = ctypes.cast(function, ctypes.c_void_p).value
        assert address == ctypes.cast(getattr(dll, name), ctypes.c_void_p).value
    # both instances: one input each, N steps, the first read after initialization
    assert spy.calls == {"fmi2SetReal": 2 * N, "fmi2DoStep": 2 * N, "fmi2GetReal": 2 * (N + 1)}
    assert all(status == 0 for _, status in spy.statuses)
    y, _ = recurrence(N, order)  # the same values as through fmpy's converting functions
    np.testing.assert_allclose(result["plant.y"], y, rtol=0, atol=1e-12)


def test_a_failing_status_through_the_bare_call_raises_with_the_fmus_message(
    tiny_ssp: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spy = _Spy(monkeypatch)
    with pytest.raises(SimulationError) as info:
        simulate_ssp(tiny_ssp, quiet=True, overrides={"plant": {"fail_time": 0.0105}})
    assert spy.statuses[-1] == ("fmi2DoStep", 3)  # fmi2Error, returned by the bare call
    message = str(info.value)
    assert "FMU instance 'plant' (TinyPlant): fmi2DoStep failed with status error" in message
    assert "at t = 0.011 s" in message and "left its range at t = 0.011 s" in message
