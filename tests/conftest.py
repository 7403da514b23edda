"""Shared fixtures: the project's FMUs, built once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from ehss.components.build import build_all


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with every FMU of the project, freshly built from this source tree."""
    folder = tmp_path_factory.mktemp("fmus")
    build_all(folder)
    return folder
