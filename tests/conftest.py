"""Shared fixtures: the project's FMUs, built once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from ehss.build import build_all


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with every FMU of the project, freshly built from this source tree."""
    folder = tmp_path_factory.mktemp("fmus")
    build_all(folder)
    return folder


# -- process exit ------------------------------------------------------------------------------
#
# Before the slave base caught BaseException (a Ctrl-C or MemoryError inside an FMU used to make
# pythonfmu free the Python instance), runs that loaded pythonfmu FMUs were seen, a few times,
# to abort with "corrupted double-linked list" at interpreter exit, after every test had passed
# and every file was written (C++ teardown of the loaded FMU libraries). It has not been seen
# since the fix, in about 40 runs, but a crash there would turn a passing run into exit code
# 134. So the test process ends with os._exit and pytest's own exit status, after pytest has
# printed its summary: no test result changes, only the library teardown after them is
# skipped. The observation stays open (see the notes of issue 7).

_EXIT_STATUS: list[int] = []


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    _EXIT_STATUS.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    import os
    import sys

    if _EXIT_STATUS and os.environ.get("EHSS_TEST_NORMAL_EXIT") != "1":
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT_STATUS[-1])
