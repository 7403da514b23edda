"""Result files (CSV cross-check style, metrics JSON, PNG), written atomically, and ``ehss
simulate``: complete runs, failed runs that leave only files marked incomplete, bad input."""

from __future__ import annotations

import json
import os
import signal
import threading
from pathlib import Path

import numpy as np
import pytest

from ehss.cli import main
from ehss.cosim.master import Result, simulate_ssp
from ehss.files.atomic import atomic_path
from ehss.studies.metrics import tracking_metrics
from ehss.studies.results import read_csv, write_csv, write_run


def test_the_csv_has_a_quoted_header_time_first_and_full_precision(
    tiny_ssp: Path, tmp_path: Path
) -> None:
    result = simulate_ssp(tiny_ssp, quiet=True)
    path = write_csv(result, tmp_path / "run.csv")
    assert path.read_text().splitlines()[0] == '"time","ctrl.u","ctrl.e1","plant.y"'
    names, data = read_csv(path)
    assert names == ("time", *result.names)
    assert np.array_equal(data[:, 0], result.time)
    assert np.array_equal(data[:, 1:], result.values)  # every double read back bit for bit


def test_the_json_holds_metrics_of_the_controllers_e1_and_u_wall_time_and_settings(
    tiny_ssp: Path, tmp_path: Path
) -> None:
    result = simulate_ssp(tiny_ssp, quiet=True, order="jacobi")
    files = write_run(result, tmp_path, "run")
    assert [f.name for f in files] == ["run.csv", "run.json"]  # no theta_ref: no loop plot
    doc = json.loads((tmp_path / "run.json").read_text())
    assert doc["complete"] is True and doc["error"] is None
    assert doc["time_reached"] == pytest.approx(0.2) and doc["rows"] == 200
    assert doc["metrics"] == tracking_metrics(result["ctrl.e1"], result["ctrl.u"])
    assert set(doc["metrics"]) == {
        "max_deg",
        "mean_deg",
        "std_deg",
        "max_abs_u",
        "mean_abs_du",
        "chattering_v",
    }
    assert doc["wall_time_s"] > 0.0
    settings = doc["settings"]
    assert settings["order"] == "jacobi" and settings["step"] == 0.001
    assert settings["parameter_set"] == "nominal" and settings["ssp"] == str(tiny_ssp)


def loop_result(complete: bool = True) -> Result:
    t = np.arange(100) * 1e-3
    ref = 0.1 * (1 - np.cos(t))
    values = np.column_stack([ref, ref - 1e-4, -1e-4 * np.ones_like(t), np.sin(t), ref - 1e-4])
    names = ("ctrl.theta_ref", "ctrl.x", "ctrl.e1", "ctrl.u", "plant.theta")
    return Result(t, names, values, complete, 0.1, 0.01, {"system": "loop"}, None)


def test_a_complete_loop_run_gets_a_png_of_tracking_error_and_input(tmp_path: Path) -> None:
    files = write_run(loop_result(), tmp_path, "loop")
    assert [f.name for f in files] == ["loop.csv", "loop.json", "loop.png"]
    assert (tmp_path / "loop.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_interrupted_write_leaves_no_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "run.csv"
    with pytest.raises(KeyboardInterrupt), atomic_path(target) as tmp:
        tmp.write_text('"time"\n0\n')
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
    target.write_text("old, complete")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError
    assert target.read_text() == "old, complete" and list(tmp_path.iterdir()) == [target]


def test_simulate_writes_csv_json_and_applies_set_overrides(
    tiny_ssp: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    args = ["simulate", str(tiny_ssp), "--out", str(out), "--quiet", "--stop", "0.05"]
    assert main([*args, "--set", "ctrl.gain=2", "--set", "plant.k=1.5", "--order", "jacobi"]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(out / "tiny_loop.csv"), str(out / "tiny_loop.json")]
    doc = json.loads((out / "tiny_loop.json").read_text())
    assert doc["settings"]["overrides"] == {"ctrl": {"gain": 2.0}, "plant": {"k": 1.5}}
    names, data = read_csv(out / "tiny_loop.csv")
    assert data.shape == (50, 4)
    assert data[0, names.index("ctrl.u")] == 2.0  # gain 2 x (r - y0) = 2 x 1


def test_an_fmu_error_mid_run_leaves_only_files_marked_incomplete(
    tiny_ssp: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    args = ["simulate", str(tiny_ssp), "--out", str(out), "--quiet"]
    assert main([*args, "--set", "plant.fail_time=0.05"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    line = err[-1]
    assert line.startswith("ehss simulate: FMU instance 'plant' (TinyPlant): fmi2DoStep failed")
    assert "at t = 0.05 s" in line and "left its range" in line
    assert sorted(p.name for p in out.iterdir()) == [
        "tiny_loop.incomplete.csv",
        "tiny_loop.incomplete.json",
    ]
    doc = json.loads((out / "tiny_loop.incomplete.json").read_text())
    assert doc["complete"] is False and doc["time_reached"] == pytest.approx(0.05)
    assert "left its range" in doc["error"]
    _, data = read_csv(out / "tiny_loop.incomplete.csv")
    assert data.shape[0] == 50
    # a complete run afterwards replaces the incomplete files
    assert main(args) == 0
    assert sorted(p.name for p in out.iterdir()) == ["tiny_loop.csv", "tiny_loop.json"]


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--parameter-set", "nope"], "no parameter set 'nope' (it has: nominal)"),
        (["--set", "pump.k=1"], "no component 'pump'"),
        (["--stop", "0"], "leaves no step"),
    ],
)
def test_bad_input_is_one_readable_line_and_a_nonzero_exit(
    tiny_ssp: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], match: str
) -> None:
    code = main(["simulate", str(tiny_ssp), "--out", str(tmp_path), "--quiet", *extra])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and match in err
    assert list(tmp_path.iterdir()) == []


def test_a_missing_package_is_one_readable_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", str(tmp_path / "none.ssp"), "--quiet"]) == 1
    assert "none.ssp: no such file or folder" in capsys.readouterr().err


def test_ctrl_c_leaves_only_files_marked_incomplete_with_the_time_reached(
    tiny_ssp: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        code = main(["simulate", str(tiny_ssp), "--out", str(out), "--quiet", "--stop", "60"])
    finally:
        timer.cancel()
    assert code == 130
    assert sorted(p.name for p in out.iterdir()) == [
        "tiny_loop.incomplete.csv",
        "tiny_loop.incomplete.json",
    ]
    doc = json.loads((out / "tiny_loop.incomplete.json").read_text())
    assert doc["complete"] is False and 0.0 < doc["time_reached"] < 60.0
    assert doc["error"].startswith("interrupted at t = ")
    _, data = read_csv(out / "tiny_loop.incomplete.csv")
    assert data.shape[0] == doc["rows"] == round(doc["time_reached"] / 1e-3)


def test_two_runs_of_the_same_package_write_identical_csvs(tiny_ssp: Path, tmp_path: Path) -> None:
    for out in ("a", "b"):
        assert main(["simulate", str(tiny_ssp), "--out", str(tmp_path / out), "--quiet"]) == 0
    first = (tmp_path / "a" / "tiny_loop.csv").read_bytes()
    assert first == (tmp_path / "b" / "tiny_loop.csv").read_bytes()
