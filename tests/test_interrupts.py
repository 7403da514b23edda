"""Ctrl-C inside an FMU's doStep: the step completes, or fails with fmi2Error and the instance says
its state is lost (a stored FMU state brings it back); it never goes on from a half-done step, and
the KeyboardInterrupt always reaches the host. Each run is its own process (signals, timers)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from controller_fmu.slaves import ArcControllerSlave, RbfSmcControllerSlave
from plant_fmu.slave import EhssPlantSlave

PROBE = Path(__file__).resolve().parent / "interrupt_probe.py"
ROOT = PROBE.parent.parent


@pytest.mark.parametrize("slave", [ArcControllerSlave, RbfSmcControllerSlave, EhssPlantSlave])
def test_timed_ctrl_c_in_do_step_never_continues_from_a_half_done_step(
    fmu_dir: Path, slave: type
) -> None:
    fmu = fmu_dir / f"{slave.MODEL_IDENTIFIER}.fmu"
    run = subprocess.run(
        [sys.executable, str(PROBE), str(fmu), "80", "1"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    counts = json.loads(run.stdout.strip().splitlines()[-1])
    assert counts["lost"] > 0, counts  # interrupts did land inside steps
    assert counts["raised"] == counts["fired"], counts  # none swallowed
    assert counts["wrong"] == 0, counts  # no different continuation


# A closed loop whose plant steps take a fifth of a second (J = 1e-5 kg.m2, stiff but allowed):
# a watcher thread sends SIGINT whenever the main thread is inside the plant's integrator, three
# times, as a user who presses Ctrl-C again because the first did not stop a long step.
REPEATED_CTRL_C = """
import os, signal, sys, threading, time
from ehss.cli import main

def inside_integrator(thread_id):
    frame = sys._current_frames().get(thread_id)
    while frame is not None:
        if frame.f_code.co_filename.endswith("integrator.py"):
            return True
        frame = frame.f_back
    return False

def watcher():
    main_id = threading.main_thread().ident
    for _ in range(3):
        while not inside_integrator(main_id):
            time.sleep(0.001)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.02)

threading.Thread(target=watcher, daemon=True).start()
sys.exit(main(sys.argv[1:]))
"""


def test_repeated_ctrl_c_inside_a_step_ends_simulate_with_130(
    fmu_dir: Path, tmp_path: Path
) -> None:
    from ehss.components.packages import build_packages

    built = {p.stem: p for p in build_packages(fmu_dir, tmp_path / "packages").built}
    run = subprocess.run(
        [sys.executable, "-c", REPEATED_CTRL_C, "simulate", str(built["pid_slow"])]
        + ["--set", "plant.J=1e-5", "--stop", "1.0", "--quiet", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert run.returncode == 130, run.stderr[-3000:]
    assert "interrupted" in run.stderr
