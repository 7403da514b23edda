"""A process that ran one of our FMUs exits cleanly (fmu_support/status_shim.c, release_real).

pythonfmu's binary releases its global Python state twice at exit, the second time in freed memory,
which now and then aborted a finished run with "corrupted double-linked list" (exit status 134).
The shim releases it first. The write into freed memory is silent unless malloc's lists happen to
be hit, so the check runs the process under valgrind, which reports every such access. After the
shim's release the instance no longer reaches Python: a host that frees it later, from its own
exit handler, gets only the shim's memory freed and fmi2Error for every other call.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import fmpy
import pytest
from fmpy import read_model_description

from ehss.cosim import hosts
from tests.fmi_probe import extract

VALGRIND = shutil.which("valgrind")

RUN_ONE_FMU = """
import sys
import fmpy
result = fmpy.simulate_fmu(sys.argv[1], stop_time=0.005, step_size=1e-3)
assert len(result) == 6, len(result)
"""


@pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed")
def test_no_access_to_freed_memory_when_the_process_exits(fmu_dir: Path) -> None:
    env = os.environ | {"PYTHONMALLOC": "malloc"}  # valgrind sees Python's own allocations too
    run = subprocess.run(
        [VALGRIND, "--error-limit=no", sys.executable, "-c", RUN_ONE_FMU]
        + [str(fmu_dir / "EhssPlant.fmu")],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert "ERROR SUMMARY" in run.stderr  # valgrind did run
    # (the loader's own strncmp reads past rpath strings are a known valgrind false positive)
    assert "finalizePythonInterpreter" not in run.stderr, run.stderr[-4000:]


COMPILER = shutil.which("cc") or shutil.which("gcc")
LATE_FREE = Path(__file__).parent / "c_hosts" / "late_free.c"


@pytest.mark.skipif(COMPILER is None, reason="no C compiler")
@pytest.mark.parametrize("direct", [True, False], ids=["direct path", "pythonfmu's path"])
def test_an_instance_freed_after_the_shims_exit_handler_does_not_reach_python(
    fmu_dir: Path, tmp_path: Path, direct: bool
) -> None:
    try:
        preload = str(hosts.libpython())
    except hosts.HostUnavailable as err:
        pytest.skip(str(err))
    host = tmp_path / "late_free"
    include = Path(fmpy.__file__).parent / "c-code"
    build = [COMPILER, "-O1", f"-I{include}", "-o", str(host), str(LATE_FREE), "-ldl"]
    subprocess.run(build, check=True, capture_output=True)
    folder = extract(fmu_dir / "EhssPlant.fmu", tmp_path / "EhssPlant")
    md = read_model_description(folder)
    output = next(v for v in md.modelVariables if v.causality == "output").valueReference
    paths = sysconfig.get_paths()
    env = dict(os.environ, LD_PRELOAD=preload)
    env["PYTHONPATH"] = os.pathsep.join([paths["purelib"], paths["platlib"]])
    env.pop("EHSS_DIRECT_PATH", None)
    if not direct:
        env["EHSS_DIRECT_PATH"] = "0"
    shim = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    uri = (folder / "resources").as_uri()
    run = subprocess.run(
        [str(host), str(shim), uri, md.guid, str(output)], capture_output=True, text=True, env=env
    )
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    calls = 2 * 100 if direct else 0  # every read and step of the run
    assert f"stepped: errors 0, direct calls {calls}" in run.stdout
    assert (
        "after the shim's exit handler: getReal 3 doStep 3 reset 3 instantiate refused"
        in run.stdout
    )
    assert "has been finalized" in run.stdout
    assert run.stdout.rstrip().endswith("freed")
