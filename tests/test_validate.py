"""Reference results and ``ehss validate``: every FMU ships cross-check style references that
it passes; a 1 % change of any plant parameter of Table 1 (with an effect) or of the ARC's lam, k,
eta1, eta2 fails the default band, while libcosim, ecos's engine and another output interval
pass it; the band criterion, the reports and the exit codes are the documented ones."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from ehss.cli import main
from ehss.components.build import FMUS
from ehss.components.catalogue import CONTROLLERS, PLANT
from ehss.components.reference import REFERENCE_DIR
from ehss.cosim.validate import (
    FALLBACK_BAND,
    FOLDER,
    SUFFIXES,
    check_signal,
    check_tube,
    read_csv,
    read_opt,
    read_tolerances,
    simulate,
)
from ehss.cosim.validate_hosts import run_on
from ehss.cosim.validate_spread import FACTOR, Spread, held, write_tolerances
from ehss.files.crosscheck import write_csv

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
    assert (
        main(["validate", fmu, "--start-values", "J", "0.3", "--tube"]) == 1
    )  # 50 %: the tube too


def test_explicit_inputs_and_reference_files_are_used(
    fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A user's own files: the reference with its sibling .opt (no _tol.csv: the fallback band);
    here the inputs are zeroed, so the plant no longer follows the reference and the check
    fails."""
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
    """The plant's reference loop (the RBF-SMC's) gives the plant its u and that controller its
    theta, p_L: each FMU alone repeats the loop (the controller's u of doStep(t_k) is recorded
    at t_k+1 by fmpy)."""
    driver = next(c for c in CONTROLLERS if c.reference_loop == PLANT.reference_loop)
    plant_in = read_csv(REFERENCE_DIR / "EhssPlant_in.csv")
    plant_ref = read_csv(REFERENCE_DIR / "EhssPlant_ref.csv")
    ctrl_in = read_csv(REFERENCE_DIR / f"{driver.model_identifier}_in.csv")
    ctrl_ref = read_csv(REFERENCE_DIR / f"{driver.model_identifier}_ref.csv")
    assert np.max(np.abs(ctrl_ref["u"][1:] - plant_in["u"])) < 1e-10
    assert np.max(np.abs(plant_ref["theta"][:-1] - ctrl_in["theta"])) < 1e-10
    assert np.max(np.abs(ctrl_in["theta"])) > 0.5  # a real trajectory (slow: up to pi/4)


def test_bad_validate_input_exits_2_with_one_line(
    fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pid = str(fmu_dir / "PidController.fmu")
    not_an_fmu = tmp_path / "text.fmu"
    not_an_fmu.write_text("not a zip")
    bad = [
        [str(tmp_path / "missing.fmu")],
        [str(not_an_fmu)],
        [pid, "--start-values", "Kp"],
        [pid, "--atol", "u=x"],
        [pid, "--rtol", "-1"],
        [pid, "--atol", "nosuch=1e-3"],
        [pid, "--time-tolerance", "-0.001"],
        [pid, "--result", str(tmp_path / "missing.csv")],
    ]
    for args in bad:
        assert main(["validate", *args]) == 2, args
    err = capsys.readouterr().err.splitlines()
    assert len(err) == len(bad) and all(line.startswith("ehss validate: ") for line in err)
    assert "nosuch" in err[5] and "u=x" in err[3] and "text.fmu" in err[1]


# -- the default band: what it catches and what it lets pass --------------------------------------


def _start(fmu: Path, name: str) -> float:
    md = read_model_description(str(fmu))
    return float(next(v.start for v in md.modelVariables if v.name == name))


# Table 1: a 1 % change of each parameter with an effect (c_1 and c_3 are 0 by default, so 1 %
# of them is no change: docs/hosts.md)
PLANT_TABLE_1 = ("J", "B", "D_m", "beta_e", "k_t", "tau_c0", "tau_s0", "omega_s", "c_2", "P_s",
                 "V_t")  # fmt: skip
ARC_GAINS = ("lam", "k", "eta1", "eta2")


@pytest.mark.parametrize(
    ("model", "parameter"),
    [("EhssPlant", p) for p in PLANT_TABLE_1] + [("ArcController", p) for p in ARC_GAINS],
)
def test_a_one_percent_parameter_change_fails_the_default_band(
    model: str, parameter: str, fmu_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fmu = fmu_dir / f"{model}.fmu"
    value = 1.01 * _start(fmu, parameter)
    assert main(["validate", str(fmu), "--start-values", parameter, repr(value)]) == 1
    out = capsys.readouterr().out
    assert out.rstrip().endswith("FAIL")
    if model == "EhssPlant":  # the plant's own state: theta or omega leaves its band
        assert "FAIL  omega:" in out
    else:  # the controller's command leaves its band
        assert "FAIL  u:" in out


def _host_result(host: str, model: str, fmu: Path, path: Path, every: int = 1) -> Path:
    """``model`` on its shipped inputs in ``host``, every ``every``-th sample written to CSV."""
    ref = read_csv(REFERENCE_DIR / f"{model}_ref.csv")
    names = list(ref.dtype.names[1:])
    opts = read_opt(REFERENCE_DIR / f"{model}_ref.opt")
    run = run_on(host, fmu, read_csv(REFERENCE_DIR / f"{model}_in.csv"), opts, names)
    write_csv(path, {n: run[n][::every] for n in ("time", *names)}, digits=None)
    return path


@pytest.mark.parametrize("model", ["EhssPlant", "ArcController"])
@pytest.mark.parametrize(("host", "every"), [("libcosim", 1), ("ecospy", 1), ("libcosim", 2)])
def test_another_host_or_output_interval_passes_the_default_band(
    model: str,
    host: str,
    every: int,
    fmu_dir: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The reference inputs run in libcosim or ecos's engine, recorded every step or every
    second step (a 2 ms output interval), pass: their results are the FMU's own to the bit."""
    fmu = fmu_dir / f"{model}.fmu"
    csv = _host_result(host, model, fmu, tmp_path / f"{host}.csv", every)
    assert main(["validate", str(fmu), "--result", str(csv)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == "PASS" and all(line.split()[0] == "pass" for line in out[1:-1])
    if every == 2:  # compared at its own samples: the 1001 of 2 ms
        assert len(read_csv(csv)) == 1001


def test_the_plant_at_half_the_step_passes_the_default_band(
    fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A continuous model at a 0.5 ms communication step, its input held over each 1 ms sample
    (what the reference's input means), passes: compared at the reference's 1 ms times."""
    fmu = fmu_dir / "EhssPlant.fmu"
    names = list(read_csv(REFERENCE_DIR / "EhssPlant_ref.csv").dtype.names[1:])
    opts = read_opt(REFERENCE_DIR / "EhssPlant_ref.opt") | {"StepSize": 5e-4}
    run = simulate(fmu, held(read_csv(REFERENCE_DIR / "EhssPlant_in.csv")), opts, names)
    assert len(run) == 4001
    csv = tmp_path / "half.csv"
    write_csv(csv, {n: run[n] for n in ("time", *names)}, digits=None)
    assert main(["validate", str(fmu), "--result", str(csv)]) == 0
    assert "of 2001 samples" in capsys.readouterr().out


def test_the_other_hosts_apply_start_values_as_fmpy_does(fmu_dir: Path) -> None:
    fmu = fmu_dir / "EhssPlant.fmu"
    inputs = read_csv(REFERENCE_DIR / "EhssPlant_in.csv")
    opts = read_opt(REFERENCE_DIR / "EhssPlant_ref.opt")
    fmpy_run = run_on("fmpy", fmu, inputs, opts, ["theta", "omega"], {"J": 0.202})
    for host in ("libcosim", "ecospy"):
        run = run_on(host, fmu, inputs, opts, ["theta", "omega"], {"J": 0.202})
        assert np.array_equal(run["theta"], fmpy_run["theta"]), host
        assert np.array_equal(run["omega"], fmpy_run["omega"]), host


def test_a_perturbed_host_result_fails(
    fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--result checks what it is given: theta off by 3 bands from t = 1 s."""
    fmu = fmu_dir / "EhssPlant.fmu"
    csv = _host_result("libcosim", "EhssPlant", fmu, tmp_path / "run.csv")
    run = read_csv(csv)
    run["theta"][run["time"] >= 1.0] += (
        3 * read_tolerances(REFERENCE_DIR / "EhssPlant_tol.csv")["theta"]
    )
    write_csv(csv, {n: run[n] for n in run.dtype.names}, digits=None)
    assert main(["validate", str(fmu), "--result", str(csv)]) == 1
    out = capsys.readouterr().out
    assert "FAIL  theta:" in out and "pass  omega:" in out


def test_a_truncated_host_result_is_bad_input(
    fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A run that stopped at 1 s of the reference's 2 s is not compared on the half it has."""
    fmu = fmu_dir / "PidController.fmu"
    csv = _host_result("libcosim", "PidController", fmu, tmp_path / "run.csv")
    run = read_csv(csv)
    half = run[run["time"] <= 1.0]
    write_csv(csv, {n: half[n] for n in run.dtype.names}, digits=None)
    assert main(["validate", str(fmu), "--result", str(csv)]) == 2
    assert "covers [0, 1] s, the reference [0, 2] s" in capsys.readouterr().err


@pytest.mark.parametrize("model", ["EhssPlant", "PidController"])
def test_the_spread_measurement_reproduces_the_shipped_band(
    model: str, fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``ehss validate --spread`` is the procedure the shipped _tol.csv comes from: rerun on
    the FMUs built from this tree, it writes the same band (to the file's 6 digits)."""
    fmu = str(fmu_dir / f"{model}.fmu")
    written = tmp_path / f"{model}_tol.csv"
    assert main(["validate", fmu, "--spread", "--write-tolerances", str(written)]) == 0
    out = capsys.readouterr().out
    assert "| libcosim |" in out.splitlines()[0] and "| roundoff |" in out.splitlines()[0]
    shipped = read_tolerances(REFERENCE_DIR / f"{model}_tol.csv")
    assert read_tolerances(written) == pytest.approx(shipped, rel=1e-5)


def test_shipped_band_is_the_factor_times_its_recorded_spread() -> None:
    """Every _tol.csv: atol = FACTOR x spread, one row per reference variable."""
    for spec in FMUS:
        model = spec.model_identifier
        names = read_csv(REFERENCE_DIR / f"{model}_ref.csv").dtype.names[1:]
        rows = np.genfromtxt(REFERENCE_DIR / f"{model}_tol.csv", delimiter=",", names=True,
                             dtype=None, encoding="utf-8")  # fmt: skip
        assert [r.strip('"') for r in rows["variable"]] == list(names)
        np.testing.assert_allclose(rows["atol"], FACTOR * rows["spread"], rtol=1e-5)
        assert np.all(rows["spread"] <= 1e-2 * rows["peak"])  # a band, not a tube


def test_tolerance_file_round_trip(tmp_path: Path) -> None:
    spread = Spread(
        ["a", "b"],
        {"a": 1.0, "b": 2.0},
        {"fmpy": {"a": 1e-12, "b": 0.0}, "roundoff": {"a": 3e-9, "b": 2e-12}},
        {},
    )
    path = write_tolerances(tmp_path / "M_tol.csv", spread)
    assert read_tolerances(path) == pytest.approx({"a": FACTOR * 3e-9, "b": FACTOR * 2e-12})


# -- the criterion ---------------------------------------------------------------------------------


def test_band_is_atol_plus_rtol_times_the_reference() -> None:
    t = np.linspace(0.0, 1.0, 101)
    ref = 1.0 + t  # 1 .. 2
    assert check_signal("y", t, ref + 0.009, t, ref, atol=0.01).passed
    check = check_signal("y", t, ref + 0.011, t, ref, atol=0.01)
    assert not check.passed and check.outside == 1.0
    assert check.band == pytest.approx(0.01) and check.max_error == pytest.approx(0.011)
    y = ref.copy()
    y[50] += 0.011  # one sample outside fails, and the report names it
    one = check_signal("y", t, y, t, ref, atol=0.01)
    assert not one.passed and one.time == pytest.approx(0.5) and one.outside == 1 / 101
    # rtol: band 0.01 |ref| is 0.01 at t = 0 and 0.02 at t = 1
    assert check_signal("y", t, ref * 1.0099, t, ref, atol=0.0, rtol=0.01).passed
    assert not check_signal("y", t, ref * 1.0101, t, ref, atol=0.0, rtol=0.01).passed
    assert not check_signal("n", t, np.full_like(t, np.nan), t, ref, atol=1e9).passed


def test_time_tolerance_forgives_a_shifted_event() -> None:
    t = np.linspace(0.0, 1.0, 1001)  # 1 ms samples
    ref = (t >= 0.5).astype(float)  # a step at 0.5 s
    late = (t >= 0.502).astype(float)  # the same step 2 ms later
    assert not check_signal("s", t, late, t, ref, atol=1e-6).passed
    assert not check_signal("s", t, late, t, ref, atol=1e-6, time_tolerance=0.001).passed
    assert check_signal("s", t, late, t, ref, atol=1e-6, time_tolerance=0.002).passed


def test_the_coarser_grid_is_compared() -> None:
    t_ref = np.linspace(0.0, 1.0, 1001)
    ref = np.sin(40 * t_ref)  # linear interpolation of it at 2 ms would be off by ~2e-4
    t = t_ref[::2]
    assert check_signal("s", t, np.sin(40 * t), t_ref, ref, atol=1e-12).passed
    fine = np.linspace(0.0, 1.0, 2001)  # a finer result: compared at the reference's times
    check = check_signal("s", fine, np.sin(40 * fine), t_ref, ref, atol=1e-12)
    assert check.passed and check.samples == 1001


def test_tube_keeps_the_cross_tool_criterion() -> None:
    """--tube: 10 % of samples may lie outside +-10 % of the reference's range."""
    t = np.linspace(0.0, 1.0, 101)
    ref = t.copy()
    y = ref.copy()
    y[:10] += 0.2
    assert check_tube("y", t, y, t, ref).passed
    y[:11] += 0.2
    assert not check_tube("y", t, y, t, ref).passed
    const = np.full_like(t, 2.0)  # a constant reference: +-10 % of its magnitude
    assert check_tube("c", t, const + 0.19, t, const).passed
    assert not check_tube("c", t, const + 0.21, t, const).passed


def test_per_variable_tolerances_override_the_default(
    fmu_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """B + 1 %: omega leaves its default band (0.017 rad/s) by 0.18 rad/s; a wider atol for
    omega alone lets omega pass while theta still fails; one atol for all passes them all."""
    fmu = str(fmu_dir / "EhssPlant.fmu")
    sv = ["--start-values", "B", "90.9"]
    assert main(["validate", fmu, *sv, "--atol", "omega=1"]) == 1
    out = capsys.readouterr().out
    assert "pass  omega:" in out and "FAIL  theta:" in out
    assert main(["validate", fmu, *sv, "--atol", "1e6"]) == 0  # p_L's error is 5.2e5 Pa
    capsys.readouterr()


# -- reports --------------------------------------------------------------------------------------


def test_junit_json_and_plots_report_every_variable(
    fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fmu = str(fmu_dir / "EhssPlant.fmu")
    junit, report, plots = tmp_path / "v.xml", tmp_path / "v.json", tmp_path / "plots"
    args = ["--junit", str(junit), "--json", str(report), "--plot", str(plots)]
    # the inertia 1 % up fails theta, omega, p_L, theta_true; a wide atol for theta keeps it
    # passing (and the command the plant held, u_applied, is its input: unchanged)
    status = main(["validate", fmu, "--start-values", "J", "0.202", "--atol", "theta=1", *args])
    assert status == 1
    capsys.readouterr()
    names = list(read_csv(REFERENCE_DIR / "EhssPlant_ref.csv").dtype.names[1:])
    suite = ET.parse(junit).getroot().find("testsuite")
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases] == names
    assert suite.get("tests") == str(len(names)) and suite.get("failures") == "3"
    failed = [c.get("name") for c in cases if c.find("failure") is not None]
    assert failed == ["omega", "p_L", "theta_true"]
    props = {p.get("name"): float(p.get("value")) for p in cases[1].iter("property")}
    assert props["max_error"] > props["band"] > 0 and 0 <= props["time"] <= 2
    data = json.loads(report.read_text())
    assert data["passed"] is False and data["failures"] == 3
    by_name = {v["name"]: v for v in data["variables"]}
    assert by_name["theta"]["passed"] and by_name["theta"]["atol"] == 1.0
    assert by_name["omega"]["max_error"] == pytest.approx(props["max_error"])
    pngs = sorted(p.name for p in plots.iterdir())
    assert pngs == ["EhssPlant_omega.png", "EhssPlant_p_L.png", "EhssPlant_theta_true.png"]
    assert all((plots / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


def test_a_passing_run_writes_reports_without_plots(
    fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fmu = str(fmu_dir / "PidController.fmu")
    plots = tmp_path / "plots"
    args = ["--junit", str(tmp_path / "v.xml"), "--plot", str(plots)]
    assert main(["validate", fmu, *args]) == 0
    suite = ET.parse(tmp_path / "v.xml").getroot().find("testsuite")
    assert suite.get("failures") == "0" and len(suite.findall("testcase")) == 4
    assert not plots.exists()
    capsys.readouterr()


def test_fallback_band_without_a_tolerance_file(
    fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A user's reference without _tol.csv: FALLBACK_BAND of each variable's peak."""
    for suffix in ("_ref.csv", "_in.csv", "_ref.opt"):
        (tmp_path / f"EhssPlant{suffix}").write_bytes(
            (REFERENCE_DIR / f"EhssPlant{suffix}").read_bytes()
        )
    json_path = tmp_path / "v.json"
    ref = str(tmp_path / "EhssPlant_ref.csv")
    assert main(["validate", str(fmu_dir / "EhssPlant.fmu"), "--reference", ref,
                 "--json", str(json_path)]) == 0  # fmt: skip
    theta = json.loads(json_path.read_text())["variables"][0]
    peak = np.max(np.abs(read_csv(REFERENCE_DIR / "EhssPlant_ref.csv")["theta"]))
    assert theta["atol"] == pytest.approx(FALLBACK_BAND * peak)
    capsys.readouterr()


# -- the example CI job ----------------------------------------------------------------------------

CI = Path(__file__).resolve().parents[1] / "examples" / "ci"


def _ci_job(release: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = dict(
        os.environ, PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ["PATH"]])
    )
    return subprocess.run(
        ["sh", str(CI / "validate_fmu.sh"), *args],
        cwd=release,
        env=env,
        capture_output=True,
        text=True,
    )


def test_example_ci_job_validates_a_released_fmu_against_its_shipped_references(
    fmu_dir: Path, tmp_path: Path
) -> None:
    """The FMU alone, as downloaded from a release (no reference files beside it)."""
    shutil.copyfile(fmu_dir / "EhssPlant.fmu", tmp_path / "EhssPlant.fmu")
    good = _ci_job(tmp_path, "EhssPlant.fmu", "validation")
    assert good.returncode == 0, good.stdout + good.stderr
    suite = ET.parse(tmp_path / "validation" / "EhssPlant.xml").getroot().find("testsuite")
    names = read_csv(REFERENCE_DIR / "EhssPlant_ref.csv").dtype.names[1:]
    assert suite.get("tests") == str(len(names)) and suite.get("failures") == "0"
    assert json.loads((tmp_path / "validation" / "EhssPlant.json").read_text())["passed"]
    assert not (tmp_path / "validation" / "plots").exists()
    bad = _ci_job(tmp_path, "EhssPlant.fmu", "wrong", "--start-values", "J", "0.202")
    assert bad.returncode == 1 and bad.stdout.rstrip().endswith("FAIL")
    assert (tmp_path / "wrong" / "plots" / "EhssPlant_omega.png").is_file()
    missing = _ci_job(tmp_path, "Missing.fmu")
    assert missing.returncode == 2 and missing.stderr.startswith("ehss validate: ")


def test_example_workflow_runs_the_ci_job_on_the_fmu_it_fetches() -> None:
    yaml = pytest.importorskip("yaml")
    workflow = yaml.safe_load((CI / "github-workflow.yml").read_text())
    steps = workflow["jobs"]["validate"]["steps"]
    runs = [step.get("run", "") for step in steps]
    fetch = next(r for r in runs if r.startswith("curl"))
    fmu = fetch.split("--output ")[1].split()[0]
    assert f"examples/ci/validate_fmu.sh {fmu} validation" in runs
    upload = next(step for step in steps if step.get("uses", "").startswith("actions/upload"))
    assert upload["if"] == "always()" and upload["with"]["path"] == "validation/"


def test_validation_study_prints_its_table(fmu_dir: Path) -> None:
    """scripts/validation_study.py on one parameter (smoke test of the docs' table)."""
    script = Path(__file__).resolve().parents[1] / "scripts" / "validation_study.py"
    args = ["--fmus", str(fmu_dir), "--models", "ArcController", "--parameters", "eta2"]
    proc = subprocess.run(
        [sys.executable, str(script), *args, "--no-hosts"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    rows = proc.stdout.splitlines()
    assert len(rows) == 3 and rows[2].startswith("| ArcController eta2 = ")
    assert rows[2].split(" | ")[1] == "FAIL"
