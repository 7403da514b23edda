"""Robustness sweeps (ehss.studies.sweep): seeded draws, reproducible samples, the local pool and a
Dask cluster giving the same rows, resume after an interruption, failures recorded, bad specs
rejected with one line. Tiny specs: two fast loops, a few samples, 0.3 s horizons."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from ehss.cli import main
from ehss.components.packages import build_packages, load_table
from ehss.cosim.master import simulate_ssp
from ehss.studies.metrics import tracking_metrics
from ehss.studies.sweep import SweepError, read_spec, read_table, run_sweep, sorted_rows
from ehss.studies.sweep_report import summarize, write_report
from ehss.studies.sweep_spec import SweepSpecError, check_support, draw, noise_seed, parse_spec
from fmu_support.params import defaults
from plant_fmu.parameters import PLANT_PARAMETERS

TINY = """\
name = "tiny"
loops = ["pid", "eso_bc"]
scenarios = ["slow"]
samples = 3
seed = 11
stop = 0.3

[parameters]
beta_e = { distribution = "uniform", relative = 0.3 }
B = { distribution = "normal", relative = 0.1 }
d1_amplitude = { distribution = "uniform", low = 1000.0, high = 2000.0 }

[noise]
theta = 1e-5
p_L = 1e4
"""
TABLE = load_table()
NOMINAL = defaults(PLANT_PARAMETERS)


def _spec(tmp_path: Path, text: str = TINY, name: str = "tiny.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _parse(doc: dict[str, Any]) -> Any:
    return parse_spec(doc, TABLE["controllers"], TABLE["scenarios"])


def _comparable(rows: list[dict[str, Any]], spec: Any) -> list[dict[str, Any]]:
    """Rows in plan order without the wall and CPU times (the columns that are not results)."""
    return [
        {k: v for k, v in r.items() if k not in ("wall_s", "cpu_s")}
        for r in sorted_rows(rows, spec)
    ]


@pytest.fixture(scope="session")
def packages(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The project's SSP packages, built from this source tree."""
    dest = tmp_path_factory.mktemp("packages")
    report = build_packages(fmu_dir, dest)
    assert not report.skipped
    return dest


@pytest.fixture(scope="session")
def reference(packages: Path, tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, Any]]:
    """The tiny sweep run once in this process (workers=1): what every other engine must give."""
    folder = tmp_path_factory.mktemp("spec")
    spec = read_spec(_spec(folder))
    out = run_sweep(spec, folder / "out", packages, workers=1, progress=False)
    assert out.ran == 6 and not out.interrupted
    return _comparable(read_table(out.table), spec)


# -- seeding ----------------------------------------------------------------------------------


def test_draws_are_a_function_of_seed_and_sample_index(tmp_path: Path) -> None:
    spec = read_spec(_spec(tmp_path))
    first = [draw(spec, i, NOMINAL) for i in range(50)]
    assert first == [draw(spec, i, NOMINAL) for i in range(50)]
    assert len({d["beta_e"] for d in first}) == 50
    for d in first:
        assert 0.7 * 7e8 <= d["beta_e"] <= 1.3 * 7e8
        assert 1000.0 <= d["d1_amplitude"] <= 2000.0
        assert d["theta_noise"] == 1e-5 and d["p_L_noise"] == 1e4
        assert 0 <= d["noise_seed"] < 2**31
    assert len({d["noise_seed"] for d in first}) == 50
    other = read_spec(_spec(tmp_path, TINY.replace("seed = 11", "seed = 12"), "other.toml"))
    assert draw(other, 0, NOMINAL)["beta_e"] != first[0]["beta_e"]


def test_adding_a_parameter_leaves_the_other_draws_alone(tmp_path: Path) -> None:
    spec = read_spec(_spec(tmp_path))
    more = TINY.replace("[noise]", 'V_t = { distribution = "uniform", relative = 0.2 }\n\n[noise]')
    wider = read_spec(_spec(tmp_path, more, "more.toml"))
    for i in range(5):
        a, b = draw(spec, i, NOMINAL), draw(wider, i, NOMINAL)
        assert {k: b[k] for k in a} == a
        assert b["V_t"] != NOMINAL["V_t"]
    assert noise_seed(11, 3) == draw(spec, 3, NOMINAL)["noise_seed"]


def test_normal_draws_outside_the_domain_are_drawn_again() -> None:
    doc = {"loops": ["pid"], "scenarios": ["slow"], "samples": 1, "seed": 1}
    spec = _parse({**doc, "parameters": {"B": {"distribution": "normal", "relative": 2.0}}})
    values = [draw(spec, i, NOMINAL)["B"] for i in range(200)]
    assert min(values) > 0.0  # B > 0; sigma = 2 B_nominal would give ~30 % negatives


# -- runs -------------------------------------------------------------------------------------


def test_same_spec_same_rows_and_a_row_reruns_alone(
    packages: Path, reference: list[dict[str, Any]], tmp_path: Path
) -> None:
    spec = read_spec(_spec(tmp_path))
    again = run_sweep(spec, tmp_path / "again", packages, workers=1, progress=False)
    assert _comparable(read_table(again.table), spec) == reference
    assert all(r["status"] == "ok" and r["time_reached"] == pytest.approx(0.3) for r in reference)
    # one sample, by hand, from the parameters of its row: the same metrics, bit for bit
    row = reference[3]
    values = {name: row[name] for name in spec.columns}
    result = simulate_ssp(
        packages / f"{row['loop']}_{row['scenario']}.ssp",
        parameter_set=row["scenario"],
        overrides={"plant": values},
        stop=0.3,
        record=["plant.theta_true", "ctrl.theta_ref", "ctrl.u"],
        quiet=True,
    )
    e1 = result["plant.theta_true"] - result["ctrl.theta_ref"]
    metrics = tracking_metrics(e1, result["ctrl.u"])
    assert (metrics["max_deg"], metrics["mean_deg"]) == (row["M_e_deg"], row["mu_e_deg"])


def test_local_pool_equals_in_process(
    packages: Path, reference: list[dict[str, Any]], tmp_path: Path
) -> None:
    spec = read_spec(_spec(tmp_path))
    out = run_sweep(spec, tmp_path / "pool", packages, workers=2, progress=False)
    assert out.engine == "local, 2 processes"
    assert _comparable(read_table(out.table), spec) == reference


def test_dask_cluster_equals_local_pool(
    packages: Path, reference: list[dict[str, Any]], tmp_path: Path
) -> None:
    distributed = pytest.importorskip("dask.distributed", reason="the sweep extra is needed")
    spec = read_spec(_spec(tmp_path))
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        out = run_sweep(
            spec, tmp_path / "dask", packages, scheduler=cluster.scheduler_address, progress=False
        )
    assert out.engine.startswith("dask tcp://127.0.0.1:")
    assert _comparable(read_table(out.table), spec) == reference


def test_unreachable_scheduler_is_one_line(
    packages: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("ehss.studies.sweep.CONNECT_TIMEOUT", "1s")
    spec = read_spec(_spec(tmp_path))
    with pytest.raises(SweepError, match="cannot reach the Dask scheduler"):
        run_sweep(spec, tmp_path / "x", packages, scheduler="tcp://127.0.0.1:1", progress=False)


def test_interrupted_sweep_keeps_its_rows_and_a_rerun_does_the_rest(
    packages: Path, reference: list[dict[str, Any]], tmp_path: Path
) -> None:
    spec = read_spec(_spec(tmp_path))
    out = tmp_path / "out"
    seen: list[dict[str, Any]] = []

    def interrupt_after_two(row: dict[str, Any]) -> None:
        seen.append(row)
        if len(seen) == 2:
            raise KeyboardInterrupt

    first = run_sweep(spec, out, packages, workers=2, progress=False, on_row=interrupt_after_two)
    assert first.interrupted and first.ran == 2
    assert len(read_table(first.table)) == 2
    # a row cut short mid-write (the process killed) is dropped and redone
    with open(first.table, "a") as f:
        f.write("pid,slow,2,11,7.1e8,")
    second = run_sweep(spec, out, packages, workers=2, progress=False)
    assert (second.done_before, second.ran, second.interrupted) == (2, 4, False)
    assert _comparable(read_table(second.table), spec) == reference
    third = run_sweep(spec, out, packages, workers=2, progress=False)
    assert third.ran == 0 and len(read_table(third.table)) == 6


def test_rerun_of_another_spec_into_the_same_folder_is_refused(
    packages: Path, tmp_path: Path
) -> None:
    spec = read_spec(_spec(tmp_path, TINY.replace("samples = 3", "samples = 1")))
    run_sweep(spec, tmp_path / "out", packages, workers=1, progress=False)
    other = read_spec(_spec(tmp_path, TINY.replace("samples = 3", "samples = 2"), "b.toml"))
    with pytest.raises(SweepError, match="another spec.*--restart"):
        run_sweep(other, tmp_path / "out", packages, workers=1, progress=False)
    done = run_sweep(other, tmp_path / "out", packages, workers=1, progress=False, restart=True)
    assert done.ran == 4


def test_failed_and_diverged_samples_are_rows_not_crashes(packages: Path, tmp_path: Path) -> None:
    # p_L0 above P_s: the plant refuses to initialize (an FMU error) -> failed
    failing = TINY.replace("[noise]", 'p_L0 = { distribution = "constant", value = 2e7 }\n[noise]')
    failing = failing.replace("samples = 3", "samples = 1")
    spec = read_spec(_spec(tmp_path, failing))
    out = run_sweep(spec, tmp_path / "failed", packages, workers=1, progress=False)
    rows = read_table(out.table)
    assert [r["status"] for r in rows] == ["failed", "failed"]
    assert all(r["diverged"] and "p_L0" in r["error"] and math.isnan(r["M_e_deg"]) for r in rows)
    # a 1e-9 deg threshold: every completed sample counts as diverged
    strict = TINY.replace("stop = 0.3", "stop = 0.3\ndiverged_deg = 1e-9")
    spec = read_spec(_spec(tmp_path, strict, "strict.toml"))
    out = run_sweep(spec, tmp_path / "strict", packages, workers=1, progress=False)
    rows = read_table(out.table)
    assert {r["status"] for r in rows} == {"diverged"} and all(r["M_e_deg"] > 0 for r in rows)
    summary = summarize(sorted_rows(rows, spec), spec)
    assert [s["failure_rate"] for s in summary] == [1.0, 1.0]


def test_report_and_cli(packages: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    spec_path = _spec(tmp_path)
    out = tmp_path / "cli"
    argv = ["sweep", str(spec_path), "--out", str(out), "--fmus", str(packages), "--quiet"]
    assert main([*argv, "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "| PID | slow | 3 | 0 | 0.0 % |" in printed and "| ESO-BC | slow | 3 |" in printed
    for name in ("samples.csv", "summary.csv", "max_error.png", "report.md", "spec.json"):
        assert (out / name).is_file()
    assert (out / "max_error.png").read_bytes()[:4] == b"\x89PNG"
    report = (out / "report.md").read_text()
    assert "## Worst sample of each" in report and "beta_e" in report
    assert main([*argv, "--report-only"]) == 0
    paths = write_report(read_spec(spec_path), out)
    assert [p.name for p in paths] == ["summary.csv", "max_error.png", "report.md"]


def test_yaml_spec_reads_like_toml(tmp_path: Path) -> None:
    yaml_text = """\
name: tiny
loops: [pid, eso_bc]
scenarios: [slow]
samples: 3
seed: 11
stop: 0.3
parameters:
  beta_e: {distribution: uniform, relative: 0.3}
  B: {distribution: normal, relative: 0.1}
  d1_amplitude: {distribution: uniform, low: 1000.0, high: 2000.0}
noise: {theta: 1.0e-5, p_L: 1.0e+4}  # PyYAML: 1.0e4 would be text
"""
    pytest.importorskip("yaml")
    assert read_spec(_spec(tmp_path, yaml_text, "tiny.yaml")) == read_spec(_spec(tmp_path))


def test_the_default_study_spec_reads(tmp_path: Path) -> None:
    spec = read_spec(Path(__file__).parent.parent / "ssp" / "sweeps" / "robustness.toml")
    assert spec.samples == 200 and len(spec.loops) * len(spec.scenarios) == 8
    assert {d.name for d in spec.parameters} == {
        "beta_e",
        "B",
        "V_t",
        "k_t",
        "d1_amplitude",
        "d2_amplitude",
    }
    assert all(d.kind == "uniform" and d.relative == 0.2 for d in spec.parameters)


# -- bad specs ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            ("[noise]", 'bogus = { distribution = "uniform", relative = 0.1 }\n[noise]'),
            "parameters.bogus: not a plant parameter",
        ),
        (
            ('distribution = "normal"', 'distribution = "gamma"'),
            "parameters.B: distribution 'gamma' is not one of uniform, normal, constant",
        ),
        (
            ("relative = 0.1 }", "relative = 0.1, high = 3.0 }"),
            "parameters.B: a normal distribution takes relative or sigma or mean+sigma",
        ),
        (("relative = 0.3", "relative = -0.3"), "parameters.beta_e: relative = -0.3 must be > 0"),
        (("low = 1000.0, high = 2000.0", "low = 3000.0, high = 2000.0"), "must be below high"),
        (
            ("[noise]", 'noise_seed = { distribution = "constant", value = 3 }\n[noise]'),
            "parameters.noise_seed: set by the sweep itself",
        ),
        (('"eso_bc"', '"lqr"'), "loops: unknown 'lqr'"),
        (("samples = 3", "samples = 0"), "samples = 0 must be a whole number >= 1"),
        (("seed = 11", "seeds = 11"), "unknown key 'seeds'"),
        (("theta = 1e-5", "theta = -1e-5"), "noise.theta = -1e-05 must be >= 0"),
        (("stop = 0.3", "stop = 0.3\norder = 'random'"), "order 'random' is not one of gs, jacobi"),
        (("[parameters]", "[parameters\n"), "not valid TOML"),
    ],
)
def test_bad_spec_is_rejected_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture, change: tuple[str, str], message: str
) -> None:
    old, new = change
    assert old in TINY
    path = _spec(tmp_path, TINY.replace(old, new, 1))
    with pytest.raises(SweepSpecError, match="^tiny.toml: ") as err:
        read_spec(path)
    assert message in str(err.value) and "\n" not in str(err.value)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 1
    line = capsys.readouterr().err
    assert line.startswith("ehss sweep: tiny.toml: ") and line.count("\n") == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("dist", "message"),
    [
        ({"distribution": "uniform", "relative": 1.5}, "uniform [-45, 225] leaves the domain (0"),
        ({"distribution": "constant", "value": -1.0}, "constant -1 leaves the domain"),
        ({"distribution": "normal", "mean": -5.0, "sigma": 1.0}, "mean -5 leaves the domain"),
    ],
)
def test_distribution_outside_the_domain_is_rejected(dist: dict[str, Any], message: str) -> None:
    doc = {"loops": ["pid"], "scenarios": ["slow"], "samples": 1, "seed": 1}
    spec = _parse({**doc, "parameters": {"B": dist}})
    with pytest.raises(SweepSpecError, match="^parameters.B \\(pid_slow\\): ") as err:
        check_support(spec, NOMINAL, "pid_slow")
    assert message in str(err.value)


def test_relative_spread_of_a_zero_nominal_is_rejected() -> None:
    doc = {"loops": ["pid"], "scenarios": ["slow"], "samples": 1, "seed": 1}
    spec = _parse({**doc, "parameters": {"c_1": {"distribution": "uniform", "relative": 0.2}}})
    with pytest.raises(SweepSpecError, match="relative spread of a zero nominal"):
        check_support(spec, NOMINAL, "pid_slow")


def test_missing_package_says_build_first(tmp_path: Path) -> None:
    spec = read_spec(_spec(tmp_path))
    with pytest.raises(SweepError, match=r"no package .*pid_slow.ssp: run `ehss build` first"):
        run_sweep(spec, tmp_path / "out", tmp_path / "nothing", workers=1, progress=False)
