"""``ehss simulate`` against hostile input and hostile endings: output names that would leave
--out, integers that do not fit an fmi2Integer, FIFOs, stop times off the step grid, a package
whose FMUs unpack to more than the package's limit, SIGTERM, a stale complete result beside a new
incomplete one; each refused with one readable line, or ended cleanly."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from ehss.cli import main
from ehss.cosim.ssp import SspError, open_ssp
from ehss.cosim.ssp_write import pack_ssp
from tests.cosim.conftest import NOMINAL_CTRL, NOMINAL_PLANT, tiny_system
from tests.cosim.test_hostile_files import edit, rejected, unpacked

HANG_GUARD_S = 120.0  # the commands checked end within seconds; this only stops a hang


def one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


def cli(*argv: str, tmp: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``ehss`` in its own process (for what could hang or must receive a signal)."""
    env = {**os.environ, **({"TMPDIR": str(tmp)} if tmp else {})}
    return subprocess.run(
        [sys.executable, "-m", "ehss.cli", *argv],
        env=env,
        capture_output=True,
        text=True,
        timeout=HANG_GUARD_S,
    )


# -- names and folders --------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["../../x", "sub/x", "{absolute}", ".."])
def test_a_run_name_that_would_leave_the_output_folder_is_refused(
    tiny_ssp: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    out = tmp_path / "a" / "b" / "out"
    name = name.format(absolute=tmp_path / "x")
    argv = ["simulate", str(tiny_ssp), "--out", str(out), "--name", name, "--quiet"]
    assert main([*argv, "--stop", "0.01"]) == 1
    assert "--name" in one_line_error(capsys)
    assert [p for p in tmp_path.rglob("*") if p.is_file()] == []


# -- integers -----------------------------------------------------------------------------------


@pytest.mark.parametrize("value", ["4294967297", "2147483648", "-2147483649"])
def test_an_integer_outside_the_fmi_range_is_refused_not_wrapped(
    tiny_ssp: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    argv = ["simulate", str(tiny_ssp), "--out", str(tmp_path), "--quiet", "--stop", "0.01"]
    assert main([*argv, "--set", f"ctrl.multiplier={value}"]) == 1
    err = one_line_error(capsys)
    assert "ctrl.multiplier is Integer" in err and "outside the FMI Integer range" in err
    assert list(tmp_path.iterdir()) == []
    assert main([*argv, "--set", "ctrl.multiplier=2147483647"]) == 0  # the largest one runs


def test_an_ssv_integer_outside_the_fmi_range_is_refused(
    tmp_path: Path, tiny_fmus: dict[str, Path]
) -> None:
    folder = unpacked(tmp_path, tiny_fmus)
    ssv = "parameters/plant_nominal.ssv"
    edit(folder, '<ssv:Real value="5.0"/>', '<ssv:Integer value="4294967297"/>', ssv)
    rejected(folder, "plant_nominal.ssv: k = '4294967297' is outside the FMI Integer range")


def test_validate_refuses_an_integer_start_value_outside_the_fmi_range(
    fmu_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plant = str(fmu_dir / "EhssPlant.fmu")
    # bad input: exit 2 (docs/hosts.md, validation)
    assert main(["validate", plant, "--start-values", "noise_seed", "4294967297"]) == 2
    err = one_line_error(capsys)
    assert "--start-values noise_seed 4294967297.0 is outside the FMI Integer range" in err


def test_a_non_finite_integer_is_named_not_blamed_on_the_fmu(
    tiny_ssp: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["simulate", str(tiny_ssp), "--out", str(tmp_path), "--quiet"]
    assert main([*argv, "--set", "ctrl.multiplier=nan"]) == 1
    err = one_line_error(capsys)
    assert "ctrl.multiplier is Integer; nan is not a whole number" in err
    assert "logged no message" not in err


# -- files that are not what they seem ----------------------------------------------------------


def test_a_component_source_naming_the_package_folder_is_a_sentence(
    tmp_path: Path, tiny_fmus: dict[str, Path]
) -> None:
    folder = unpacked(tmp_path, tiny_fmus)
    edit(folder, 'source="resources/TinyPlant.fmu"', 'source="."')
    rejected(folder, "component 'plant': refused: entry '.' names the folder itself, not a file")


def test_a_fifo_as_the_package_or_its_fmu_is_refused_not_waited_on(
    tmp_path: Path, tiny_fmus: dict[str, Path]
) -> None:
    fifo = tmp_path / "loop.ssp"
    os.mkfifo(fifo)
    done = cli("simulate", str(fifo), "--quiet", "--out", str(tmp_path / "out"))
    assert done.returncode == 1 and "loop.ssp: not a regular file" in done.stderr
    folder = unpacked(tmp_path, tiny_fmus)
    (folder / "resources" / "TinyPlant.fmu").unlink()
    os.mkfifo(folder / "resources" / "TinyPlant.fmu")
    done = cli("simulate", str(folder), "--quiet", "--out", str(tmp_path / "out"))
    assert done.returncode == 1 and "TinyPlant.fmu is not a regular file" in done.stderr


# -- the horizon --------------------------------------------------------------------------------


def test_a_stop_time_off_the_step_grid_is_refused(
    tiny_ssp: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["simulate", str(tiny_ssp), "--out", str(tmp_path), "--quiet", "--step", "0.006"]
    assert main([*argv, "--stop", "0.01"]) == 1
    err = one_line_error(capsys)
    assert "stop time 0.01 is 1.66667 steps of 0.006 s" in err and "such as 0.006 or 0.012" in err
    assert list(tmp_path.iterdir()) == []
    assert main([*argv, "--stop", "0.012"]) == 0
    doc = json.loads((tmp_path / "tiny_loop.json").read_text())
    assert doc["settings"]["stop"] == pytest.approx(0.012) and doc["rows"] == 2


# -- one unpacking budget per package -----------------------------------------------------------


def unpacked_size(archive: Path) -> int:
    """Bytes the zip ``archive`` unpacks to, by its headers."""
    with zipfile.ZipFile(archive) as zf:
        return sum(i.file_size for i in zf.infolist())


def padded(fmu: Path, folder: Path, zeros: int) -> Path:
    """A copy of ``fmu`` that also carries ``zeros`` bytes of zeros (they compress to almost
    nothing)."""
    target = folder / fmu.name
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            dst.writestr(item, src.read(item.filename))
        dst.writestr("resources/zeros.bin", bytes(zeros))
    return target


def test_a_package_and_its_fmus_share_one_unpacking_budget(
    tmp_path: Path,
    tiny_fmus: dict[str, Path],
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    system = tiny_system({"nominal": NOMINAL_PLANT}, {"nominal": NOMINAL_CTRL})
    plain = pack_ssp(system, tiny_fmus, tmp_path / "plain.ssp")
    everything = unpacked_size(plain) + sum(unpacked_size(f) for f in tiny_fmus.values())
    limit = everything + 10 * 2**20  # the plain package and 10 MB more
    (tmp_path / "fat").mkdir()
    fat_fmus = {c: padded(f, tmp_path / "fat", 10 * 2**20) for c, f in tiny_fmus.items()}
    fat = pack_ssp(system, fat_fmus, tmp_path / "fat.ssp")
    # each level alone is within the limit, and so is everything the plain package unpacks to
    assert unpacked_size(fat) < limit and all(unpacked_size(f) < limit for f in fat_fmus.values())
    monkeypatch.setattr("ehss.cosim.ssp.MAX_UNPACKED_BYTES", limit)
    out = tmp_path / "out"
    assert main(["simulate", str(plain), "--out", str(out), "--quiet", "--stop", "0.01"]) == 0
    assert main(["simulate", str(fat), "--out", str(out), "--quiet", "--stop", "0.01"]) == 1
    err = one_line_error(capsys)
    assert f"refused: the package unpacks to more than {limit} bytes (its FMUs included)" in err
    with pytest.raises(SspError, match="its FMUs included"), open_ssp(fat):
        pass


# -- how a run ends -----------------------------------------------------------------------------


def test_an_interrupted_run_leaves_no_older_complete_result_beside_it(
    tiny_ssp: Path, tmp_path: Path
) -> None:
    args = ["simulate", str(tiny_ssp), "--out", str(tmp_path), "--quiet"]
    assert main(args) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny_loop.csv", "tiny_loop.json"]
    assert main([*args, "--set", "plant.fail_time=0.05"]) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "tiny_loop.incomplete.csv",
        "tiny_loop.incomplete.json",
    ]


# ``ehss simulate`` that sends itself SIGTERM 0.2 s into its step loop
TERMINATED_IN_THE_LOOP = """
import os, signal, sys, threading
import ehss.cosim.master
from ehss.cli import main
loop = ehss.cosim.master._loop
def loop_then_sigterm(*args, **kwargs):
    threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGTERM)).start()
    return loop(*args, **kwargs)
ehss.cosim.master._loop = loop_then_sigterm
sys.exit(main(sys.argv[1:]))
"""


def test_sigterm_ends_a_run_like_ctrl_c_with_no_temporary_folder_left(
    tiny_ssp: Path, tmp_path: Path
) -> None:
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-c", TERMINATED_IN_THE_LOOP, "simulate", str(tiny_ssp)]
        + ["--out", str(out), "--quiet", "--stop", "600"],
        env={**os.environ, "TMPDIR": str(tmp)},
        capture_output=True,
        text=True,
        timeout=HANG_GUARD_S,
    )
    assert done.returncode == 143, done.stderr
    assert done.stderr.strip().splitlines()[-1] == "ehss: terminated"
    assert list(tmp.iterdir()) == []
    doc = json.loads((out / "tiny_loop.incomplete.json").read_text())
    assert doc["complete"] is False and 0.0 < doc["time_reached"] < 600.0
