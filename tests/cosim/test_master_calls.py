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
# each argument's C type in the FMI 2.0 header (fmi2FunctionTypes.h): fmi2Component void*,
# fmi2ValueReference unsigned int (an array), size_t, fmi2Real double (a pointer to them for
# Set/GetReal), fmi2Boolean int. Without argtypes ctypes passes an object as its own type, so a
# c_int count or a c_uint component would reach the FMU truncated on a 64-bit platform.
_REAL_ARRAY = (ctypes.c_uint, ctypes.c_size_t, ctypes.c_double)
_SIGNATURES = {
    "fmi2SetReal": _REAL_ARRAY,
    "fmi2GetReal": _REAL_ARRAY,
    "fmi2DoStep": (ctypes.c_double, ctypes.c_double, ctypes.c_int),
}


def _c_type_problem(name: str, args: tuple[Any, ...]) -> str | None:
    """Why ``args`` do not match ``name``'s parameters in the FMI 2.0 header, or None."""
    if len(args) != 4 or type(args[0]) is not ctypes.c_void_p:
        return "not (fmi2Component as c_void_p, three more)"
    if name == "fmi2DoStep":
        expected = _SIGNATURES[name]
        actual = tuple(type(a) for a in args[1:])
        return None if actual == expected else f"{actual} instead of {expected}"
    vr, count, values = args[1:]
    if not (isinstance(vr, ctypes.Array) and vr._type_ is ctypes.c_uint):
        return f"value references as {type(vr)}, not an array of c_uint"
    if type(count) is not ctypes.c_size_t:
        return f"the count as {type(count)}, not c_size_t"
    if not (isinstance(values, ctypes._Pointer) and values._type_ is ctypes.c_double):
        return f"the values as {type(values)}, not a pointer to c_double"
    return None


class _Spy:
    """Wraps ``master._unconverted``: checks what it binds, counts the calls and their statuses
    per (instance, function), and that every argument is a ctypes object."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.calls: Counter[str] = Counter()
        self.statuses: list[tuple[str, int]] = []
        self.bound: list[Any] = []
        self.step_times: list[float] = []  # currentCommunicationPoint of every fmi2DoStep
        bind = master._unconverted

        def spying(dll: ctypes.CDLL, name: str) -> Any:
            function = bind(dll, name)
            self.bound.append((dll, name, function))

            def call(*args: Any) -> int:
                assert all(isinstance(a, _CTYPES) for a in args), (name, args)
                assert _c_type_problem(name, args) is None, (name, _c_type_problem(name, args))
                if name == "fmi2DoStep":
                    self.step_times.append(args[1].value)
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
    # the time set in place each step: the same double t0 + k h for both instances, never stale
    assert spy.step_times == [0.0 + k * 1e-3 for k in range(N) for _ in range(2)]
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
