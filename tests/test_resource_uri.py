"""fmi2Instantiate with every resource-location form FMI 2.0 allows, and with ones the FMU cannot
use (fmu_support/status_shim.c, resource_folder): each FMU call runs in a child process, so a
segfault of the host is a failed test."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.fmi_probe import extract, probe

RUN_ONE_STEP = """
md, fmu = load(sys.argv[1])
uri = sys.argv[2] if len(sys.argv) > 2 else None
if not instantiate(fmu, None if uri is None else uri.encode("utf-8", "surrogateescape")):
    done(instantiated=False)
else:
    statuses = [
        call(fmu, "fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0),
        call(fmu, "fmi2EnterInitializationMode"),
        call(fmu, "fmi2ExitInitializationMode"),
        call(fmu, "fmi2SetReal", vrs(md, "theta"), 1, reals(0.01)),
        call(fmu, "fmi2DoStep", 0.0, 1e-3, 1),
    ]
    out = reals(0.0)
    statuses.append(call(fmu, "fmi2GetReal", vrs(md, "u"), 1, out))
    statuses.append(call(fmu, "fmi2Terminate"))
    fmu.dll.fmi2FreeInstance(fmu.component)
    done(instantiated=True, statuses=statuses, u=out[0])
"""


def _file(path: Path) -> str:
    return "file:" + str(path)


def _localhost(path: Path) -> str:
    return "file://localhost" + Path(path).as_uri()[len("file://") :]


def _upper_case(path: Path) -> str:
    return "FILE://LocalHost" + Path(path).as_uri()[len("file://") :]


def _unencoded(path: Path) -> str:
    return "file://" + str(path)  # raw UTF-8 and spaces, as some hosts write it


ACCEPTED: dict[str, tuple[str, Callable[[Path], str]]] = {
    "file:///path (fmpy's form)": ("plain", Path.as_uri),
    "file:/path (no authority)": ("plain", _file),
    "file://localhost/path": ("plain", _localhost),
    "FILE://LocalHost/path (scheme and host in any case)": ("plain", _upper_case),
    "percent-encoded non-ASCII UTF-8 (tmp_é)": ("tmp_é", Path.as_uri),
    "percent-encoded space and '#'": ("with space #1", Path.as_uri),
    "unencoded UTF-8 and spaces": ("tmp_é with space", _unencoded),
    "a trailing slash": ("plain", lambda p: p.as_uri() + "/"),
}


@pytest.mark.parametrize("form", list(ACCEPTED))
def test_every_resource_uri_form_instantiates_and_runs(
    fmu_dir: Path, tmp_path: Path, form: str
) -> None:
    folder_name, to_uri = ACCEPTED[form]
    unzip = extract(fmu_dir / "PidController.fmu", tmp_path / folder_name)
    run = probe(RUN_ONE_STEP, unzip, to_uri(unzip / "resources"))
    assert run.returncode == 0, run.stderr[-2000:]
    assert run["instantiated"], run.messages()
    assert run["statuses"] == [0] * 7, run.messages()
    assert run["u"] < 0.0  # theta above the reference (0 at t = 0): the PID pushes it down


REFUSED: dict[str, tuple[Callable[[Path], str | None], str]] = {
    "an unknown scheme": (lambda p: "http://example.com/resources", "scheme"),
    "a folder that does not exist": (lambda p: (p.parent / "gone").as_uri(), "does not exist"),
    "a file, not a folder": (lambda p: (p / "slavemodule.txt").as_uri(), "not a folder"),
    "another host": (lambda p: "file://example.com" + str(p), "host"),
    "a relative path": (lambda p: "file:resources", "absolute"),
    "a broken percent-escape": (lambda p: p.as_uri() + "%G1", "percent"),
    "an escaped NUL byte": (lambda p: p.as_uri() + "%00x", "NUL"),
    "an escaped invalid UTF-8 byte": (lambda p: p.as_uri() + "%FF", "UTF-8"),
    "the FMU's root, not its resources": (lambda p: p.parent.as_uri(), "slavemodule.txt"),
    "no resource location at all": (lambda p: None, "no resource location"),
}


@pytest.mark.parametrize("form", list(REFUSED))
def test_an_unusable_resource_uri_gives_null_and_a_message(
    fmu_dir: Path, tmp_path: Path, form: str
) -> None:
    to_uri, reason = REFUSED[form]
    unzip = extract(fmu_dir / "PidController.fmu", tmp_path / "plain")
    uri = to_uri(unzip / "resources")
    run = probe(RUN_ONE_STEP, unzip, *([] if uri is None else [uri]))
    assert run.returncode == 0, run.stderr[-2000:]  # no crash
    assert run["instantiated"] is False
    assert [status for status, _ in run["messages"]] == [3]  # one fmi2Error message
    assert reason in run.messages()


def test_a_folder_whose_decoded_path_holds_percent_20_is_refused(
    fmu_dir: Path, tmp_path: Path
) -> None:
    """pythonfmu 0.7 turns every "%20" of the path it is given into a space, so such a folder
    cannot be loaded; it is refused with a message instead."""
    unzip = extract(fmu_dir / "PidController.fmu", tmp_path / "a%20b")
    run = probe(RUN_ONE_STEP, unzip, (unzip / "resources").as_uri())
    assert run.returncode == 0, run.stderr[-2000:]
    assert run["instantiated"] is False
    assert "%20" in run.messages()


@pytest.fixture(scope="module")
def packages(fmu_dir: Path) -> Path:
    from ehss.components.packages import build_packages

    build_packages(fmu_dir)
    return fmu_dir


def test_simulate_with_a_non_ascii_temporary_folder(packages: Path, tmp_path: Path) -> None:
    """fmpy writes a percent-encoded URI for the FMUs it extracts under TMPDIR=.../tmp_é."""
    tmp = tmp_path / "tmp_é"
    tmp.mkdir()
    cmd = [sys.executable, "-m", "ehss.cli", "simulate", str(packages / "pid_slow.ssp")]
    cmd += ["--stop", "0.1", "--out", str(tmp_path / "out")]
    run = subprocess.run(cmd, capture_output=True, text=True, env=os.environ | {"TMPDIR": str(tmp)})
    assert run.returncode == 0, run.stderr[-2000:]
    assert list((tmp_path / "out").glob("*.csv"))
