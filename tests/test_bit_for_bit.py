"""Exact rewrites of the cores keep every output bit for bit (tests/bit_for_bit.py).

Each closed loop of 2 s (ARC default, RBF-SMC, ESO-BC, PID, each with the plant FMU; each also
in Jacobi order, with its readback and delay compensation) and the plant core alone are
compared with fingerprints recorded from the code before the rewrite: u and every published
output must be the same float64 bytes (no tolerance). A deliberate change of a law
regenerates them: ``python -m tests.bit_for_bit --write``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.bit_for_bit import GOLDEN, JACOBI_LOOPS, LOOPS, loop_fingerprint, plant_fingerprint


@pytest.fixture(scope="module")
def packages(fmu_dir: Path) -> Path:
    from ehss.components.packages import build_packages

    build_packages(fmu_dir)
    return fmu_dir


@pytest.fixture(scope="module")
def golden() -> dict[str, dict[str, str]]:
    return json.loads(GOLDEN.read_text())


def _differing(found: dict[str, str], stored: dict[str, str]) -> list[str]:
    assert set(found) == set(stored), "the recorded outputs changed: regenerate the fingerprints"
    return sorted(name for name in stored if found[name] != stored[name])


@pytest.mark.parametrize("loop", LOOPS)
def test_closed_loop_outputs_are_bit_identical(packages: Path, golden: dict, loop: str) -> None:
    assert _differing(loop_fingerprint(packages, loop), golden[loop]) == []


@pytest.mark.parametrize("loop", JACOBI_LOOPS)
def test_jacobi_loop_outputs_are_bit_identical(packages: Path, golden: dict, loop: str) -> None:
    found = loop_fingerprint(packages, loop, "jacobi")
    assert _differing(found, golden[f"{loop}_jacobi"]) == []


def test_plant_core_is_bit_identical(golden: dict) -> None:
    assert _differing(plant_fingerprint(), golden["plant"]) == []
