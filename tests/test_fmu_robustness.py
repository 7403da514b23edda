"""Every FMU under hostile use: bad values, bad call orders, many instances, reset, FMU state.

Whatever arrives, the host must not crash and no result may be silently wrong: each case ends
in an FMI status (fmi2Error with a logged sentence naming the variable), and the instance stays
usable where the standard allows.
"""

from __future__ import annotations

import gc
import json
import math
import zlib
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from controller_fmu.slaves import ArcControllerSlave
from ehss.cosim.fmu_instance import Instance, instance
from plant_fmu.slave import EhssPlantSlave
from tests.slaves import SLAVES

H = 1e-3
ERROR = 3


def fmu_path(fmu_dir: Path, slave: type) -> Path:
    return fmu_dir / f"{slave.MODEL_IDENTIFIER}.fmu"


def inputs_at(slave: type, t: float) -> dict[str, float]:
    """A smooth, valid input signal for any of our FMUs."""
    if slave is EhssPlantSlave:
        return {"u": 2.0 * math.sin(2 * math.pi * t)}
    return {"theta": 0.2 * (1 - math.cos(2 * t)), "p_L": 1e6 * math.sin(3 * t)}


def run(fmu: Instance, slave: type, k0: int, k1: int) -> list[list[float]]:
    outputs = [s.name for s in slave.OUTPUTS]
    rows = []
    for k in range(k0, k1):
        fmu.set(**inputs_at(slave, k * H))
        fmu.fmu.doStep(k * H, H)
        rows.append(fmu.get(*outputs))
    return rows


def errors_of(fmu: Instance) -> list[str]:
    return [m for status, m in fmu.messages if status >= ERROR]


ids = [s.MODEL_IDENTIFIER for s in SLAVES]


# -- bad values --------------------------------------------------------------------------------


@pytest.mark.parametrize("slave", SLAVES, ids=ids)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_is_refused_and_the_instance_goes_on(
    fmu_dir: Path, slave: type, bad: float
) -> None:
    name = slave.INPUTS[0].name
    with instance(fmu_path(fmu_dir, slave)) as fmu:
        fmu.initialize()
        with pytest.raises(FMICallException, match="status 3"):
            fmu.set(**{name: bad})
        assert any(f"input {name} = " in m for m in errors_of(fmu))
        assert len(run(fmu, slave, 0, 3)) == 3  # a valid input afterwards steps normally


@pytest.mark.parametrize("slave", SLAVES[1:], ids=ids[1:])
@pytest.mark.parametrize("name, value", [("theta", 1e9), ("p_L", -1e12)])
def test_measurement_far_out_of_range_is_refused(
    fmu_dir: Path, slave: type, name: str, value: float
) -> None:
    with instance(fmu_path(fmu_dir, slave)) as fmu:
        fmu.initialize()
        with pytest.raises(FMICallException, match="status 3"):
            fmu.set(**{name: value})
        assert any(f"input {name} = " in m and "outside its range" in m for m in errors_of(fmu))


def test_valve_input_beyond_its_limit_is_saturated(fmu_dir: Path) -> None:
    results = []
    for u in (1e6, 10.0):
        with instance(fmu_path(fmu_dir, EhssPlantSlave)) as fmu:
            fmu.initialize()
            for k in range(100):
                fmu.set(u=u)
                fmu.fmu.doStep(k * H, H)
            results.append(fmu.get("theta", "omega", "p_L"))
            assert errors_of(fmu) == []
    assert results[0] == results[1]


def out_of_domain(slave: type) -> list[tuple[str, float]]:
    """Every parameter with a bounded domain, at a value just outside it, and NaN for all."""
    cases = []
    for p in slave.PARAMETERS:
        if math.isfinite(p.lower):
            cases.append((p.name, p.lower if p.lower_open else p.lower - 1.0))
        if math.isfinite(p.upper):
            cases.append((p.name, p.upper if p.upper_open else p.upper + 1.0))
        if not p.integer:
            cases.append((p.name, math.nan))
    return cases


@pytest.mark.parametrize("slave", SLAVES, ids=ids)
def test_every_parameter_out_of_its_domain_is_refused_by_name(fmu_dir: Path, slave: type) -> None:
    cases = out_of_domain(slave)
    assert cases
    for name, value in cases:
        with instance(fmu_path(fmu_dir, slave)) as fmu:
            fmu.fmu.setupExperiment(startTime=0.0)
            fmu.fmu.enterInitializationMode()
            vr = fmu.vr[name]
            setter = fmu.fmu.setInteger if isinstance(value, int) else fmu.fmu.setReal
            if any(p.integer and p.name == name for p in slave.PARAMETERS):
                setter, value = fmu.fmu.setInteger, int(value)
            with pytest.raises(FMICallException, match="status 3"):
                setter([vr], [value])
            with pytest.raises(FMICallException, match="status 3"):
                fmu.fmu.exitInitializationMode()
            assert any(f"parameter {name} = " in m for m in errors_of(fmu)), (name, value)


# -- call sequence -----------------------------------------------------------------------------


@pytest.mark.parametrize("slave", SLAVES, ids=ids)
def test_illegal_call_sequences_are_errors_and_the_instance_stays_usable(
    fmu_dir: Path, slave: type
) -> None:
    with instance(fmu_path(fmu_dir, slave)) as fmu:
        with pytest.raises(FMICallException, match="status 3"):
            fmu.fmu.doStep(0.0, H)  # before initialization
        fmu.initialize()
        with pytest.raises(FMICallException, match="status 3"):
            fmu.fmu.doStep(0.0, 0.0)  # step size 0
        with pytest.raises(FMICallException, match="status 3"):
            fmu.fmu.doStep(0.0, -H)
        with pytest.raises(FMICallException, match="status 3"):
            fmu.fmu.doStep(0.5, H)  # not the end of the last step (0)
        first = slave.PARAMETERS[0]
        with pytest.raises(FMICallException, match="status 3"):
            if first.integer:
                fmu.fmu.setInteger([fmu.vr[first.name]], [int(first.default)])
            else:
                fmu.fmu.setReal([fmu.vr[first.name]], [first.default])  # fixed after init
        with pytest.raises(FMICallException, match="status 3"):
            fmu.fmu.setReal([fmu.vr[slave.OUTPUTS[0].name]], [1.0])  # an output
        messages = " | ".join(errors_of(fmu))
        for phrase in ("initialize first", "must be > 0", "not the end of the last step"):
            assert phrase in messages
        assert len(run(fmu, slave, 0, 5)) == 5


# -- instances and lifecycle -------------------------------------------------------------------


@pytest.mark.parametrize("slave", [EhssPlantSlave, ArcControllerSlave], ids=lambda s: s.__name__)
def test_two_instances_are_independent(fmu_dir: Path, slave: type) -> None:
    param = {EhssPlantSlave: ("c_f", 100.0), ArcControllerSlave: ("ref_frequency", 2 * math.pi)}
    name, value = param[slave]
    path = fmu_path(fmu_dir, slave)
    with instance(path, "solo_a") as a:
        a.initialize()
        solo_a = run(a, slave, 0, 200)
    with instance(path, "solo_b") as b:
        b.initialize(**{name: value})
        solo_b = run(b, slave, 0, 200)
    with instance(path, "a") as a, instance(path, "b") as b:
        a.initialize()
        b.initialize(**{name: value})
        mixed_a, mixed_b = [], []
        for k in range(200):
            mixed_a += run(a, slave, k, k + 1)
            mixed_b += run(b, slave, k, k + 1)
    assert mixed_a == solo_a and mixed_b == solo_b and solo_a != solo_b


@pytest.mark.parametrize("slave", SLAVES, ids=ids)
def test_reset_returns_to_the_initial_state(fmu_dir: Path, slave: type) -> None:
    with instance(fmu_path(fmu_dir, slave)) as fmu:
        fmu.initialize()
        fresh = run(fmu, slave, 0, 100)
        fmu.fmu.reset()
        fmu.initialize()
        assert run(fmu, slave, 0, 100) == fresh


def rss_kib() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS")


def test_a_thousand_lifecycles_do_not_crash_or_grow_memory(fmu_dir: Path) -> None:
    path = fmu_path(fmu_dir, ArcControllerSlave)
    samples = {}
    for cycle in range(1, 1001):
        with instance(path, f"cycle{cycle}") as fmu:
            fmu.initialize()
            run(fmu, ArcControllerSlave, 0, 2)
        if cycle in (100, 1000):
            gc.collect()
            samples[cycle] = rss_kib()
    growth = samples[1000] / samples[100] - 1.0
    print(f"RSS after 100 cycles {samples[100]} KiB, after 1000 {samples[1000]} KiB")
    assert growth < 0.10


# -- FMU state ---------------------------------------------------------------------------------


@pytest.mark.parametrize("slave", SLAVES, ids=ids)
def test_get_and_set_state_replays_bit_for_bit(fmu_dir: Path, slave: type) -> None:
    with instance(fmu_path(fmu_dir, slave)) as fmu:
        fmu.initialize()
        run(fmu, slave, 0, 300)
        state = fmu.fmu.getFMUstate()
        first = run(fmu, slave, 300, 600)
        fmu.fmu.setFMUstate(state)
        again = run(fmu, slave, 300, 600)
        fmu.fmu.freeFMUstate(state)
    assert np.array_equal(np.array(first), np.array(again))


@pytest.mark.parametrize("slave", SLAVES, ids=ids)
def test_serialized_state_continues_in_a_fresh_instance(fmu_dir: Path, slave: type) -> None:
    path = fmu_path(fmu_dir, slave)
    with instance(path, "original") as fmu:
        fmu.initialize()
        run(fmu, slave, 0, 300)
        state = fmu.fmu.getFMUstate()
        blob = fmu.fmu.serializeFMUstate(state)
        fmu.fmu.freeFMUstate(state)
        expected = run(fmu, slave, 300, 600)
    with instance(path, "restored") as fresh:
        state = fresh.fmu.deSerializeFMUstate(blob)
        fresh.fmu.setFMUstate(state)
        fresh.fmu.freeFMUstate(state)
        assert np.array_equal(np.array(run(fresh, slave, 300, 600)), np.array(expected))


def _framed(payload: bytes) -> bytes:
    """A serialized state as the status shim frames it: magic, length, CRC-32, payload."""
    header = b"ehss-st1" + len(payload).to_bytes(8, "little")
    return header + zlib.crc32(payload).to_bytes(4, "little") + payload


def test_a_hostile_serialized_state_is_refused(fmu_dir: Path) -> None:
    hostile = b'{"format": "ehss-state-1", "state": {"__obj": "os:system"}}'
    with instance(fmu_path(fmu_dir, EhssPlantSlave)) as fmu:
        fmu.initialize()
        with pytest.raises(FMICallException, match="status 3"):
            fmu.fmu.deSerializeFMUstate(hostile)  # not framed by the shim
        assert any("no ehss-st1 header" in m for m in errors_of(fmu))
        state = fmu.fmu.deSerializeFMUstate(_framed(hostile))  # intact, but names os.system
        with pytest.raises(FMICallException, match="status 3"):
            fmu.fmu.setFMUstate(state)
        assert any("invalid FMU state" in m for m in errors_of(fmu))
        assert len(run(fmu, EhssPlantSlave, 0, 3)) == 3


@pytest.mark.parametrize("slave", SLAVES, ids=ids)
def test_a_state_serialized_by_another_version_of_the_core_is_refused_by_name(
    fmu_dir: Path, slave: type
) -> None:
    """A state whose core lacks an attribute this build's core has (one serialized before the
    attribute was added) is refused when set, naming it, instead of failing at the next step."""
    with instance(fmu_path(fmu_dir, slave)) as fmu:
        fmu.initialize()
        run(fmu, slave, 0, 3)
        state = fmu.fmu.getFMUstate()
        blob = fmu.fmu.serializeFMUstate(state)
        fmu.fmu.freeFMUstate(state)
        doc = json.loads(bytes(blob[20:]))  # after the shim's header: magic, length, CRC-32
        core = doc["state"]["__dict"]
        attrs = next(v for k, v in core if k == "core")["attrs"]["__dict"]
        dropped = attrs.pop()[0]  # as if serialized before the core had this attribute
        older = json.dumps(doc).encode("utf-8")
        state = fmu.fmu.deSerializeFMUstate(_framed(older))
        for _ in range(2):  # refused again when set again
            with pytest.raises(FMICallException, match="status 3"):
                fmu.fmu.setFMUstate(state)
        fmu.fmu.freeFMUstate(state)
        message = errors_of(fmu)[-1]
        assert "serialized by another version" in message and f".{dropped}" in message
        assert len(run(fmu, slave, 3, 6)) == 3  # the instance goes on from its own state


def test_delay_compensated_state_continues_in_a_fresh_instance(fmu_dir: Path) -> None:
    """The compensation's own state (the command held over the interval) is in the FMU state."""
    slave = next(s for s in SLAVES if s.MODEL_IDENTIFIER == "ArcController")
    path = fmu_path(fmu_dir, slave)

    def initialize_compensated(fmu: Instance) -> None:
        fmu.fmu.setupExperiment(startTime=0.0)
        fmu.fmu.enterInitializationMode()
        fmu.fmu.setInteger([fmu.vr["delay_compensation"]], [1])
        fmu.fmu.exitInitializationMode()

    with instance(path, "original") as fmu:
        initialize_compensated(fmu)
        compensated_rows = run(fmu, slave, 0, 300)
        state = fmu.fmu.getFMUstate()
        blob = fmu.fmu.serializeFMUstate(state)
        fmu.fmu.freeFMUstate(state)
        expected = run(fmu, slave, 300, 600)
    with instance(path, "plain") as plain:
        plain.initialize()
        assert run(plain, slave, 0, 300) != compensated_rows  # the parameter took effect
    with instance(path, "restored") as fresh:
        initialize_compensated(fresh)
        state = fresh.fmu.deSerializeFMUstate(blob)
        fresh.fmu.setFMUstate(state)
        fresh.fmu.freeFMUstate(state)
        assert np.array_equal(np.array(run(fresh, slave, 300, 600)), np.array(expected))
