"""`ehss bench` as a user runs it: its JSON schema, and a clean exit."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

KEYS = {
    "rtf",
    "ctrl_step_us_p50",
    "ctrl_step_us_p99",
    "plant_step_us_p50",
    "plant_step_us_p99",
    "master_us_per_step",
    "monolithic_rtf",
    "fmi_overhead_ratio",
    "peak_rss_mb",
}


@pytest.fixture(scope="module")
def packages(fmu_dir: Path) -> Path:
    from ehss.components.packages import build_packages

    build_packages(fmu_dir)
    return fmu_dir


def test_bench_writes_its_figures_and_exits_cleanly(packages: Path, tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    cmd = [sys.executable, "-m", "ehss.cli", "bench", "--fmus", str(packages), "--runs", "1"]
    cmd += ["--stop", "0.05", "--json", str(out)]  # all four loops, one process each
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    figures = json.loads(out.read_text())["loops"]
    assert set(figures) == {"arc", "rbf_smc", "eso_bc", "pid"}
    for loop in figures.values():
        assert set(loop) == KEYS and all(v > 0 for v in loop.values())
    # one worker pool, closed and joined: nothing for the resource tracker to report at exit
    assert "leaked" not in proc.stderr and "Warning" not in proc.stderr
