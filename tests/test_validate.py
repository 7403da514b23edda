"""Reference results and ``ehss validate``: every FMU ships cross-check style references that
it passes, a wrong parameter fails, the references are the recorded closed loop, and the band
criterion is the documented one."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from ehss.build import FMUS
from ehss.cli import main
from ehss.reference import REFERENCE_DIR, SUFFIXES
from ehss.validate import FOLDER, check_signal, read_csv, read_opt

MODELS = [spec.model_identifier for spec in FMUS]


@pytest.mark.parametrize("model", MODELS)
def test_every_fmu_passes_validation_against_the_references_it_ships(
    model: str, fmu_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status = main(["validate", str(fmu_dir / f"{model}.fmu")])
    out = capsys.readouterr().out.splitlines()
    assert status == 0, (
        "\n".join(out) + "\nIf the model's change is intended, regenerate and commit the "
        "references: ehss build && ehss reference --update (docs/hosts.md)"
    )
    names = read_csv(REFERENCE_DIR / f"{model}_ref.csv").dtype.names[1:]
    assert [line.split()[1].rstrip(":") for line in out[1:-1]] == list(names)  # one per variable
    assert all(line.split()[0] == "pass" for line in out[1:-1]) and out[-1] == "PASS"


def test_a_wrong_plant_inertia_fails_validation(
    fmu_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fmu = str(fmu_dir / "EhssPlant.fmu")
    assert main(["validate", fmu, "--start-values", "J", "0.3"]) == 1  # default 0.2 kg m^2
    out = capsys.readouterr().out
    assert "FAIL  theta:" in out and out.rstrip().endswith("FAIL")


def test_explicit_inputs_and_reference_files_are_used(
    fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A user's own files: the reference with its sibling .opt; here the inputs are zeroed, so
    the plant no longer follows the reference and the check fails."""
    for suffix in ("_ref.csv", "_ref.opt"):
        (tmp_path / f"EhssPlant{suffix}").write_bytes(
            (REFERENCE_DIR / f"EhssPlant{suffix}").read_bytes()
        )
    zero = tmp_path / "zero_in.csv"
    zero.write_text('"time","u"\n0,0\n2,0\n')
    fmu = str(fmu_dir / "EhssPlant.fmu")
    ref = str(tmp_path / "EhssPlant_ref.csv")
    assert main(["validate", fmu, "--reference", ref]) == 1  # no sibling inputs: u = 0
    assert main(["validate", fmu, "--reference", ref, "--inputs", str(zero)]) == 1
    ok = str(REFERENCE_DIR / "EhssPlant_in.csv")
    assert main(["validate", fmu, "--reference", ref, "--inputs", ok]) == 0
    capsys.readouterr()


@pytest.mark.parametrize("model", MODELS)
def test_reference_files_follow_the_cross_check_format_and_are_shipped(
    model: str, fmu_dir: Path
) -> None:
    ref = REFERENCE_DIR / f"{model}_ref.csv"
    header = ref.read_text().splitlines()[0].split(",")
    assert header[0] == '"time"' and all(h.startswith('"') and h.endswith('"') for h in header)
    assert len(header) - 1 <= 10 and ref.stat().st_size <= 1_000_000
    opts = read_opt(REFERENCE_DIR / f"{model}_ref.opt")
    assert set(opts) == {"StartTime", "StopTime", "StepSize", "RelTol"}
    data = read_csv(ref)
    assert data["time"][0] == opts["StartTime"] and data["time"][-1] == opts["StopTime"]
    with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as z:
        for suffix in SUFFIXES:
            committed = (REFERENCE_DIR / f"{model}{suffix}").read_bytes()
            assert z.read(f"{FOLDER}/{model}{suffix}") == committed
            assert (fmu_dir / f"{model}{suffix}").read_bytes() == committed  # beside the FMU


def test_references_are_the_recorded_closed_loop() -> None:
    """The ARC loop's u drives the plant and its theta, p_L drive the controller: each FMU
    alone repeats the loop (the controller's u of doStep(t_k) is recorded at t_k+1 by fmpy)."""
    plant_in = read_csv(REFERENCE_DIR / "EhssPlant_in.csv")
    plant_ref = read_csv(REFERENCE_DIR / "EhssPlant_ref.csv")
    arc_in = read_csv(REFERENCE_DIR / "ArcController_in.csv")
    arc_ref = read_csv(REFERENCE_DIR / "ArcController_ref.csv")
    assert np.max(np.abs(arc_ref["u"][1:] - plant_in["u"])) < 1e-10
    assert np.max(np.abs(plant_ref["theta"][:-1] - arc_in["theta"])) < 1e-10
    assert np.max(np.abs(arc_in["theta"])) > 0.5  # a real trajectory (slow: up to pi/4)


def test_band_criterion_allows_ten_percent_of_samples_outside_ten_percent_of_the_range() -> None:
    t = np.linspace(0.0, 1.0, 101)
    ref = t.copy()  # range 1: band +-0.1
    y = ref.copy()
    y[:10] += 0.2  # 10 of 101 samples outside
    assert check_signal("y", t, y, t, ref).passed
    y[:11] += 0.2
    assert not check_signal("y", t, y, t, ref).passed
    assert check_signal("y", t, ref + 0.099, t, ref).outside == 0.0
    const = np.full_like(t, 2.0)  # a constant reference: +-10 % of its magnitude
    assert check_signal("c", t, const + 0.19, t, const).passed
    assert not check_signal("c", t, const + 0.21, t, const).passed
    assert not check_signal("n", t, np.full_like(t, np.nan), t, ref).passed


def test_bad_validate_input_exits_non_zero_with_one_line(
    fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["validate", str(tmp_path / "missing.fmu")]) == 1
    assert main(["validate", str(fmu_dir / "PidController.fmu"), "--start-values", "Kp"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all(line.startswith("ehss validate: ") for line in err)
