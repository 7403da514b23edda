"""pytest-benchmark suite of the closed loops (never time-gated: the machines are shared and
noisy; `ehss bench` reports medians and ratios). Each benchmark checks the run it timed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ehss.components.monolithic import run_closed_loop
from ehss.cosim.master import simulate_ssp
from ehss.studies.bench import LOOPS, SCENARIO, _controller_core
from plant_fmu.model import EhssPlant

STOP = 1.0


@pytest.fixture(scope="module")
def packages(fmu_dir: Path) -> Path:
    from ehss.components.packages import build_packages

    build_packages(fmu_dir)
    return fmu_dir


@pytest.mark.parametrize("loop", LOOPS)
def test_cosimulated_loop(benchmark, packages: Path, loop: str) -> None:  # noqa: ANN001
    result = benchmark.pedantic(
        simulate_ssp,
        args=(packages / f"{loop}_{SCENARIO}.ssp",),
        kwargs={"stop": STOP, "quiet": True},
        rounds=1,
        iterations=1,
    )
    assert result.complete and np.all(np.isfinite(result.values))


@pytest.mark.parametrize("loop", LOOPS)
def test_monolithic_loop(benchmark, loop: str) -> None:  # noqa: ANN001
    rows = benchmark.pedantic(
        lambda: run_closed_loop(EhssPlant(), _controller_core(loop), STOP),
        rounds=1,
        iterations=1,
    )
    assert np.all(np.isfinite(rows["theta"]))
