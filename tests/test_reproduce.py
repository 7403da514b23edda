"""The reproduction (ehss.studies.reproduce, ehss.studies.report): the SSP loops in our master
equal the core-level closed loop bit for bit; the summary files have their documented format; the
check list and the documents are written; bad arguments are one readable line; and the full 20 s
reproduction (marked ``slow``: deselect locally with ``-m "not slow"``; CI runs it)."""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import pytest

from controller_fmu.arc import ArcController, RbfSmcController
from controller_fmu.delay import OneStepAhead
from controller_fmu.eso_bc import EsoBcController
from controller_fmu.pid import PidController
from controller_fmu.readback import ReadbackLoop
from controller_fmu.slaves import (
    ArcControllerSlave,
    EsoBcControllerSlave,
    PidControllerSlave,
    RbfSmcControllerSlave,
)
from ehss.cli import main
from ehss.components.monolithic import run_closed_loop
from ehss.components.packages import build_packages
from ehss.cosim.ssp import open_ssp
from ehss.studies.metrics import tracking_metrics
from ehss.studies.reproduce import (
    CONTROLLERS,
    METRICS,
    PLANTS,
    SCENARIOS,
    SUMMARY_FILES,
    Task,
    reproduce,
    run_task,
)
from plant_fmu.model import EhssPlant

CORES = {
    "arc": ArcController,
    "rbf_smc": RbfSmcController,
    "eso_bc": EsoBcController,
    "pid": PidController,
}
SHORT = 2.0
# the FMUs' delay_predictor defaults
PREDICTORS = {
    name: OneStepAhead.PREDICTORS[slave.DELAY_PREDICTOR - 1]
    for name, slave in (
        ("arc", ArcControllerSlave),
        ("rbf_smc", RbfSmcControllerSlave),
        ("eso_bc", EsoBcControllerSlave),
        ("pid", PidControllerSlave),
    )
}


@pytest.fixture(scope="module")
def packages(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every FMU and every <controller>_<scenario>.ssp of this source tree, in one folder."""
    folder = tmp_path_factory.mktemp("packages")
    build_packages(fmu_dir, folder)
    return folder


def _parameter_set(package: Path, scenario: str, component: str) -> dict[str, float]:
    with open_ssp(package) as system:
        return {p.name: p.value for p in system.component(component).parameter_sets[scenario]}


def _core_metrics(packages: Path, task: Task) -> dict[str, float]:
    """The same loop as ``task`` with the cores called directly (ehss.components.monolithic),
    measured on the samples at whole milliseconds as the reproduction measures it."""
    package = packages / task.package
    plant = _parameter_set(package, task.scenario, "plant") | {"c_f": task.c_f}
    ctrl = _parameter_set(package, task.scenario, "ctrl")
    predictor = PREDICTORS[task.controller]
    loop = ReadbackLoop(CORES[task.controller](**ctrl), predictor)  # what the FMU runs
    run = run_closed_loop(EhssPlant(**plant), loop, task.stop, task.step, task.order, readback=True)
    stride = round(1e-3 / task.step)
    return tracking_metrics(run["e1"][::stride], run["u"][::stride])


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_a_short_reproduction_equals_the_core_loop_bit_for_bit(
    packages: Path, controller: str, scenario: str
) -> None:
    task = Task(controller, scenario, "true", "gs", 1e-3, SHORT)
    outcome = run_task(packages, task)
    assert outcome.complete and outcome.finite, outcome.error
    assert outcome.metrics == _core_metrics(packages, task)  # exact float equality


@pytest.mark.parametrize("order", ["gs", "jacobi"])
def test_the_smoothed_plant_and_jacobi_order_equal_the_core_loop_too(
    packages: Path, order: str
) -> None:
    task = Task("pid", "slow", "smooth", order, 1e-3, SHORT)
    assert run_task(packages, task).metrics == _core_metrics(packages, task)


def test_a_finer_step_is_measured_on_the_1_ms_grid(packages: Path) -> None:
    task = Task("pid", "fast", "true", "gs", 5e-4, 0.5)
    assert run_task(packages, task).metrics == _core_metrics(packages, task)


def _check_summary(doc: dict) -> None:
    assert list(doc) == list(SCENARIOS)
    for scenario in SCENARIOS:
        assert list(doc[scenario]) == list(CONTROLLERS)
        for controller in CONTROLLERS:
            figures = doc[scenario][controller]
            assert list(figures) == list(METRICS)
            assert all(isinstance(v, float) and math.isfinite(v) for v in figures.values())


def test_the_summaries_tables_figures_and_report_are_written(
    packages: Path, tmp_path: Path
) -> None:
    out, docs = tmp_path / "results", tmp_path / "docs"
    report = reproduce(
        out, packages, jobs=2, stop=0.2, sampling=True, sampling_stop=0.1, docs=docs, quiet=True
    )
    for name in SUMMARY_FILES.values():
        _check_summary(json.loads((out / name).read_text()))
    runs = json.loads((out / "runs.json").read_text())["runs"]
    assert len(runs) == 32 and all(r["complete"] and r["finite"] for r in runs)
    pid = next(
        r
        for r in runs
        if (r["controller"], r["scenario"], r["plant"], r["order"]) == ("pid", "slow", "true", "gs")
    )
    assert json.loads((out / "summary.json").read_text())["slow"]["pid"] == pid["metrics"]
    tables = (out / "tables.md").read_text()
    assert "### Table 3" in tables and "### Table 4" in tables and "Jacobi" in tables
    assert "| 0.4684 |" in tables and "n/a" in tables  # the paper's known figures, and the rest
    assert report["checks"][0].met  # every run finite
    assert all(("**met**" in c.line()) == c.met for c in report["checks"])
    pngs = sorted(p.relative_to(out / "figures").as_posix() for p in out.rglob("*.png"))
    assert len(pngs) == 14 and "fig6_weights_slow.png" in pngs
    assert "smooth_friction/fig9_errors_fast.png" in pngs
    sampling = json.loads((out / "sampling.json").read_text())["runs"]
    assert sorted({r["step"] for r in sampling}) == [1e-4, 5e-4, 1e-3] and len(sampling) == 48
    assert "cost of 1 kHz" in (out / "sampling.md").read_text()
    text = (docs / "results.md").read_text()
    for section in (
        "Which plant variant",
        "Deviations from the printed paper",
        "Sampling study",
        "Acceptance check list",
        "Wall time",
        "figures/fig3_tracking_slow.png",
    ):
        assert section in text
    assert (docs / "figures" / "smooth_friction" / "fig5_disturbances_slow.png").is_file()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--jobs", "0"], "--jobs 0: must be at least 1"),
        (["--stop", "-1"], "--stop -1.0: must be a positive number"),
        (["--stop", "0.00005"], "must be a multiple of 1e-4 s"),
        (["--fmus", "/nonexistent"], "missing arc_slow.ssp"),
    ],
)
def test_bad_arguments_are_one_readable_line(
    packages: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    argv: list[str],
    message: str,
) -> None:
    fmus = [] if "--fmus" in argv else ["--fmus", str(packages)]
    assert main(["reproduce", "--out", str(tmp_path), *fmus, *argv]) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


@pytest.mark.slow
def test_full_reproduction(packages: Path, tmp_path: Path) -> None:
    """The whole job at 20 s on every core, as scripts/reproduce runs it: every run completes
    finite within the valve limit, and the files are there (the paper's figures are reported,
    not asserted: the check list says which are met)."""
    started = time.perf_counter()
    report = reproduce(tmp_path, packages, jobs=os.cpu_count() or 1, quiet=True)
    wall = time.perf_counter() - started
    print(f"full reproduction: {wall:.0f} s on {os.cpu_count()} cores")
    for name in SUMMARY_FILES.values():
        _check_summary(json.loads((tmp_path / name).read_text()))
    runs = json.loads((tmp_path / "runs.json").read_text())["runs"]
    assert len(runs) == 32
    assert all(r["complete"] and r["finite"] and r["time_reached"] >= 20.0 - 1e-9 for r in runs)
    finite = next(c for c in report["checks"] if c.criterion.startswith("every run finite"))
    valve = next(c for c in report["checks"] if c.criterion.startswith("max |u|"))
    assert finite.met and valve.met, (finite.detail, valve.detail)
    assert len(list((tmp_path / "figures").rglob("*.png"))) == 2 * 7
    assert set(PLANTS) == {"true", "smooth"}
