"""Fuzz every FMU with random values and random call orders (hypothesis): whatever arrives,
each call ends in an FMI status, never a crash of the host, and a returned value is never
silently non-finite after an OK step."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ehss.cosim.fmu_instance import instance
from tests.slaves import SLAVES

H = 1e-3
CALLS = {"tried": 0, "refused": 0}

values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e6, 1e9, 0.5, -3.0]),
)
operations = st.lists(
    st.one_of(
        st.tuples(st.just("set_real"), st.integers(-2, 80), values),
        st.tuples(st.just("set_integer"), st.integers(-2, 80), st.integers(-(2**31), 2**31 - 1)),
        st.tuples(st.just("get_real"), st.integers(-2, 80), st.just(0.0)),
        st.tuples(st.just("step_next"), st.just(0), st.sampled_from([H, 1e-4, 0.0, -H, math.nan])),
        st.tuples(st.just("step_at"), st.just(0), values),
        st.tuples(
            st.sampled_from(["setup", "enter", "exit", "reset", "terminate"]),
            st.just(0),
            st.just(0.0),
        ),
        st.tuples(st.sampled_from(["state", "serialize"]), st.just(0), st.just(0.0)),
    ),
    max_size=25,
)


def apply(fmu, op: tuple, clock: list[float]) -> None:  # noqa: ANN001, C901
    kind, vr, value = op
    f = fmu.fmu
    vr = vr % 2**32  # value references are unsigned
    if kind == "set_real":
        f.setReal([vr], [value])
    elif kind == "set_integer":
        f.setInteger([vr], [value])
    elif kind == "get_real":
        f.getReal([vr])
    elif kind == "step_next":
        f.doStep(clock[0], value)
        clock[0] += value
    elif kind == "step_at":
        f.doStep(value, H)
    elif kind == "setup":
        f.setupExperiment(startTime=0.0)
    elif kind == "enter":
        f.enterInitializationMode()
    elif kind == "exit":
        f.exitInitializationMode()
    elif kind == "reset":
        f.reset()
        clock[0] = 0.0
    elif kind == "terminate":
        f.terminate()
    elif kind == "state":
        state = f.getFMUstate()
        f.setFMUstate(state)
        f.freeFMUstate(state)
    elif kind == "serialize":
        state = f.getFMUstate()
        blob = f.serializeFMUstate(state)
        f.freeFMUstate(state)
        restored = f.deSerializeFMUstate(blob)
        f.setFMUstate(restored)
        f.freeFMUstate(restored)


@pytest.mark.parametrize("slave", SLAVES, ids=lambda s: s.MODEL_IDENTIFIER)
def test_random_calls_end_in_a_status_never_a_crash(fmu_dir: Path, slave: type) -> None:
    path = fmu_dir / f"{slave.MODEL_IDENTIFIER}.fmu"
    outputs = [s.name for s in slave.OUTPUTS]

    @settings(
        max_examples=300,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )
    @given(initialized=st.booleans(), ops=operations)
    def fuzz(initialized: bool, ops: list[tuple]) -> None:
        with instance(path, "fuzz") as fmu:
            clock = [0.0]
            if initialized:  # half the sequences start from a running instance
                fmu.initialize()
            for op in ops:
                CALLS["tried"] += 1
                try:
                    apply(fmu, op, clock)
                except FMICallException:
                    CALLS["refused"] += 1
                    continue
                if op[0] == "step_next" and op[2] == H:
                    # an accepted step leaves finite outputs: no silent nonsense
                    assert all(math.isfinite(v) for v in fmu.get(*outputs))

    fuzz()
    print(f"{slave.MODEL_IDENTIFIER}: {CALLS['tried']} calls so far, {CALLS['refused']} refused")
