"""Delay compensation (controller parameter delay_compensation) in a Jacobi loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ehss.master import simulate_ssp
from ehss.results import loop_metrics

STOP = 4.0


@pytest.fixture(scope="module")
def packages(fmu_dir: Path) -> Path:
    from ehss.packages import build_packages

    build_packages(fmu_dir)
    return fmu_dir


def run(packages: Path, loop: str, order: str, compensate: int | None) -> dict[str, float]:
    overrides = {} if compensate is None else {"ctrl": {"delay_compensation": compensate}}
    result = simulate_ssp(
        packages / f"{loop}_slow.ssp", stop=STOP, order=order, overrides=overrides, quiet=True
    )
    assert result.complete and np.all(np.isfinite(result.values))
    metrics = loop_metrics(result)
    assert metrics is not None
    return metrics


def test_off_by_default(packages: Path) -> None:
    assert run(packages, "pid", "jacobi", None) == run(packages, "pid", "jacobi", 0)


def test_compensation_brings_the_arc_jacobi_error_back_to_its_gauss_seidel_level(
    packages: Path,
) -> None:
    gs = run(packages, "arc", "gs", None)
    jacobi = run(packages, "arc", "jacobi", None)
    compensated = run(packages, "arc", "jacobi", 1)
    assert jacobi["max_deg"] > 1.2 * gs["max_deg"]  # the delay costs the ARC
    assert abs(compensated["max_deg"] / gs["max_deg"] - 1.0) < 0.10
    assert abs(compensated["mean_deg"] / gs["mean_deg"] - 1.0) < 0.10
