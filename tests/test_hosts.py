"""Third-party hosts give our Jacobi master's run: the ARC loop on both scenarios over 2 s in
libcosim (in process), the ecos CLI (a separate non-Python process) and ecos's engine through
ecospy, each equal to ``ehss.cosim.master`` in Jacobi order to 1e-9 rad (the ecos CLI to the 6
decimals its CSV holds); every loop under ecos's proxyfmu (each FMU in a process of its own) as in
process. The SSPs are the ones ``ehss build`` makes, from FMUs built from this tree."""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from ehss.components.build import FMUS
from ehss.components.packages import build_packages
from ehss.cosim import hosts

STOP = 2.0
SCENARIOS = ("slow", "fast")
TOL = 1e-9  # rad


@pytest.fixture(scope="module")
def ssps(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """arc_slow.ssp and arc_fast.ssp (with every other package ehss build makes)."""
    out = tmp_path_factory.mktemp("ssp")
    built = {p.stem: p for p in build_packages(fmu_dir, out).built}
    return {s: built[f"arc_{s}"] for s in SCENARIOS}


@pytest.fixture(scope="module")
def slow_ssps(ssps: dict[str, Path]) -> dict[str, Path]:
    """Every controller's slow loop, by controller (the packages beside arc_slow.ssp)."""
    return {p.stem.removesuffix("_slow"): p for p in ssps["slow"].parent.glob("*_slow.ssp")}


@pytest.fixture(scope="module")
def master_runs(ssps: dict[str, Path]) -> dict[str, hosts.HostRun]:
    return {s: hosts.run_master(ssps[s], STOP, order="jacobi") for s in SCENARIOS}


def _run_or_skip(host: str, ssp: Path, scenario: str, stop: float = STOP) -> hosts.HostRun:
    """Skip only where the host's package cannot be installed (no wheel for this platform)."""
    try:
        return hosts.run_host(host, ssp, stop, scenario)
    except hosts.HostUnavailable as err:
        if "ships Linux x86_64" in str(err):
            pytest.skip(str(err))
        raise


def _check_rows(run: hosts.HostRun, ref: hosts.HostRun) -> None:
    n = round(STOP / hosts.STEP)
    assert len(run.time) == len(ref.time) == n
    assert np.array_equal(run.time, ref.time)
    assert np.max(np.abs(ref["plant.theta"])) > 0.1  # the loop tracked: not a row of zeros


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("host", ["libcosim", "ecospy"])
def test_in_process_host_gives_the_jacobi_masters_theta_to_1e_9(
    host: str, scenario: str, ssps: dict[str, Path], master_runs: dict[str, hosts.HostRun]
) -> None:
    ref = master_runs[scenario]
    run = _run_or_skip(host, ssps[scenario], scenario)
    _check_rows(run, ref)
    assert hosts.max_theta_difference(run, ref) <= TOL
    # the controller's columns align too (taken one sample later than the plant's)
    for name in ("ctrl.e1", "ctrl.u"):
        assert np.max(np.abs(run[name] - ref[name])) <= TOL, name


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_ecos_cli_gives_the_jacobi_masters_theta_to_its_csv_precision(
    scenario: str, ssps: dict[str, Path], master_runs: dict[str, hosts.HostRun]
) -> None:
    ref = master_runs[scenario]
    run = _run_or_skip("ecos", ssps[scenario], scenario)  # checks its CSV exists and holds N+1
    _check_rows(run, ref)
    assert hosts.max_theta_difference(run, ref) <= hosts.ECOS_CSV_RESOLUTION + TOL
    # stronger: every value is our master's printed as ecos prints it ("%f"), digit for digit
    for name in hosts.RECORD:
        printed = np.array([float(f"{x:.6f}") for x in ref[name]])
        assert np.array_equal(run[name], printed), name


def test_ecos_makes_every_step_of_a_run_whose_last_step_its_time_sum_would_drop(
    ssps: dict[str, Path],
) -> None:
    """To stopTime 0.05 s ecos's accumulated time makes 49 steps of 1 ms; run_ecos asks for
    (n + 1/2) h and gets the 50 that our master makes."""
    run = _run_or_skip("ecos", ssps["slow"], "slow", stop=0.05)
    assert len(run.time) == 50


@pytest.mark.parametrize("host", ["ecos", "ecospy"])
def test_an_ecos_run_leaves_no_ssp_extraction_behind(
    host: str, ssps: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """ecos leaves $TMPDIR/ecos_ssp_<uuid> after every run; ours are made in a folder of their
    own and removed with it."""
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)  # tempfile reads TMPDIR again
    _run_or_skip(host, ssps["slow"], "slow", stop=0.02)
    assert not list(tmp_path.glob(f"{hosts.ECOS_TEMPORARIES}*"))
    assert os.environ["TMPDIR"] == str(tmp_path)


def test_ecos_without_the_libpython_preload_does_nothing_and_says_so(
    ssps: dict[str, Path], tmp_path: Path
) -> None:
    """The known trap: without LD_PRELOAD ecos exits 0 having stepped nothing, so a run is
    judged by its CSV, never by the exit status."""
    try:
        cmd = hosts.ecos_command(ssps["slow"], 0.05, hosts.STEP, "slow")
        env = hosts.ecos_environment()
    except hosts.HostUnavailable as err:
        pytest.skip(str(err))
    env.pop("LD_PRELOAD")
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    rows = sum(1 for p in tmp_path.glob("*.csv") for _ in p.open()) if proc.returncode == 0 else 0
    assert rows < round(0.05 / hosts.STEP) + 2  # no complete run (typically no CSV at all)


def test_ehss_hosts_writes_the_side_by_side_table(
    ssps: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from ehss.cli import main

    folder = str(ssps["slow"].parent)
    args = ["hosts", "--stop", "0.05", "--fmus", folder, "--out", str(tmp_path)]
    assert main([*args, "--loops", "arc_slow", "arc_fast"]) == 0  # every host agrees
    table = (tmp_path / "hosts.md").read_text()
    assert capsys.readouterr().out.startswith(table)
    rows = [line for line in table.splitlines() if line.startswith("| arc_")]
    assert len(rows) == 2 * 6  # two loops, six runs each
    jacobi = [float(row.split("|")[3]) for row in rows if "Gauss" not in row]
    assert len(jacobi) == 10 and max(jacobi) <= hosts.ECOS_CSV_RESOLUTION + TOL
    gs_ratio = [float(row.split("|")[6]) for row in rows if "Gauss" in row]
    assert gs_ratio == [1.0, 1.0]  # M_e / GS
    assert main([*args, "--loops", "nope"]) == 1


def test_ehss_hosts_sets_a_parameter_in_every_package(fmu_dir: Path, tmp_path: Path) -> None:
    """The packages are made again from the FMUs beside them, with the value bound."""
    from ehss.cli import main

    build_packages(fmu_dir)
    args = ["hosts", "--stop", "0.05", "--fmus", str(fmu_dir), "--out", str(tmp_path)]
    hosts_ = ["--hosts", "master", "master-gs", "--loops", "pid_slow"]
    assert main([*args, *hosts_]) == 0
    nominal = (tmp_path / "hosts.md").read_text()
    assert main([*args, *hosts_, "--set", "plant.c_f=100"]) == 0
    smooth = (tmp_path / "hosts.md").read_text()
    assert "--set plant.c_f=100" in smooth
    metrics = [text.split("| pid_slow |")[1].splitlines()[0] for text in (nominal, smooth)]
    assert metrics[0] != metrics[1]  # another plant


@pytest.mark.parametrize("host", ["libcosim", "ecospy"])
def test_a_jacobi_host_wires_the_readback_and_keeps_the_gauss_seidel_figures(
    host: str, ssps: dict[str, Path]
) -> None:
    """The hosts link plant.u_applied -> ctrl.u_applied from the SSP: the ESO-BC, whose
    uncompensated Jacobi loop chatters 2-4 times more, keeps its Gauss-Seidel figures there
    (over these 2 s: M_e 1.04 times, chattering 1.4 times)."""
    from ehss.studies.metrics import tracking_metrics

    ssp = ssps["slow"].parent / "eso_bc_slow.ssp"
    run = _run_or_skip(host, ssp, "slow")
    gs = hosts.run_master(ssp, STOP, order="gs")
    jacobi, reference = (tracking_metrics(r["ctrl.e1"], r["ctrl.u"]) for r in (run, gs))
    assert jacobi["max_deg"] < 1.1 * reference["max_deg"]
    assert jacobi["chattering_v"] < 1.8 * reference["chattering_v"]


def test_every_fmu_keeps_its_reals_within_one_proxyfmu_batch(fmu_dir: Path) -> None:
    """ecos's proxyfmu client (0.7.2) reads a component's Reals in one reply of 8 N + 19 bytes
    into a 512-byte buffer: past 61 Reals the reply is cut off and every later value is read
    from the wrong reply, with no error from ecos. A new variable that crosses it breaks every
    proxied host silently, so it fails here."""
    counts = {}
    for fmu in sorted(fmu_dir.glob("*.fmu")):
        variables = read_model_description(str(fmu)).modelVariables
        counts[fmu.stem] = sum(v.type == "Real" for v in variables)
    assert len(counts) == len(FMUS)
    over = {name: n for name, n in counts.items() if n > hosts.PROXYFMU_MAX_REALS}
    assert not over, (
        f"{over}: more Real variables than ecos's proxyfmu reads in one batch "
        f"({hosts.PROXYFMU_MAX_REALS}: a 512-byte reply buffer, 8 N + 19 bytes per reply)"
    )


@pytest.mark.parametrize("loop", ["arc", "rbf_smc", "eso_bc", "pid"])
def test_every_loop_runs_under_proxyfmu_as_in_process(loop: str, slow_ssps: dict[str, Path]):
    """Each FMU in a proxy process of its own (ecos's proxyfmu) gives the in-process ecos run,
    every Real of every component to the 6 decimals of ecos's CSV (slow, 1 s)."""
    ssp = slow_ssps[loop]
    try:
        local = hosts.run_ecos(ssp, 1.0, "slow", record=None)
        proxied = hosts.run_ecos(ssp, 1.0, "slow", proxied=True, record=None)
    except hosts.HostUnavailable as err:
        if "ships Linux x86_64" in str(err):
            pytest.skip(str(err))
        raise
    assert proxied.columns.keys() == local.columns.keys()
    assert len(local.columns) > 20  # every Real, not a few
    assert np.max(np.abs(local["plant.theta"])) > 0.1  # the loop tracked
    for name, values in local.columns.items():
        assert np.array_equal(proxied[name], values), name
