"""The status shim's direct path (fmu_support/direct_path.c): fmi2SetReal, fmi2GetReal and
fmi2DoStep call the slave's methods from the shim once the slave has named itself, and every
result, status and message is the one pythonfmu's path gives (``EHSS_DIRECT_PATH=0`` keeps the
calls there). Each run is a child process (tests/fmi_probe.py), so that a crash is a failed
test."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.fmi_probe import PRELUDE, Probe, extract

OK, DISCARD, ERROR = 0, 2, 3


@pytest.fixture(scope="module")
def unzipped(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("direct")
    return {
        name: extract(fmu_dir / f"{name}.fmu", root / name)
        for name in ("EhssPlant", "ArcController")
    }


def _probe(script: str, folder: Path, direct: bool) -> Probe:
    env = dict(os.environ)
    env.pop("EHSS_DIRECT_PATH", None)
    if not direct:
        env["EHSS_DIRECT_PATH"] = "0"
    run = subprocess.run(
        [sys.executable, "-c", PRELUDE + SESSION + script, str(folder)],
        capture_output=True,
        text=True,
        env=env,
    )
    lines = [line for line in run.stdout.splitlines() if line.startswith("PROBE ")]
    values = json.loads(lines[-1][len("PROBE ") :]) if lines else {}
    return Probe(run.returncode, values, run.stderr)


# A session on one instance: every call's status, what was read, and the direct path's count.
SESSION = """
import ctypes, gc, math
md, fmu = load(sys.argv[1])
uri = (__import__("pathlib").Path(sys.argv[1]) / "resources").as_uri()
by_name = {v.name: v for v in md.modelVariables}
INPUTS = [v.name for v in md.modelVariables if v.causality == "input"]
OUTPUTS = [v.name for v in md.modelVariables if v.causality == "output"]
direct_calls = fmu.dll.ehssDirectPathCalls
direct_calls.restype, direct_calls.argtypes = ctypes.c_ulong, [ctypes.c_void_p]
log = []

def new_instance():
    assert instantiate(fmu, uri)
    log.append(call(fmu, "fmi2SetDebugLogging", 1, 0, None))  # every message to the host

def initialize():
    log.append(call(fmu, "fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0))
    log.append(call(fmu, "fmi2EnterInitializationMode"))
    log.append(call(fmu, "fmi2ExitInitializationMode"))

def set_inputs(*values):
    n = len(INPUTS)
    log.append(call(fmu, "fmi2SetReal", vrs(md, *INPUTS), c_size_t(n), reals(*values)))

def step(k, h=1e-3):
    status = int(fmu.dll.fmi2DoStep(fmu.component, c_double(k * 1e-3), c_double(h), 1))
    log.append(status)
    return status

def read():
    out = (c_double * len(OUTPUTS))()
    log.append(call(fmu, "fmi2GetReal", vrs(md, *OUTPUTS), c_size_t(len(OUTPUTS)), out))
    return [v if math.isfinite(v) else repr(v) for v in out]

def last_successful_time():
    value = c_double()
    log.append(int(fmu.dll.fmi2GetRealStatus(fmu.component, 2, byref(value))))
    return value.value if math.isfinite(value.value) else repr(value.value)

def terminated():
    value = ctypes.c_int()
    log.append(int(fmu.dll.fmi2GetBooleanStatus(fmu.component, 3, byref(value))))
    return value.value

def the_slave():
    name = md.coSimulation.modelIdentifier + "Slave"
    return next(o for o in gc.get_objects() if type(o).__name__ == name)

def run_steps(n, first=0):
    values = []
    for k in range(first, first + n):
        set_inputs(*[0.01 * ((k % 7) - 3)] * len(INPUTS))
        step(k)
        values.append(read())
    return values
"""

NORMAL = """
new_instance()
initialize()
values = run_steps(40)
lst = last_successful_time()
set_inputs(*[float("nan")] * len(INPUTS))  # refused: fmi2Error, the input named
bad_step = step(40, h=-1e-3)  # refused: fmi2Error
values_after = run_steps(5, first=40)
calls = direct_calls(fmu.component)
done(values=values, values_after=values_after, lst=lst, terminated=terminated(), log=log,
     calls=calls, bad_step=bad_step)
"""


@pytest.mark.parametrize("name", ["EhssPlant", "ArcController"])
def test_the_direct_path_is_taken_and_gives_what_pythonfmu_gives(
    unzipped: dict[str, Path], name: str
) -> None:
    direct = _probe(NORMAL, unzipped[name], direct=True)
    forwarded = _probe(NORMAL, unzipped[name], direct=False)
    for run in (direct, forwarded):
        assert run.returncode == 0, run.stderr[-2000:]
    # every step's set, step and read after the first call that flushed the slave's log
    assert direct["calls"] == 3 * 45 + 2
    assert forwarded["calls"] == 0
    for key in ("values", "values_after", "lst", "terminated", "log", "bad_step", "messages"):
        assert direct[key] == forwarded[key], key
    assert direct["bad_step"] == ERROR
    assert direct["lst"] == pytest.approx(0.04)
    assert "is not finite" in direct.messages() and "communicationStepSize" in direct.messages()
    # the slave's naming message never reaches the host, even with every category on
    assert not any(text.strip().isdigit() for _, text in direct["messages"])


LIFETIME = """
new_instance()
initialize()
first = run_steps(10)
state = c_void_p()
log.append(call(fmu, "fmi2GetFMUstate", byref(state)))
ahead = run_steps(10, first=10)
log.append(call(fmu, "fmi2SetFMUstate", state))
again = run_steps(10, first=10)
size = c_size_t()
log.append(call(fmu, "fmi2SerializedFMUstateSize", state, byref(size)))
data = create_string_buffer(size.value)
log.append(call(fmu, "fmi2SerializeFMUstate", state, data, size))
state2 = c_void_p()
log.append(call(fmu, "fmi2DeSerializeFMUstate", data, size, byref(state2)))
run_steps(3, first=20)
log.append(call(fmu, "fmi2SetFMUstate", state2))
from_bytes = run_steps(10, first=10)
calls_before_reset = direct_calls(fmu.component)
log.append(call(fmu, "fmi2Reset"))
initialize()
after_reset = run_steps(10)
calls_after_reset = direct_calls(fmu.component)
# a second instance of the same FMU in this process, interleaved with the first (reset again)
log.append(call(fmu, "fmi2Reset"))
initialize()
first_component = fmu.component
new_instance()
second_component = fmu.component
initialize()
interleaved = []
for k in range(10):
    for c in (first_component, second_component):
        fmu.component = c
        interleaved.append(run_steps(1, first=k)[0])
counts = [direct_calls(c) for c in (first_component, second_component)]
for c in (first_component, second_component):
    fmu.component = c
    log.append(call(fmu, "fmi2Terminate"))
    fmu.dll.fmi2FreeInstance(c)
done(first=first, ahead=ahead, again=again, from_bytes=from_bytes, after_reset=after_reset,
     interleaved=interleaved, calls=[calls_before_reset, calls_after_reset, *counts], log=log)
"""


@pytest.mark.parametrize("name", ["EhssPlant", "ArcController"])
def test_states_reset_and_two_instances_behave_as_on_pythonfmus_path(
    unzipped: dict[str, Path], name: str
) -> None:
    direct = _probe(LIFETIME, unzipped[name], direct=True)
    forwarded = _probe(LIFETIME, unzipped[name], direct=False)
    for run in (direct, forwarded):
        assert run.returncode == 0, run.stderr[-2000:]
    for key in ("first", "ahead", "again", "from_bytes", "after_reset", "interleaved", "log"):
        assert direct[key] == forwarded[key], key
    assert direct["again"] == direct["ahead"] and direct["from_bytes"] == direct["ahead"]
    assert direct["after_reset"] == direct["first"]
    pairs = direct["interleaved"]
    assert pairs[0::2] == pairs[1::2] == direct["first"]  # the same inputs, the same outputs
    before_reset, after_reset, first, second = direct["calls"]
    assert before_reset > 0
    assert after_reset > before_reset  # the new slave after fmi2Reset named itself again
    assert first > after_reset and second == 3 * 10
    assert forwarded["calls"] == [0, 0, 0, 0]


RAISING = """
new_instance()
initialize()
run_steps(3)
def boom(*args, **kwargs):
    raise RuntimeError("boom")
the_slave().log = boom  # the slave's error report itself raises: the exception reaches C
statuses = [step(3, h=-1e-3), step(3), call(fmu, "fmi2Terminate")]
fmu.dll.fmi2FreeInstance(fmu.component)
done(statuses=statuses)
"""


def test_an_exception_out_of_the_slave_kills_the_instance_as_pythonfmu_does(
    unzipped: dict[str, Path],
) -> None:
    direct = _probe(RAISING, unzipped["EhssPlant"], direct=True)
    forwarded = _probe(RAISING, unzipped["EhssPlant"], direct=False)
    for run in (direct, forwarded):
        assert run.returncode == 0, run.stderr[-2000:]
    # fmi2Error, then the instance is dead: every later call fmi2Error; freeing it is safe
    assert direct["statuses"] == forwarded["statuses"] == [ERROR, ERROR, ERROR]
    assert direct["messages"] == forwarded["messages"]
    assert "Fatal py exception encountered: [doStep] PyObject_CallMethod" in direct.messages()
    assert "RuntimeError('boom')" in direct.messages()


def test_without_the_slave_naming_itself_every_call_goes_through_pythonfmu(
    unzipped: dict[str, Path],
) -> None:
    # a naming message the shim cannot read leaves the instance on pythonfmu's path
    script = """
new_instance()
the_slave().log("not an address", category="ehssDirectPath")
initialize()
values = run_steps(5)
done(values=values, calls=direct_calls(fmu.component), log=log)
"""
    # the slave named itself at creation; an instance made after its class stops doing so
    # is the case without a registration
    unnamed = """
new_instance()
cls = type(the_slave())
cls_log = cls.log
def quiet(self, msg, *args, **kwargs):
    if "ehssDirectPath" not in (*args, *kwargs.values()):
        cls_log(self, msg, *args, **kwargs)
cls.log = quiet
log.append(call(fmu, "fmi2Reset"))  # a new slave, which does not name itself
initialize()
values = run_steps(5)
done(values=values, calls=direct_calls(fmu.component), log=log)
"""
    garbled = _probe(script, unzipped["EhssPlant"], direct=True)
    silent = _probe(unnamed, unzipped["EhssPlant"], direct=True)
    forwarded = _probe(unnamed, unzipped["EhssPlant"], direct=False)
    for run in (garbled, silent, forwarded):
        assert run.returncode == 0, run.stderr[-2000:]
    assert silent["calls"] == 0 and forwarded["calls"] == 0
    assert silent["values"] == forwarded["values"] and silent["log"] == forwarded["log"]
    assert set(silent["log"]) == {OK}
    # the garbled message came after the real one: the instance stays on the direct path
    assert garbled["calls"] > 0 and garbled["values"] == silent["values"]


PERCENT = """
import json, struct, zlib
from pythonfmu.enums import Fmi2Status
new_instance()
initialize()
run_steps(2)
the_slave().log("50%% of [%d] %s%s%s%s%s%s%s%s", Fmi2Status.warning)
log.append(call(fmu, "fmi2Terminate"))
# a serialized state with a valid header and CRC-32 whose class name holds conversions: the
# slave's refusal names that class
inner = json.dumps({"format": "ehss-state-1", "state": {"__obj": "%s%s%s%s%s%s%s%s:x"}}).encode()
blob = b"ehss-st1" + struct.pack("<Q", len(inner)) + struct.pack("<I", zlib.crc32(inner)) + inner
state = c_void_p()
log.append(call(fmu, "fmi2DeSerializeFMUstate", create_string_buffer(blob, len(blob)),
                c_size_t(len(blob)), byref(state)))
log.append(call(fmu, "fmi2SetFMUstate", state))
done(log=log)
"""


def test_a_percent_sign_in_a_slave_message_is_text_on_both_paths(
    unzipped: dict[str, Path],
) -> None:
    direct = _probe(PERCENT, unzipped["EhssPlant"], direct=True)
    forwarded = _probe(PERCENT, unzipped["EhssPlant"], direct=False)
    for run in (direct, forwarded):
        assert run.returncode == 0, run.stderr[-2000:]
    assert direct["log"] == forwarded["log"]
    assert direct["log"][-1] == ERROR  # fmi2SetFMUstate refused the forged state
    assert direct["messages"] == forwarded["messages"]
    assert "50%% of [%d] %s%s%s%s%s%s%s%s" in direct.messages()
    assert "untrusted class '%s%s%s%s%s%s%s%s:x'" in direct.messages()


DISTINCT = """
new_instance()
initialize()
run_steps(30)
alone = []
for name in OUTPUTS:  # each output alone: a different list of value references every call
    out = (c_double * 1)()
    log.append(call(fmu, "fmi2GetReal", vrs(md, name), c_size_t(1), out))
    alone.append(out[0])
in_place = []
one = vrs(md, OUTPUTS[0])  # a host that overwrites one array in place between calls
for name in OUTPUTS:
    one[0] = by_name[name].valueReference
    out = (c_double * 1)()
    log.append(call(fmu, "fmi2GetReal", one, c_size_t(1), out))
    in_place.append(out[0])
done(alone=alone, in_place=in_place, together=read(), log=log)
"""


def test_each_output_read_alone_gives_its_own_value(unzipped: dict[str, Path]) -> None:
    direct = _probe(DISTINCT, unzipped["EhssPlant"], direct=True)
    forwarded = _probe(DISTINCT, unzipped["EhssPlant"], direct=False)
    for run in (direct, forwarded):
        assert run.returncode == 0, run.stderr[-2000:]
    for key in ("alone", "in_place", "together", "log"):
        assert direct[key] == forwarded[key], key
    assert direct["alone"] == direct["in_place"] == direct["together"]
    assert len(set(direct["together"])) >= 3  # the outputs differ: a stale list would show
    assert set(direct["log"]) == {OK}


BAD_REFERENCE = """
new_instance()
initialize()
run_steps(2)
out = (c_double * 1)()
statuses = [call(fmu, "fmi2GetReal", (c_uint * 1)(vr), c_size_t(1), out)
            for vr in (99999, 0x80000001)]
statuses.append(step(2))  # the instance still works
done(statuses=statuses, calls=direct_calls(fmu.component))
"""


def test_a_bad_value_reference_in_get_real_is_an_error_naming_it(
    unzipped: dict[str, Path],
) -> None:
    direct = _probe(BAD_REFERENCE, unzipped["EhssPlant"], direct=True)
    forwarded = _probe(BAD_REFERENCE, unzipped["EhssPlant"], direct=False)
    for run in (direct, forwarded):
        assert run.returncode == 0, run.stderr[-2000:]
    assert direct["calls"] == 3 * 2 + 3 and forwarded["calls"] == 0
    assert direct["statuses"] == forwarded["statuses"] == [ERROR, ERROR, OK]
    assert direct["messages"] == forwarded["messages"]
    assert "fmi2GetReal: no Real variable has valueReference 99999" in direct.messages()


STEPS = 2000
LEAK = f"""
new_instance()
initialize()
run_steps(50)
gc.collect()
objects, blocks = len(gc.get_objects()), sys.getallocatedblocks()
run_steps({STEPS}, first=50)
gc.collect()
done(objects=len(gc.get_objects()) - objects, blocks=sys.getallocatedblocks() - blocks,
     calls=direct_calls(fmu.component))
"""


def test_the_direct_path_leaves_no_python_object_behind(unzipped: dict[str, Path]) -> None:
    direct = _probe(LEAK, unzipped["EhssPlant"], direct=True)
    forwarded = _probe(LEAK, unzipped["EhssPlant"], direct=False)
    for run in (direct, forwarded):
        assert run.returncode == 0, run.stderr[-2000:]
    assert direct["calls"] == 3 * (STEPS + 50)
    # one object kept per call would be 3 per step; what is left is independent of the steps
    assert direct["objects"] <= forwarded["objects"]
    assert direct["blocks"] < STEPS // 2, direct["blocks"]


CATEGORIES = """
from pythonfmu.enums import Fmi2Status
new_instance()
initialize()
log.append(call(fmu, "fmi2SetDebugLogging", 1, 1, (c_char_p * 1)(b"chosen")))
slave = the_slave()
def say(tag):
    slave.log(f"{tag} chosen", Fmi2Status.ok, "chosen")
    slave.log(f"{tag} other", Fmi2Status.ok, "other")
    slave.log(f"{tag} none", Fmi2Status.ok)
    slave.log(f"{tag} warning", Fmi2Status.warning, "other")
say("direct")
set_inputs(*[0.0] * len(INPUTS))  # flushed by the direct path (where it is taken)
say("forwarded")
log.append(call(fmu, "fmi2Terminate"))  # flushed by pythonfmu
done(log=log)
"""


def test_debug_logging_on_one_category_filters_the_same_on_both_paths(
    unzipped: dict[str, Path],
) -> None:
    direct = _probe(CATEGORIES, unzipped["EhssPlant"], direct=True)
    forwarded = _probe(CATEGORIES, unzipped["EhssPlant"], direct=False)
    for run in (direct, forwarded):
        assert run.returncode == 0, run.stderr[-2000:]
    assert direct["log"] == forwarded["log"]
    assert direct["messages"] == forwarded["messages"]
    shown = [text for _, text in direct["messages"]]
    # the chosen category and every warning; nothing else below a warning
    for tag in ("direct", "forwarded"):
        assert [t for t in shown if t.startswith(tag)] == [f"{tag} chosen", f"{tag} warning"]


RENAMED = """
new_instance()
initialize()
before = run_steps(3)
class Impostor:  # what a later naming message would point the shim to
    def set_real(self, vrs, values):
        pass
    def get_real(self, vrs):
        return [123.0] * len(vrs)
    def do_step(self, t, h):
        return True
    def _get_log_queue(self):
        return []
impostor = Impostor()
the_slave().log(str(id(impostor)), category="ehssDirectPath")
after = run_steps(5, first=3)
done(before=before, after=after, calls=direct_calls(fmu.component), log=log)
"""


def test_a_later_naming_message_does_not_reattach_the_direct_path(
    unzipped: dict[str, Path],
) -> None:
    # the slave names itself once, in the flush after fmi2Instantiate; a valid address named
    # later is not taken
    direct = _probe(RENAMED, unzipped["EhssPlant"], direct=True)
    forwarded = _probe(RENAMED, unzipped["EhssPlant"], direct=False)
    for run in (direct, forwarded):
        assert run.returncode == 0, run.stderr[-2000:]
    assert direct["calls"] == 3 * 8
    for key in ("before", "after", "log"):
        assert direct[key] == forwarded[key], key
    assert 123.0 not in sum(direct["after"], [])


FAILED_FRAME = """
import weakref
from pythonfmu.enums import Fmi2Status
new_instance()
initialize()
run_steps(2)
class Local:
    pass
refs = []
slave = the_slave()
original = slave.log
def failing(*args, **kwargs):  # the slave's error report queues a message, then raises
    local = Local()
    refs.append(weakref.ref(local))
    original("queued before the failure", Fmi2Status.warning)
    raise RuntimeError("boom")
slave.log = failing
class Watch(list):  # each message the host's logger gets, with whether `local` is alive
    def append(self, item):
        super().append([*item, refs[-1]() is not None if refs else None])
MESSAGES = Watch()
done(status=step(2, h=-1e-3))
"""


def test_the_failed_calls_frame_is_released_before_the_log_is_flushed(
    unzipped: dict[str, Path],
) -> None:
    direct = _probe(FAILED_FRAME, unzipped["EhssPlant"], direct=True)
    forwarded = _probe(FAILED_FRAME, unzipped["EhssPlant"], direct=False)
    for run in (direct, forwarded):
        assert run.returncode == 0, run.stderr[-2000:]
        assert run["status"] == ERROR
        queued, fatal = run["messages"]
        assert queued == [1, "queued before the failure", False]  # the traceback was released
        assert fatal[0] == 4 and "[doStep] PyObject_CallMethod" in fatal[1]
    assert "RuntimeError('boom')" in direct["messages"][1][1]
