"""Every study script in scripts/ runs: each on a tiny horizon in a subprocess, as a user runs
it, exits 0 and prints its table; a malformed option ends it with one line naming the option."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = ROOT / "scripts"
STOP = "0.05"  # s: 50 steps at 1 ms

# script: (arguments, a line of its table); "{fmus}" is a folder of freshly built FMUs and SSPs
CASES: dict[str, tuple[list[str], str]] = {
    "arc_adaptation.py": (
        ["--stop", STOP, "--factors", "1", "--jobs", "1"],
        r"k_t x1, estimate, gamma_g2 [\d.]+ \(default\) +g2_hat/g2 [\d.]+ -> [\d.]+",
    ),
    "arc_margins.py": (
        ["--stop", STOP, "--stop-nominal", STOP, "--factors", "1.5", "--jobs", "2"],
        r"ESO-BC holds the gain factors: k_t",
    ),
    "arc_noise_paths.py": (["--stop", STOP], r"fast c_f=100 +[\d.]+"),
    "arc_slow_max_event.py": (
        ["--ssp", "{fmus}/arc_slow.ssp", "--stop", STOP],
        r"rel_tol 1e-06 theta0 1e-12: [\d.]+ at [\d.]+",
    ),
    "arc_study.py": (
        ["--stop", STOP, "--no-printed", "--no-cost"],
        r"slow c_f=0 +[\d.]+ +[\d.]+",
    ),
    "baseline_study.py": (
        ["--stop", STOP, "--jobs", "2"],
        r"ESO-BC +median +[\d.]+ us +p99",
    ),
    "controller_step_profile.py": (
        ["--ssp", "{fmus}/arc_slow.ssp", "--fmu", "{fmus}/ArcController.fmu"]
        + ["--stop", STOP, "--repeat", "1"],
        r"\| core step \(ArcController.step\) \| [\d.]+ \|",
    ),
    "core_profile.py": (["--stop", STOP, "--repeat", "1", "--top", "3"], r"plant +median +[\d.]+"),
    "delay_study.py": (
        ["pid", "gs", "arx", "--stop", STOP, "--after", "0.02"],
        r"pid arx +[\d.]+ / [\d.]+ / [\d.]+ / [\d.]+",
    ),
    "memory_per_run.py": (
        ["{fmus}/pid_slow.ssp", "--runs", "20", "--stop", "0.01"],
        r"runs 10-20: [+-][\d.]+ kB and [+-][\d.]+ mappings per run",
    ),
    "plant_cost.py": (
        ["--fmu", "{fmus}/EhssPlant.fmu", "--stop", STOP],
        r"\| 100 \| [\d.]+ \| [\d.]+ \| [\d.e+-]+ \|",
    ),
    "plant_step_profile.py": (
        ["--ssp", "{fmus}/arc_slow.ssp", "--fmu", "{fmus}/EhssPlant.fmu"]
        + ["--stop", STOP, "--repeat", "1"],
        r"\| core step \| [\d.]+ \|",
    ),
    "rbf_smc_frontier.py": (
        ["--stop", STOP, "--eta2", "2000", "--l-theta", "1000", "--substeps", "1"],
        r"\| 2000 \| 1000 \| 1 \| [\d.]+ \| [\d.]+ / [\d.]+ / [\d.]+ / [\d.]+ \|",
    ),
    "readback_study.py": (
        ["pid", "--stop", STOP],
        r"pid arx +fast c_f=100: M_e [\d.]+ / [\d.]+",
    ),
    "step_study.py": (
        ["--step", "5e-4", "--stop", STOP, "--controllers", "PID", "--jobs", "1"],
        r"PID +fast c_f= +100 step=0.0005: M_e [\d.]+",
    ),
    "validation_study.py": (
        ["--fmus", "{fmus}", "--models", "ArcController", "--parameters", "lam", "--no-hosts"],
        r"\| ArcController lam = [\d.]+ \| (PASS|FAIL) \|",
    ),
}


@pytest.fixture(scope="module")
def packages(fmu_dir: Path) -> Path:
    """The built FMUs with their SSP packages beside them."""
    from ehss.components.packages import build_packages

    build_packages(fmu_dir)
    return fmu_dir


def run_script(name: str, args: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(SCRIPTS / name), *args], cwd=ROOT, capture_output=True, text=True
    )


def test_every_study_script_has_a_smoke_case() -> None:
    scripts = {p.name for p in SCRIPTS.glob("*.py") if p.name != "study_runner.py"}
    assert scripts == set(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_script_runs_on_a_tiny_horizon_and_prints_its_table(name: str, packages: Path) -> None:
    args, table_line = CASES[name]
    run = run_script(name, [a.replace("{fmus}", str(packages)) for a in args])
    assert run.returncode == 0, run.stderr[-3000:]
    assert re.search(table_line, run.stdout), run.stdout[-3000:]


@pytest.mark.parametrize(
    ("name", "args", "message"),
    [
        ("arc_study.py", ["--set", "lam"], "--set: expected NAME=VALUE, not 'lam'"),
        ("arc_study.py", ["--set", "lam=-1"], "--set: "),
        ("rbf_smc_frontier.py", ["--plant", "J=x"], "--plant: could not convert"),
        ("arc_margins.py", ["--jobs", "0"], "--jobs: must be at least 1"),
        ("delay_study.py", ["pid", "gs", "--stop", STOP], "--after must lie in [0, --stop)"),
        ("memory_per_run.py", ["x.ssp", "--runs", "10"], "--runs must exceed 10"),
        ("plant_step_profile.py", ["--repeat", "0"], "--repeat must be at least 1, not 0"),
        ("controller_step_profile.py", ["--repeat", "0"], "--repeat must be at least 1, not 0"),
    ],
)
def test_a_bad_option_ends_the_script_with_one_line_naming_it(
    name: str, args: list[str], message: str
) -> None:
    run = run_script(name, args)
    assert run.returncode == 2
    assert "Traceback" not in run.stderr
    assert message in run.stderr.splitlines()[-1], run.stderr
