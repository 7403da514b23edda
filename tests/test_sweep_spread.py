"""The numerical-noise ensemble (ssp/sweeps/sensitivity.toml, ehss.studies.sweep_spread): the spec
expands to every loop of the reproduction on its members; the spread of each metric, its flag
and its range formatting on tiny synthetic rows; the criteria judged at the worst end of a
range; a spread of other packages or another horizon is not applied; and a tiny ensemble runs
end to end into the reproduction's tables and docs."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from ehss.cli import main
from ehss.components.packages import build_packages, load_table
from ehss.studies.report import index_table, input_table, step_checks
from ehss.studies.reproduce import (
    CONTROLLERS,
    METRICS,
    ORDERS,
    PLANTS,
    SCENARIOS,
    main_tasks,
    reproduce,
)
from ehss.studies.sweep import read_spec, run_sweep
from ehss.studies.sweep_spec import draw, parse_spec
from ehss.studies.sweep_spread import (
    SPREAD_FLAG,
    SpreadError,
    applies,
    convergence,
    ends,
    markdown,
    range_text,
    ranges,
    relative_spread,
    spread_doc,
    spreads,
)
from fmu_support.params import defaults
from plant_fmu.parameters import PLANT_PARAMETERS

TABLE = load_table()
NOMINAL = defaults(PLANT_PARAMETERS)
SENSITIVITY = Path(__file__).resolve().parent.parent / "ssp" / "sweeps" / "sensitivity.toml"


def _spec(grid: list[dict[str, Any]], **extra: Any) -> Any:
    doc = {"loops": ["arc", "pid"], "scenarios": ["slow"], "grid": grid, **extra}
    return parse_spec(doc, TABLE["controllers"], TABLE["scenarios"])


TINY = [{"rel_tol": {"values": [1e-6, 1e-9]}, "c_f": {"values": [0.0, 100.0]}}]


def _row(loop: str, c_f: float, rel_tol: float, m_e: float, **metrics: Any) -> dict[str, Any]:
    row = {
        "loop": loop,
        "scenario": "slow",
        "order": "gs",
        "c_f": c_f,
        "rel_tol": rel_tol,
        "status": "ok",
        "M_e_deg": m_e,
        "mu_e_deg": 0.01,
        "sigma_e_deg": 0.005,
        "max_abs_u": 8.0,
        "chattering_v": 0.004,
    }
    return row | metrics


def _summaries(value: float = 0.1) -> dict[tuple[str, str], Any]:
    """Every loop of the reproduction with every metric ``value``, but the orderly M_e."""
    m_e = {"arc": 0.03, "eso_bc": 0.04, "rbf_smc": 0.3, "pid": 0.4684}
    return {
        (p, o): {
            s: {c: {k: (m_e[c] if k == "max_deg" else value) for k in METRICS} for c in CONTROLLERS}
            for s in SCENARIOS
        }
        for p in PLANTS
        for o in ORDERS
    }


# -- the spec ---------------------------------------------------------------------------------


def test_the_ensemble_expands_to_every_loop_of_the_reproduction_on_eight_members() -> None:
    spec = read_spec(SENSITIVITY)
    runs = spec.samples * len(spec.loops) * len(spec.scenarios) * len(spec.orders)
    assert spec.samples == 16 and runs == 256
    loops = {(t.controller, t.scenario, t.plant, t.order) for t in main_tasks()}
    plants = [draw(spec, i, NOMINAL) for i in range(spec.samples)]
    swept = {
        (c, s, p, o)
        for c in spec.loops
        for s in spec.scenarios
        for o in spec.orders
        for p, c_f in PLANTS.items()
        if any(v["c_f"] == c_f for v in plants)
    }
    assert swept == loops and spec.stop == 20.0 and spec.step == 1e-3
    for c_f in PLANTS.values():
        members = sorted((v["rel_tol"], v["theta0"]) for v in plants if v["c_f"] == c_f)
        tolerances = [(10.0**-k, 0.0) for k in range(6, 13)]
        assert members == sorted([*tolerances, (1e-6, 1e-12)])
    assert len({tuple(sorted(v.items())) for v in plants}) == 16  # no member twice


# -- the spread -------------------------------------------------------------------------------


def test_relative_spread_of_the_ends() -> None:
    assert relative_spread(0.04, 0.05) == pytest.approx(0.25)
    assert relative_spread(0.3, 0.3) == 0.0
    assert relative_spread(0.0, 0.1) == math.inf
    assert relative_spread(0.1, math.nan) == math.inf


def test_the_spread_of_each_metric_over_the_members_of_a_loop() -> None:
    spec = _spec(TINY)
    rows = [
        _row("arc", 0.0, 1e-6, 0.0396),
        _row("arc", 0.0, 1e-9, 0.0473, chattering_v=0.00401),
        _row("arc", 100.0, 1e-6, 0.049),
        _row("arc", 100.0, 1e-9, 0.049),
        _row("pid", 0.0, 1e-6, 0.595, status="diverged"),
        _row("pid", 0.0, 1e-9, 0.595),
        _row("pid", 50.0, 1e-9, 9.0),  # a c_f the reproduction does not run: left out
    ]
    found = spreads(rows, spec)
    assert set(found) == {
        ("true", "gs", "slow", "arc"),
        ("smooth", "gs", "slow", "arc"),
        ("true", "gs", "slow", "pid"),
    }
    arc = found[("true", "gs", "slow", "arc")]
    assert (arc["max_deg"]["low"], arc["max_deg"]["high"]) == (0.0396, 0.0473)
    assert arc["max_deg"]["relative"] == pytest.approx(0.0473 / 0.0396 - 1)
    assert (
        arc["max_deg"]["at_low"] == "rel_tol 1e-06" and arc["max_deg"]["at_high"] == "rel_tol 1e-09"
    )
    assert arc["max_deg"]["members"] == 2 and arc["max_deg"]["bad"] == []
    assert arc["chattering_v"]["relative"] == pytest.approx(0.0025)
    assert found[("smooth", "gs", "slow", "arc")]["max_deg"]["relative"] == 0.0
    assert found[("true", "gs", "slow", "pid")]["max_deg"]["bad"] == ["rel_tol 1e-06"]


def test_where_the_metrics_stop_moving_with_the_tolerance() -> None:
    spec = _spec(
        [
            {"rel_tol": {"values": [1e-6, 1e-8, 1e-10]}, "c_f": {"values": [0.0]}},
            {"theta0": {"values": [1e-12]}, "c_f": {"values": [0.0]}},
        ]
    )
    rows = [
        _row("arc", 0.0, 1e-6, 0.0396, theta0=0.0),
        _row("arc", 0.0, 1e-8, 0.0400, theta0=0.0, chattering_v=0.00404),
        _row("arc", 0.0, 1e-10, 0.0400, theta0=0.0),
        _row("arc", 0.0, 1e-6, 0.09, theta0=1e-12),  # the perturbed member: not a tolerance
        _row("pid", 0.0, 1e-6, 0.5, theta0=0.0, mu_e_deg=0.01005),
        _row("pid", 0.0, 1e-8, 0.5, theta0=0.0),
        _row("pid", 0.0, 1e-10, 0.5, theta0=0.0),
    ]
    found = convergence(rows, spec)
    assert [c["rel_tol"] for c in found] == [1e-6, 1e-8, 1e-10]
    assert [c["runs"] for c in found] == [2, 2, 2]
    assert found[0]["worst"]["max_deg"] == pytest.approx(0.01)
    assert found[0]["where"]["max_deg"] == "ARC slow c_f=0 Gauss-Seidel"
    assert found[0]["worst"]["mean_deg"] == pytest.approx(0.005)
    assert found[0]["where"]["mean_deg"] == "PID slow c_f=0 Gauss-Seidel"
    assert found[1]["worst"]["max_deg"] == 0.0 and found[1]["where"]["max_deg"] == "-"
    assert found[1]["worst"]["chattering_v"] == pytest.approx(0.01)
    assert found[2]["worst"] == dict.fromkeys(found[2]["worst"], 0.0)
    assert (
        convergence(rows, _spec([{"theta0": {"values": [0.0, 1e-12]}, "c_f": {"values": [0.0]}}]))
        == []
    )


def test_a_spread_needs_a_grid_over_c_f() -> None:
    spec = _spec([{"rel_tol": {"values": [1e-6, 1e-9]}}])
    with pytest.raises(SpreadError, match="a grid over c_f"):
        spreads([], spec)


def _doc(records: list[dict[str, Any]], **sweep: Any) -> dict[str, Any]:
    base = {"name": "t", "stop": 20.0, "step": 1e-3, "runs": 2, "total": 2, "members": 2}
    return {"sweep": base | {"packages": {"arc_slow": "abc"}} | sweep, "spreads": records}


def _record(c: str, metric: str, low: float, high: float, **key: str) -> dict[str, Any]:
    where = {"plant": "true", "order": "gs", "scenario": "slow"} | key
    return where | {
        "controller": c,
        "metric": metric,
        "low": low,
        "high": high,
        "relative": relative_spread(low, high),
        "members": 8,
        "at_low": "rel_tol 1e-06",
        "at_high": "rel_tol 1e-10",
        "bad": [],
    }


def test_ranges_take_the_own_run_in_and_leave_out_what_spreads_little() -> None:
    summaries = _summaries()
    doc = _doc(
        [
            _record("arc", "max_deg", 0.035, 0.04),  # own 0.03: range 0.03-0.04
            _record("arc", "mean_deg", 0.1, 0.1 * (1 + SPREAD_FLAG / 2)),  # within the flag
            _record("pid", "max_deg", 0.4684, 0.4684),
        ]
    )
    found = ranges(doc, summaries)
    assert found == {("true", "gs"): {"slow": {"arc": {"max_deg": (0.03, 0.04)}}}}
    low, high = ends(summaries, found)
    assert low[("true", "gs")]["slow"]["arc"]["max_deg"] == 0.03
    assert high[("true", "gs")]["slow"]["arc"]["max_deg"] == 0.04
    assert high[("true", "gs")]["fast"]["arc"]["max_deg"] == 0.03  # no range: its own value
    assert summaries[("true", "gs")]["slow"]["arc"]["max_deg"] == 0.03  # untouched


def test_range_formatting() -> None:
    assert range_text(0.03961, None) == "0.03961"
    assert range_text(0.03961, (0.03961, 0.05152)) == "0.03961-0.05152"
    assert range_text(0.5, (0.50001, 0.50002)) == "0.5"  # equal to 4 digits: one figure
    assert range_text(0.5, (math.nan, math.nan)).startswith("n/a")
    assert range_text(None, None) == "n/a"


def test_the_tables_give_the_range_and_its_ratios() -> None:
    summaries = _summaries()
    found = {("true", "gs"): {"slow": {"arc": {"max_deg": (0.0148, 0.0296)}}}}
    found[("true", "gs")]["slow"]["pid"] = {"chattering_v": (0.01, 0.03)}
    table = index_table(summaries, "slow", "gs", found)
    assert (
        "| ARC (proposed) | M_e [deg] | 0.0148 | 0.0148-0.0296 | 1.00-2.00 | 0.03 | 2.03 |" in table
    )
    assert "0.0148-0.0296" not in index_table(summaries, "slow", "jacobi", found)
    assert "| 0.01-0.03 |" in input_table(summaries, "slow", "gs", found)


def test_the_criteria_are_judged_at_the_worst_end() -> None:
    summaries = _summaries(value=0.001)
    plain = {c.criterion: c for c in step_checks(summaries)}
    found = {
        ("true", "gs"): {
            "slow": {
                "arc": {"max_deg": (0.03, 0.05)},  # over its 0.045 bound at the high end
                "eso_bc": {"max_deg": (0.04, 0.06)},  # overlaps the ARC's range
                "pid": {"mean_deg": (0.2169, 0.3)},  # 38 % over the paper at the high end
            }
        },
        ("smooth", "gs"): {"fast": {"rbf_smc": {"chattering_v": (0.001, 0.025)}}},
    }
    worst = {c.criterion: c for c in step_checks(summaries, "gs", found)}
    assert all(c.met for name, c in plain.items() if not name.startswith("PID"))
    arc = "ARC M_e <= 0.045 deg, slow, c_f = 0"
    assert (
        not worst[arc].met and "0.03-0.05 deg (1.11 x the bound; its high end)" in worst[arc].detail
    )
    order = "ordering ARC < ESO-BC < RBF-SMC < PID on M_e, slow, c_f = 0"
    assert plain[order].met and not worst[order].met
    assert "ARC 0.03-0.05 < ESO-BC 0.04-0.06" in worst[order].detail
    chat = next(c for name, c in worst.items() if name.startswith("chattering"))
    assert not chat.met and "rbf_smc fast c_f=100: 0.025 V" in chat.detail
    pid = next(c for name, c in worst.items() if name.startswith("PID"))
    assert "mu_e 0.2169-0.3 vs 0.2169 (+38%)" in pid.detail
    fast = "ARC M_e <= 0.08 deg, fast, c_f = 0"
    assert worst[fast].met and worst[fast].detail == plain[fast].detail  # no range: as before


def test_a_spread_of_other_packages_or_another_horizon_is_not_applied() -> None:
    meta = {"stop": 20.0, "step": 1e-3, "packages": {"arc_slow": "abc"}}
    assert applies(_doc([]), meta) is None
    assert "0-10.0 s" in applies(_doc([], stop=10.0), meta)
    assert "other builds of arc_slow" in applies(_doc([]), meta | {"packages": {"arc_slow": "x"}})
    assert "no ensemble" in applies(None, meta)
    text = markdown(_doc([_record("arc", "max_deg", 0.04, 0.05)]), "another horizon")
    assert "**not** applied to Tables 3-4: another horizon" in text
    assert "**0.04-0.05 (25 %)**" in text


def test_a_folder_without_a_sweep_is_one_readable_line(tmp_path: Path) -> None:
    with pytest.raises(SpreadError, match="no sweep there"):
        spread_doc(tmp_path / "none")
    (tmp_path / "empty").mkdir()
    with pytest.raises(SpreadError, match="no sweep there"):
        spread_doc(tmp_path / "empty")


# -- end to end -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def packages(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("packages")
    build_packages(fmu_dir, folder)
    return folder


def test_a_tiny_ensemble_reaches_the_reproductions_tables_and_docs(
    packages: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = _spec(TINY, loops=["arc"], stop=0.2, step=1e-3)
    sweep = tmp_path / "sweep"
    assert run_sweep(spec, sweep, packages, workers=1, progress=False).ran == 4
    doc = spread_doc(sweep)
    assert doc["sweep"]["runs"] == 4 and doc["sweep"]["members"] == 2
    assert {(r["plant"], r["controller"]) for r in doc["spreads"]} == {
        ("true", "arc"),
        ("smooth", "arc"),
    }
    out, docs = tmp_path / "results", tmp_path / "docs"
    reproduce(out, packages, jobs=2, stop=0.2, docs=docs, quiet=True, spread=sweep)
    kept = json.loads((out / "spread.json").read_text())
    ran = json.loads((out / "runs.json").read_text())["meta"]["packages"]
    assert kept["sweep"]["packages"].items() <= ran.items() and len(ran) == 8
    text = (docs / "results.md").read_text()
    section = text.split("## Sensitivity to numerical noise", 1)[1].split("\n## ", 1)[0]
    assert "| 0 | Gauss-Seidel | slow | ARC | 2 |" in section
    assert "**not** applied" not in section  # same packages, same horizon
    assert main(["reproduce", "--out", str(out), "--report-only", "--docs", str(docs)]) == 0
    assert (docs / "results.md").read_text() == text  # regenerated from the kept spread.json
    # a spread kept from another build of the packages is kept but not applied
    kept["sweep"]["packages"]["arc_slow"] = "0" * 64
    (out / "spread.json").write_text(json.dumps(kept))
    assert main(["reproduce", "--out", str(out), "--report-only", "--docs", str(docs)]) == 0
    section = (docs / "results.md").read_text().split("## Sensitivity to numerical noise", 1)[1]
    assert "**not** applied to Tables 3-4: the ensemble ran other builds of arc_slow" in section
    capsys.readouterr()
    assert main(["reproduce", "--out", str(out), "--report-only", "--spread", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "no sweep there" in err and err.count("\n") == 1
