"""Memory stays flat over many runs in one process (ehss/cosim/fmu_cache.py): each distinct FMU is
extracted and its binary loaded once, however many times ``simulate_ssp`` runs it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

# Extracting anew for every run grew a process by these per run of pid_slow.ssp
# (scripts/memory_per_run.py, docs/performance.md "Memory over many runs").
BEFORE_KB_PER_RUN = 685.0
BEFORE_MAPS_PER_RUN = 26.0

RUNS = """
import json, sys
from pathlib import Path
from ehss.cosim.master import simulate_ssp

def rss_kb():
    status = Path("/proc/self/status").read_text().splitlines()
    return int(next(line for line in status if line.startswith("VmRSS:")).split()[1])

def maps():
    return len(Path("/proc/self/maps").read_text().splitlines())

rows = {}
for run in range(1, 51):
    result = simulate_ssp(Path(sys.argv[1]), stop=0.01, quiet=True)
    assert result.complete and len(result.time) == 10
    if run in (10, 50):
        rows[run] = (rss_kb(), maps())
print(json.dumps(rows))
"""


@pytest.fixture(scope="module")
def packages(fmu_dir: Path) -> Path:
    from ehss.components.packages import build_packages

    build_packages(fmu_dir)
    return fmu_dir


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs Linux /proc")
def test_memory_and_mappings_stay_flat_over_50_runs_in_one_process(packages: Path) -> None:
    run = subprocess.run(
        [sys.executable, "-c", RUNS, str(packages / "pid_slow.ssp")],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    rows = json.loads(run.stdout.splitlines()[-1])
    (rss10, maps10), (rss50, maps50) = rows["10"], rows["50"]
    # over runs 10-50, before: +1040 mappings and +27 MB; now no mapping more than a few
    # allocator arenas could add, and a tenth of the memory per run at most (measured: 0
    # mappings, a few kB per run, strings that pythonfmu's binary leaks at instantiation)
    assert maps50 - maps10 <= 4 < 0.01 * BEFORE_MAPS_PER_RUN * 40
    assert (rss50 - rss10) / 40 <= 0.1 * BEFORE_KB_PER_RUN
