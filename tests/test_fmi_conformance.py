"""FMI 2.0 conformance of every FMU's plumbing (fmu_support/status_shim.c, fmu_support/slave.py):
what the standard says must be refused is refused, through fmpy's low-level calls in a child
process (tests/fmi_probe.py), so that a crash is a failed test."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.fmi_probe import extract, probe

OK, ERROR = 0, 3


@pytest.fixture(scope="module")
def unzip(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return extract(fmu_dir / "PidController.fmu", tmp_path_factory.mktemp("pid") / "PidController")


INSTANTIATE = """
md, fmu = load(sys.argv[1])
uri = (__import__("pathlib").Path(sys.argv[1]) / "resources").as_uri()
guid = sys.argv[2] if sys.argv[2] != "-" else None
component = instantiate(fmu, uri, guid=guid, kind=ME if sys.argv[3] == "ME" else CS)
done(instantiated=bool(component))
"""


def test_a_wrong_guid_is_refused(unzip: Path) -> None:
    run = probe(INSTANTIATE, unzip, "{00000000-0000-0000-0000-000000000001}", "CS")
    assert run.returncode == 0, run.stderr[-2000:]
    assert run["instantiated"] is False
    assert "is not this FMU's GUID" in run.messages()


def test_the_right_guid_instantiates(unzip: Path) -> None:
    run = probe(INSTANTIATE, unzip, "-", "CS")
    assert run.returncode == 0, run.stderr[-2000:]
    assert run["instantiated"] is True, run.messages()


def test_a_model_exchange_instance_of_this_co_simulation_fmu_is_refused(unzip: Path) -> None:
    run = probe(INSTANTIATE, unzip, "-", "ME")
    assert run.returncode == 0, run.stderr[-2000:]
    assert run["instantiated"] is False
    assert "Co-Simulation only" in run.messages()


SEQUENCE = """
md, fmu = load(sys.argv[1])
assert instantiate(fmu, (__import__("pathlib").Path(sys.argv[1]) / "resources").as_uri())
theta = vrs(md, "theta")
statuses = {}
def initialize(stop_defined=0, stop=0.0, start=0.0):
    statuses["setup"] = call(fmu, "fmi2SetupExperiment", 0, 0.0, start, stop_defined, stop)
    statuses["enter"] = call(fmu, "fmi2EnterInitializationMode")
    statuses["exit"] = call(fmu, "fmi2ExitInitializationMode")
"""


def _sequence(unzip: Path, body: str) -> dict[str, int]:
    run = probe(SEQUENCE + body + "\ndone(statuses=statuses)\n", unzip)
    assert run.returncode == 0, run.stderr[-2000:]
    return run["statuses"] | {"messages": run.messages()}


def test_a_do_step_past_the_defined_stop_time_is_an_error(unzip: Path) -> None:
    got = _sequence(
        unzip,
        """
initialize(stop_defined=1, stop=0.002)
statuses["step1"] = call(fmu, "fmi2DoStep", 0.0, 1e-3, 1)
statuses["step2"] = call(fmu, "fmi2DoStep", 1e-3, 1e-3, 1)  # ends at stopTime: allowed
statuses["past"] = call(fmu, "fmi2DoStep", 2e-3, 1e-3, 1)
""",
    )
    assert [got[k] for k in ("setup", "enter", "exit", "step1", "step2")] == [OK] * 5
    assert got["past"] == ERROR
    assert "stopTime" in got["messages"]


def test_a_stop_time_before_the_start_time_is_an_error(unzip: Path) -> None:
    got = _sequence(unzip, "initialize(stop_defined=1, stop=0.5, start=1.0)")
    assert got["setup"] == ERROR
    assert "stopTime" in got["messages"]


def test_a_second_terminate_is_an_illegal_call_sequence(unzip: Path) -> None:
    got = _sequence(
        unzip,
        """
initialize()
statuses["step"] = call(fmu, "fmi2DoStep", 0.0, 1e-3, 1)
statuses["terminate1"] = call(fmu, "fmi2Terminate")
statuses["terminate2"] = call(fmu, "fmi2Terminate")
""",
    )
    assert (got["step"], got["terminate1"], got["terminate2"]) == (OK, OK, ERROR)
    assert "Illegal call sequence" in got["messages"]


def test_setting_an_input_after_terminate_is_an_illegal_call_sequence(unzip: Path) -> None:
    got = _sequence(
        unzip,
        """
initialize()
statuses["before"] = call(fmu, "fmi2SetReal", theta, 1, reals(0.01))
statuses["terminate"] = call(fmu, "fmi2Terminate")
statuses["after"] = call(fmu, "fmi2SetReal", theta, 1, reals(0.02))
""",
    )
    assert (got["before"], got["terminate"], got["after"]) == (OK, OK, ERROR)
    assert "Illegal call sequence" in got["messages"]


STATE = """
initialize()
call(fmu, "fmi2SetReal", theta, 1, reals(0.01))
call(fmu, "fmi2DoStep", 0.0, 1e-3, 1)
state = c_void_p()
statuses["get"] = call(fmu, "fmi2GetFMUstate", byref(state))
size = c_size_t()
statuses["size"] = call(fmu, "fmi2SerializedFMUstateSize", state, byref(size))
"""


def test_serializing_into_a_too_small_buffer_is_an_error(unzip: Path) -> None:
    got = _sequence(
        unzip,
        STATE
        + """
small = create_string_buffer(b"\\xab" * size.value)
statuses["small"] = call(fmu, "fmi2SerializeFMUstate", state, small, size.value - 1)
statuses["untouched"] = int(small.raw[: size.value] == b"\\xab" * size.value)
""",
    )
    assert (got["get"], got["size"], got["small"]) == (OK, OK, ERROR)
    assert got["untouched"] == 1  # nothing written into a buffer that cannot hold the state
    assert "smaller than the state" in got["messages"]


def test_a_corrupted_serialized_state_is_refused(unzip: Path) -> None:
    got = _sequence(
        unzip,
        STATE
        + """
buffer = create_string_buffer(size.value)
statuses["serialize"] = call(fmu, "fmi2SerializeFMUstate", state, buffer, size.value)
data = bytearray(buffer.raw[: size.value])
copy = c_void_p()
statuses["intact"] = call(fmu, "fmi2DeSerializeFMUstate", bytes(data), size.value, byref(copy))
statuses["restore"] = call(fmu, "fmi2SetFMUstate", copy)
out = reals(0.0)
statuses["u_restored"] = call(fmu, "fmi2GetReal", vrs(md, "u"), 1, out)
middle = len(data) // 2
data[middle] ^= 0x01  # one bit
statuses["flipped"] = call(fmu, "fmi2DeSerializeFMUstate", bytes(data), size.value,
                           byref(c_void_p()))
statuses["truncated"] = call(fmu, "fmi2DeSerializeFMUstate", bytes(buffer.raw[: size.value]),
                             size.value - 10, byref(c_void_p()))
""",
    )
    for key in ("get", "size", "serialize", "intact", "restore", "u_restored"):
        assert got[key] == OK, (key, got["messages"])
    assert got["flipped"] == ERROR
    assert got["truncated"] == ERROR
    assert "corrupted" in got["messages"] and "truncated" in got["messages"]


SECOND_COPY = """
from pathlib import Path
md, fmu = load(sys.argv[1])  # the binary of the first extraction
assert instantiate(fmu, (Path(sys.argv[2]) / "resources").as_uri())  # the second's resources
statuses = {
    "setup": call(fmu, "fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0),
    "nan": call(fmu, "fmi2SetReal", vrs(md, "theta"), 1, reals(float("nan"))),
}
done(statuses=statuses)
"""


def test_statuses_reach_the_calling_shim_when_the_resources_are_another_extraction(
    fmu_dir: Path, tmp_path: Path
) -> None:
    first = extract(fmu_dir / "PidController.fmu", tmp_path / "first")
    second = extract(fmu_dir / "PidController.fmu", tmp_path / "second")
    run = probe(SECOND_COPY, first, second)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run["statuses"] == {"setup": OK, "nan": ERROR}, run.messages()
    assert "theta" in run.messages()


def test_the_guid_is_checked_where_only_resources_and_binaries_are_extracted(
    fmu_dir: Path,
) -> None:
    """fmpy's simulate_fmu extracts no modelDescription.xml: the GUID is in the resources."""
    script = """
import fmpy
result = fmpy.simulate_fmu(sys.argv[1], stop_time=0.005, step_size=1e-3)
done(rows=len(result))
"""
    run = probe(script, fmu_dir / "PidController.fmu")
    assert run.returncode == 0, run.stderr[-2000:]
    assert run["rows"] == 6
