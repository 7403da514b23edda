"""A process that ran one of our FMUs exits cleanly (fmu_support/status_shim.c, release_real).

pythonfmu's binary releases its global Python state twice at exit, the second time in freed memory,
which now and then aborted a finished run with "corrupted double-linked list" (exit status 134).
The shim releases it first. The write into freed memory is silent unless malloc's lists happen to
be hit, so the check runs the process under valgrind, which reports every such access.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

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
