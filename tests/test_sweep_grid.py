"""Grid studies of the sweep (ehss.studies.sweep_grid, ehss.studies.sweep_grid_report): levels and
products expand to the right plants, the plant-gain factor scales g2 of eq. (12) by the factor on
each path, bad grids are rejected with one line, the margins are read off the rows, and a tiny grid
sweep runs end to end into its report and a docs page."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from ehss.cli import main
from ehss.components.packages import build_packages, load_table
from ehss.studies.sweep import read_spec, read_table
from ehss.studies.sweep_grid import block_samples
from ehss.studies.sweep_grid_report import has_run, level_table, margin, margin_table
from ehss.studies.sweep_report import results_table, summarize
from ehss.studies.sweep_spec import SweepSpecError, check_support, draw, parse_spec
from fmu_support.params import defaults
from plant_fmu.model import EhssPlant
from plant_fmu.parameters import PLANT_PARAMETERS

TABLE = load_table()
NOMINAL = defaults(PLANT_PARAMETERS)
BASE = {"loops": ["pid"], "scenarios": ["slow"]}


def _parse(grid: list[dict[str, Any]], **extra: Any) -> Any:
    return parse_spec({**BASE, **extra, "grid": grid}, TABLE["controllers"], TABLE["scenarios"])


def _gain_block(through: str, factors: list[float]) -> dict[str, Any]:
    return {"label": through, "plant_gain": {"through": through, "factors": factors}}


# -- expansion --------------------------------------------------------------------------------


def test_levels_and_products_expand_to_one_plant_each() -> None:
    spec = _parse(
        [
            {"B": {"factors": [0.7, 1.0, 1.3]}},
            {"label": "product", "friction": {"factors": [0.7, 1.3]}, "c_f": {"values": [0, 50]}},
        ]
    )
    assert spec.samples == 3 + 4 and spec.columns == ("B", "tau_c0", "tau_s0", "c_f", "noise_seed")
    plants = [draw(spec, i, NOMINAL) for i in range(spec.samples)]
    assert [p["B"] for p in plants[:3]] == pytest.approx([63.0, 90.0, 117.0])
    product = sorted((p["B"], p["tau_c0"], p["tau_s0"], p["c_f"]) for p in plants[3:])
    expected = [
        (b, c, s, cf) for b, c, s in ((63.0, 24.5, 28.0), (117.0, 45.5, 52.0)) for cf in (0, 50)
    ]
    assert product == [pytest.approx(e, rel=1e-14) for e in expected]
    assert len({tuple(p.items()) for p in plants}) == spec.samples  # distinct plants
    assert [c for c, _ in block_samples(spec.grid)[1]] == [(0.7, 0), (0.7, 50), (1.3, 0), (1.3, 50)]


def test_a_plant_two_blocks_share_runs_once() -> None:
    spec = _parse([_gain_block("k_t", [0.5, 1.0, 2.0]), _gain_block("beta_e", [1.0, 2.0])])
    assert spec.samples == 4  # the nominal plant (factor 1) is one sample
    blocks = block_samples(spec.grid)
    assert blocks[0][1][1] == blocks[1][0][1] and spec.points[blocks[0][1][1]] == ()


@pytest.mark.parametrize(
    ("through", "k_t", "beta_e"),
    [("k_t", 1.0, 0.0), ("beta_e", 0.0, 1.0), ("both", 0.5, 0.5)],
)
@pytest.mark.parametrize("factor", [0.5, 0.7, 1.5, 2.5])
def test_the_gain_factor_scales_g2_of_eq_12_by_the_factor(
    through: str, k_t: float, beta_e: float, factor: float
) -> None:
    spec = _parse([_gain_block(through, [factor])])
    drawn = draw(spec, 0, NOMINAL)
    # the path's parameters only, each times factor ** exponent
    assert set(drawn) == {n for n, e in (("k_t", k_t), ("beta_e", beta_e)) if e} | {"noise_seed"}
    values = {name: drawn.get(name, NOMINAL[name]) for name in ("k_t", "beta_e")}
    assert values["k_t"] == pytest.approx(NOMINAL["k_t"] * factor**k_t, rel=1e-14)
    assert values["beta_e"] == pytest.approx(NOMINAL["beta_e"] * factor**beta_e, rel=1e-14)

    def pressure_rate(plant: EhssPlant, u: float, omega: float) -> float:
        return plant.derivative(0.0, omega, 0.0, u, 1)[2]  # t = 0: d2(t) = 0

    nominal, scaled = EhssPlant(), EhssPlant(k_t=values["k_t"], beta_e=values["beta_e"])
    # at rest, p_L = 0 (no leakage, no motion): p_L' = (4 beta_e / V_t) k_t sqrt(P_s) u, i.e. g2 u
    assert pressure_rate(scaled, 1.0, 0.0) / pressure_rate(nominal, 1.0, 0.0) == pytest.approx(
        factor, rel=1e-12
    )
    # the hydraulic stiffness of f2, -(4 beta_e / V_t) D_m omega: through beta_e's share only
    assert pressure_rate(scaled, 0.0, 1.0) / pressure_rate(nominal, 0.0, 1.0) == pytest.approx(
        factor**beta_e, rel=1e-12
    )


@pytest.mark.parametrize(
    ("grid", "message"),
    [
        ([{"bogus": {"factors": [1.0]}}], "grid[0].bogus: not a plant parameter nor a derived"),
        ([{"plant_gain": {"factors": [1.0]}}], "grid[0].plant_gain: takes factors+through"),
        ([_gain_block("V_t", [1.0])], "through 'V_t' is not one of k_t, beta_e, both"),
        ([{"B": {"factors": [0.0, 1.0]}}], "grid[0].B: factors: 0.0 must be > 0"),
        ([{"B": {"factors": [1.0, 1.0]}}], "grid[0].B: factors lists a level twice"),
        ([{"B": {"values": []}}], "grid[0].B: values must be a non-empty list"),
        ([{"friction": {"factors": [1.1]}, "B": {"factors": [2.0]}}], "two axes set B"),
        (
            [{"label": "a", "B": {"factors": [2.0]}}, {"label": "a", "k_t": {"factors": [2.0]}}],
            "same label",
        ),
        ([{"noise_seed": {"values": [1]}}], "an integer parameter cannot be swept"),
        ([], "expected one or more [[grid]] tables"),
    ],
)
def test_bad_grid_is_rejected_with_one_line(grid: list[dict[str, Any]], message: str) -> None:
    with pytest.raises(SweepSpecError, match="^spec: grid") as err:
        _parse(grid)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_grid_spec_takes_no_samples_nor_random_draws() -> None:
    block = [{"B": {"factors": [2.0]}}]
    with pytest.raises(SweepSpecError, match="samples: a grid runs each of its plants once"):
        _parse(block, samples=3)
    uniform = {"k_t": {"distribution": "uniform", "relative": 0.1}}
    with pytest.raises(SweepSpecError, match="parameters.k_t: a grid spec takes constants only"):
        _parse(block, parameters=uniform)
    with pytest.raises(SweepSpecError, match="parameters.B is also set by the grid"):
        _parse(block, parameters={"B": {"distribution": "constant", "value": 3.0}})
    constant = _parse(block, parameters={"c_f": {"distribution": "constant", "value": 100.0}})
    assert draw(constant, 0, NOMINAL)["c_f"] == 100.0


def test_grid_value_outside_the_domain_is_rejected() -> None:
    spec = _parse([{"B": {"values": [-1.0]}}])
    with pytest.raises(
        SweepSpecError, match=r"grid point 0 \(pid_slow\): B = -1 leaves the domain"
    ):
        check_support(spec, NOMINAL, "pid_slow")


# -- margins ----------------------------------------------------------------------------------


def _row(sample: int, order: str, m_e: float, chat: float, status: str = "ok") -> dict[str, Any]:
    return {
        "loop": "pid",
        "scenario": "slow",
        "order": order,
        "sample": sample,
        "status": status,
        "M_e_deg": m_e,
        "chattering_v": chat,
        "max_abs_u": 1.0,
    }


def test_margin_is_the_gapless_range_around_nominal_that_holds() -> None:
    spec = _parse([_gain_block("k_t", [0.5, 0.7, 1.0, 1.5, 2.0, 2.5])], order=["gs", "jacobi"])
    gs = [(0.5, 0.11), (0.19, 0.01), (0.1, 0.01), (0.2, 0.019), (0.21, 0.01), (0.1, 0.01)]
    jac = [(0.1, 0.01), (0.1, 0.01), (0.15, 0.01), (0.1, 0.03), (0.1, 0.01), (0.1, 0.01)]
    rows = [_row(i, "gs", m, c) for i, (m, c) in enumerate(gs)]
    rows += [_row(i, "jacobi", m, c) for i, (m, c) in enumerate(jac)]
    # gs: 0.5 chatters, 2.0 exceeds 2 x 0.1; 2.5 holds again but lies past the gap
    gs_case, jacobi_case = ("slow", "gs"), ("slow", "jacobi")
    assert margin(rows, spec, 0, "pid", [gs_case]) == (0.7, 1.5)
    # Jacobi is measured against the Gauss-Seidel nominal M_e; 1.5 chatters
    assert margin(rows, spec, 0, "pid", [jacobi_case]) == (0.5, 1.0)
    assert margin(rows, spec, 0, "pid", [gs_case, jacobi_case]) == (0.7, 1.0)
    assert "| k_t | PID | 0.7 - 1.5 | <=0.5 - 1 | 0.7 - 1 |" in margin_table(rows, spec)
    assert "| k_t | PID | not run |" in margin_table(rows[1:], spec)  # level 0.5 missing
    rows[0]["max_abs_u"] = 10.0  # the valve limit u_max
    assert "| 0.5 | 0.5 / 0.11 (sat) | 0.1 / 0.01 |" in level_table(rows, spec, 0, "slow")
    assert has_run(rows, spec, 0) and not has_run([rows[2]], spec, 0)  # the nominal alone
    rows[2] = _row(2, "gs", 0.1, 0.05)  # the nominal run itself chatters: no margin
    assert margin(rows, spec, 0, "pid", [gs_case]) is None
    rows[2] = _row(2, "gs", math.nan, math.nan, "failed")
    assert margin(rows, spec, 0, "pid", [jacobi_case]) is None


# -- end to end --------------------------------------------------------------------------------


def test_tiny_grid_sweep_end_to_end(
    fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory, tmp_path: Path
) -> None:
    packages = tmp_path_factory.mktemp("grid_packages")
    assert not build_packages(fmu_dir, packages).skipped
    spec_path = tmp_path / "tiny.toml"
    spec_path.write_text(
        'name = "tiny"\nloops = ["pid"]\nscenarios = ["slow"]\norder = ["gs", "jacobi"]\n'
        'stop = 0.01\n\n[[grid]]\nlabel = "gain"\n'
        'plant_gain = { through = "both", factors = [1.0, 2.0] }\n'
    )
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "robustness.md").write_text("# Robustness\n\nProse that stays.\n")
    out = tmp_path / "out"
    argv = ["sweep", str(spec_path), "--out", str(out), "--fmus", str(packages), "--quiet"]
    assert main([*argv, "--workers", "1", "--docs", str(docs)]) == 0
    rows = read_table(out / "samples.csv")
    spec = read_spec(spec_path)
    assert len(rows) == 4 and {(r["order"], r["sample"]) for r in rows} == {
        (o, s) for o in ("gs", "jacobi") for s in (0, 1)
    }
    assert all(r["status"] == "ok" and r["time_reached"] == pytest.approx(0.01) for r in rows)
    for r in rows:
        f = (1.0, 2.0)[r["sample"]]
        assert r["k_t"] == pytest.approx(NOMINAL["k_t"] * math.sqrt(f), rel=1e-14)
        assert r["beta_e"] * r["k_t"] == pytest.approx(NOMINAL["beta_e"] * NOMINAL["k_t"] * f)
    assert (out / "grid_gain.png").read_bytes()[:4] == b"\x89PNG"
    grid_csv = (out / "grid.csv").read_text().splitlines()
    assert len(grid_csv) == 1 + 4 and grid_csv[0].startswith("block,levels,loop")
    report = (out / "report.md").read_text()
    assert "## Margins" in report and "| gain | PID |" in report
    page = (docs / "robustness.md").read_text()
    assert page.startswith("# Robustness\n\nProse that stays.\n")
    assert "<!-- sweep tiny: begin -->" in page and "(figures/sweep_tiny_grid_gain.png)" in page
    assert "#### Margins" in page and f"--docs {docs}" in page
    assert (docs / "figures" / "sweep_tiny_grid_gain.png").is_file()
    # publishing again replaces the section, it does not add a second one
    assert main([*argv, "--report-only", "--docs", str(docs)]) == 0
    again = (docs / "robustness.md").read_text()
    assert again.count("<!-- sweep tiny: begin -->") == 1 and "Prose that stays." in again
    assert spec.samples == 2


def test_the_margins_study_spec_reads() -> None:
    spec = read_spec(Path(__file__).parent.parent / "ssp" / "sweeps" / "margins.toml")
    assert set(spec.loops) == set(TABLE["controllers"]) and set(spec.scenarios) == {"slow", "fast"}
    assert spec.orders == ("gs", "jacobi") and spec.stop == 10.0
    gains = {
        b.axes[0].through: b.axes[0].levels for b in spec.grid if b.axes[0].name == "plant_gain"
    }
    assert set(gains) == {"k_t", "beta_e", "both"}
    for levels in gains.values():
        assert {0.5, 0.7, 1.0, 1.5, 2.0, 2.5} <= set(levels)
    friction = [b for b in spec.grid if b.axes[0].name == "friction"]
    assert len(friction) == 1 and min(friction[0].axes[0].levels) == 0.7
    assert max(friction[0].axes[0].levels) == 1.3


def test_several_orders_are_summarized_apart() -> None:
    doc = {**BASE, "samples": 2, "seed": 1, "order": ["gs", "jacobi"]}
    spec = parse_spec(doc, TABLE["controllers"], TABLE["scenarios"])
    assert spec.orders == ("gs", "jacobi")
    rows = [
        {**_row(i, order, m, 0.01), "mu_e_deg": m, "sigma_e_deg": m, "diverged": False}
        for i in range(2)
        for order, m in (("gs", 0.1), ("jacobi", 3.0))
    ]
    summary = summarize(rows, spec)
    assert [(s["order"], s["M_e_median_deg"]) for s in summary] == [("gs", 0.1), ("jacobi", 3.0)]
    assert "| PID | slow | jacobi | 2 | 0 |" in results_table(summary)
    with pytest.raises(SweepSpecError, match="order names one twice"):
        parse_spec({**doc, "order": ["gs", "gs"]}, TABLE["controllers"], TABLE["scenarios"])
