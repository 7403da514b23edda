"""What a sweep may touch and how it ends: it writes only into a folder that is new, empty or its
own (nothing of a user's is removed), names are plain names, a damaged table or a FIFO spec is one
sentence, SIGTERM stops it like Ctrl-C, and the workers of a killed sweep do not outlive it."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from ehss.cli import main
from ehss.components.packages import build_packages
from ehss.studies.sweep import SweepError, read_spec, read_table, run_sweep

SMALL = """\
name = "{name}"
loops = ["pid"]
scenarios = ["slow"]
samples = {samples}
seed = 1
stop = {stop}
"""
EXITS_WITHIN_S = 120.0  # a hang guard: the processes checked exit within a second or two


@pytest.fixture(scope="module")
def packages(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    dest = tmp_path_factory.mktemp("packages")
    assert not build_packages(fmu_dir, dest).skipped
    return dest


def spec_file(folder: Path, name: str = "small", samples: int = 1, stop: float = 0.01) -> Path:
    path = folder / "small.toml"
    path.write_text(SMALL.format(name=name, samples=samples, stop=stop))
    return path


def user_folder(path: Path) -> Path:
    """A folder of a user's that happens to hold a ``packages/`` folder and a report."""
    (path / "packages").mkdir(parents=True)
    (path / "packages" / "keep.txt").write_text("mine")
    (path / "report.md").write_text("my report")
    return path


def untouched(path: Path) -> bool:
    return (path / "packages" / "keep.txt").read_text() == "mine" and sorted(
        p.name for p in path.iterdir()
    ) == ["packages", "report.md"]


@pytest.mark.parametrize("name", ["../../v", "/tmp/ehss_absolute_sweep", "a/b", "..", "a\\b"])
def test_a_spec_name_with_a_path_in_it_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    with pytest.raises(ValueError, match=re.escape(f"small.toml: name = {name!r} ")):
        read_spec(spec_file(tmp_path, name.replace("\\", "\\\\")))
    assert main(["sweep", str(tmp_path / "small.toml")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "name = " in err


def test_a_spec_whose_stop_is_off_its_step_grid_is_refused(tmp_path: Path) -> None:
    path = spec_file(tmp_path, stop=0.01)
    path.write_text(path.read_text() + "step = 0.006\n")
    with pytest.raises(ValueError, match="stop = 0.01 is 1.66667 steps of 0.006, not a whole"):
        read_spec(path)
    path.write_text(path.read_text().replace("stop = 0.01", "stop = 0.012"))
    assert read_spec(path).stop == 0.012


def test_a_sweep_into_a_users_folder_is_refused_and_removes_nothing(
    packages: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mine = user_folder(tmp_path / "v")
    argv = ["sweep", str(spec_file(tmp_path)), "--fmus", str(packages), "--quiet"]
    for extra in ([], ["--restart"], ["--report-only"]):
        assert main([*argv, "--out", str(mine), "--workers", "1", *extra]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(mine) in err, err
        assert untouched(mine)


def test_a_sweep_into_the_current_folder_of_a_user_is_refused(
    packages: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = spec_file(tmp_path)
    mine = user_folder(tmp_path / "work")
    monkeypatch.chdir(mine)
    assert main(["sweep", str(spec), "--out", ".", "--fmus", str(packages), "--quiet"]) == 1
    assert untouched(mine)


def test_a_sweep_runs_in_a_new_or_empty_folder_and_restarts_in_its_own_only(
    packages: Path, tmp_path: Path
) -> None:
    spec = read_spec(spec_file(tmp_path))
    (tmp_path / "empty").mkdir()
    for out in (tmp_path / "new", tmp_path / "empty"):
        assert run_sweep(spec, out, packages, workers=1, progress=False).ran == 1
    own = tmp_path / "new"
    (own / "packages" / "notes.txt").write_text("a note")  # a user's file in the sweep's folder
    again = run_sweep(spec, own, packages, workers=1, progress=False, restart=True)
    assert again.ran == 1 and len(read_table(again.table)) == 1
    assert (own / "packages" / "notes.txt").read_text() == "a note"
    (own / "spec.json").write_text('{"mine": 1}')  # no longer a sweep's spec.json
    with pytest.raises(SweepError, match="not the spec.json of a sweep"):
        run_sweep(spec, own, packages, workers=1, progress=False, restart=True)


def test_a_damaged_row_of_the_table_is_named(packages: Path, tmp_path: Path) -> None:
    spec = read_spec(spec_file(tmp_path, samples=2))
    out = run_sweep(spec, tmp_path / "out", packages, workers=1, progress=False)
    lines = out.table.read_text().splitlines()
    short = lines[:2] + [lines[2].rsplit(",", 3)[0]]  # a row that lost three fields
    out.table.write_text("\n".join(short) + "\n")
    with pytest.raises(SweepError, match=r"samples.csv, line 3: \d+ fields where the header"):
        read_table(out.table)
    cells = lines[2].split(",")
    cells[lines[0].split(",").index("M_e_deg")] = "lots"
    out.table.write_text("\n".join([*lines[:2], ",".join(cells)]) + "\n")
    with pytest.raises(SweepError, match="line 3: M_e_deg = 'lots' is not a value"):
        run_sweep(spec, tmp_path / "out", packages, workers=1, progress=False)


def test_a_fifo_as_the_spec_is_refused_not_waited_on(tmp_path: Path) -> None:
    fifo = tmp_path / "spec.toml"
    os.mkfifo(fifo)
    done = subprocess.run(  # in its own process: reading the FIFO would block for ever
        [sys.executable, "-m", "ehss.cli", "sweep", str(fifo)],
        capture_output=True,
        text=True,
        timeout=EXITS_WITHIN_S,
    )
    assert done.returncode == 1 and "spec.toml: not a regular file" in done.stderr


def _sweep_process(spec: Path, out: Path, packages: Path, tmp: Path, workers: int) -> Any:
    argv = [sys.executable, "-m", "ehss.cli", "sweep", str(spec), "--out", str(out)]
    argv += ["--fmus", str(packages), "--quiet", "--workers", str(workers)]
    env = {**os.environ, "TMPDIR": str(tmp)}
    return subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _children(pid: int) -> set[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return {int(c) for c in path.read_text().split()} if path.exists() else set()


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def _wait_until(condition: Any, what: str) -> None:
    deadline = time.monotonic() + EXITS_WITHIN_S
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"still waiting after {EXITS_WITHIN_S:g} s: {what}")
        time.sleep(0.1)


def _temporaries(tmp: Path) -> list[str]:
    return sorted(p.name for p in tmp.iterdir() if p.name.startswith("ehss"))


def test_the_workers_of_a_killed_sweep_exit_and_clean_up(packages: Path, tmp_path: Path) -> None:
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    spec = spec_file(tmp_path, samples=40, stop=2.0)
    proc = _sweep_process(spec, tmp_path / "out", packages, tmp, workers=2)
    workers: set[int] = set()
    try:
        # a worker busy: a run's extracted FMUs are in the temporary folder
        _wait_until(lambda: any(n.startswith("ehss_fmus_") for n in _temporaries(tmp)), "a run")
        workers = _children(proc.pid)
        assert workers
        proc.kill()
        proc.wait()
        _wait_until(lambda: not any(_alive(w) for w in workers), "the orphaned workers")
    finally:
        proc.kill()
        for w in workers:  # whatever is left of them (none, unless the test failed)
            if _alive(w):
                os.kill(w, signal.SIGKILL)
    assert _temporaries(tmp) == []


def test_sigterm_stops_a_sweep_like_ctrl_c_keeping_its_rows(packages: Path, tmp_path: Path) -> None:
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    spec = spec_file(tmp_path, samples=40, stop=2.0)
    proc = _sweep_process(spec, tmp_path / "out", packages, tmp, workers=1)
    table = tmp_path / "out" / "samples.csv"
    try:
        _wait_until(lambda: table.is_file() and len(table.read_text().splitlines()) > 1, "a row")
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate()
    finally:
        proc.kill()
    assert proc.returncode == 143, err
    assert b"rerun the same command to resume" in err
    assert 1 <= len(read_table(table)) < 40
    assert _temporaries(tmp) == []
