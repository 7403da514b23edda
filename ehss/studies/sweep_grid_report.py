"""The report of a grid study (ehss.studies.sweep_grid): M_e and the chattering index against each
block's swept level, one line per controller, a table at every level and each controller's
margin, the range of levels it holds.

Written from ``out/samples.csv`` and the spec alone, like the report of draws
(ehss.studies.sweep_report):
``grid.csv`` (one row per block, levels, controller, trajectory and order), one
``grid_<block>.png`` per block and the Markdown of ``markdown``.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ehss.components import catalogue
from ehss.files.atomic import atomic_path, write_text
from ehss.studies.sweep_grid import NOMINAL_LEVEL, GridBlock, block_samples
from ehss.studies.sweep_spec import SweepSpec
from fmu_support.params import defaults
from plant_fmu.parameters import PLANT_PARAMETERS

ORDER_LABELS = {"gs": "Gauss-Seidel", "jacobi": "Jacobi"}
# a margin: the levels on which a controller stays within MARGIN_ERROR_RATIO times its M_e on
# the nominal plant (in REFERENCE_ORDER when the study runs it) with a chattering index
# <= MARGIN_CHATTERING_V
MARGIN_ERROR_RATIO = 2.0
MARGIN_CHATTERING_V = 0.02
REFERENCE_ORDER = "gs"
U_MAX = defaults(PLANT_PARAMETERS)["u_max"]  # a run whose max |u| reaches it saturated the valve
GRID_COLUMNS = (
    "block",
    "levels",
    "loop",
    "scenario",
    "order",
    "sample",
    "status",
    "M_e_deg",
    "chattering_v",
    "max_abs_u",
)

Key = tuple[str, str, str, int]  # loop, scenario, order, sample


def _label(loop: str) -> str:
    return catalogue.labels(short=True).get(loop, loop)


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_") or "block"


def _index(rows: Sequence[Mapping[str, Any]]) -> dict[Key, Mapping[str, Any]]:
    return {(r["loop"], r["scenario"], r["order"], r["sample"]): r for r in rows}


def _levels_text(coords: Sequence[float]) -> str:
    return " x ".join(f"{c:g}" for c in coords)


def grid_table(rows: Sequence[Mapping[str, Any]], spec: SweepSpec) -> list[dict[str, Any]]:
    """One row per block, levels, loop, scenario and order that has run."""
    done = _index(rows)
    table = []
    for block, points in zip(spec.grid, block_samples(spec.grid), strict=True):
        for coords, sample in points:
            for loop in spec.loops:
                for scen in spec.scenarios:
                    for order in spec.orders:
                        r = done.get((loop, scen, order, sample))
                        if r is None:
                            continue
                        table.append(
                            {
                                "block": block.label,
                                "levels": _levels_text(coords),
                                "loop": loop,
                                "scenario": scen,
                                "order": order,
                                "sample": sample,
                                "status": r["status"],
                                "M_e_deg": r["M_e_deg"],
                                "chattering_v": r["chattering_v"],
                                "max_abs_u": r["max_abs_u"],
                            }
                        )
    return table


def _reference(spec: SweepSpec, order: str) -> str:
    return REFERENCE_ORDER if REFERENCE_ORDER in spec.orders else order


def nominal_sample(spec: SweepSpec) -> int | None:
    """The sample index of the nominal plant (every level 1, no absolute value), if run."""
    for points in block_samples(spec.grid):
        for _, sample in points:
            if spec.points[sample] == ():
                return sample
    return None


def holds(
    row: Mapping[str, Any] | None,
    nominal: Mapping[str, Any] | None,
    ratio: float = MARGIN_ERROR_RATIO,
    chattering: float = MARGIN_CHATTERING_V,
) -> bool:
    """The margin criterion on one run: ok, M_e <= ``ratio`` times the nominal run's M_e, and
    chattering index <= ``chattering`` [V]."""
    if row is None or nominal is None or row["status"] != "ok" or nominal["status"] != "ok":
        return False
    return row["M_e_deg"] <= ratio * nominal["M_e_deg"] and row["chattering_v"] <= chattering


def margin(
    rows: Sequence[Mapping[str, Any]],
    spec: SweepSpec,
    block: int,
    loop: str,
    cases: Sequence[tuple[str, str]],
) -> tuple[float, float] | None:
    """(lowest, highest) level of a one-axis block over which ``holds`` in every (scenario,
    order) of ``cases``, without a gap around the nominal level 1; None when the nominal run
    itself does not hold or was not run."""
    if len(spec.grid[block].axes) != 1:
        return None
    done = _index(rows)
    nominal_at = nominal_sample(spec)
    if nominal_at is None:
        return None
    points = sorted((c[0], s) for c, s in block_samples(spec.grid)[block])
    ok = [
        all(
            holds(
                done.get((loop, scen, order, s)),
                done.get((loop, scen, _reference(spec, order), nominal_at)),
            )
            for scen, order in cases
        )
        for _, s in points
    ]
    levels = [c for c, _ in points]
    if NOMINAL_LEVEL not in levels or not ok[levels.index(NOMINAL_LEVEL)]:
        return None
    lo = hi = levels.index(NOMINAL_LEVEL)
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < len(levels) - 1 and ok[hi + 1]:
        hi += 1
    return levels[lo], levels[hi]


def _g(value: float, digits: int = 3) -> str:
    return "-" if value is None or math.isnan(value) else f"{value:.{digits}g}"


def _cell(row: Mapping[str, Any] | None) -> str:
    if row is None:
        return ""
    marks = [] if row["status"] == "ok" else [row["status"]]
    if row["max_abs_u"] >= row.get("u_max", U_MAX):
        marks.append("sat")
    mark = f" ({', '.join(marks)})" if marks else ""
    return f"{_g(row['M_e_deg'])} / {_g(row['chattering_v'], 2)}{mark}"


def has_run(rows: Sequence[Mapping[str, Any]], spec: SweepSpec, block: int) -> bool:
    """Whether the block has a curve to show: runs of two of its plants (or of its only one),
    not just of the nominal plant it shares with another block."""
    samples = {s for _, s in block_samples(spec.grid)[block]}
    ran = {r["sample"] for r in rows} & samples
    return len(ran) >= min(2, len(samples))


def level_table(rows: Sequence[Mapping[str, Any]], spec: SweepSpec, block: int, scen: str) -> str:
    """Markdown: one line per combination of levels, one column per controller and order,
    cells ``M_e [deg] / chattering [V]``."""
    done = _index(rows)
    b = spec.grid[block]
    cols = [(loop, order) for loop in spec.loops for order in spec.orders]
    head = " | ".join(f"{_label(loop)} {ORDER_LABELS.get(order, order)}" for loop, order in cols)
    lines = [
        f"| {' x '.join(a.label for a in b.axes)} | {head} |",
        "| ---: |" + " ---: |" * len(cols),
    ]
    for coords, sample in block_samples(spec.grid)[block]:
        cells = [_cell(done.get((loop, scen, order, sample))) for loop, order in cols]
        lines.append(f"| {_levels_text(coords)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def complete(
    rows: Sequence[Mapping[str, Any]],
    spec: SweepSpec,
    block: int,
    loop: str,
    cases: Sequence[tuple[str, str]],
) -> bool:
    """Whether every run a margin of ``loop`` over ``cases`` needs is in ``rows`` (a partial
    sweep has no margin yet where it has not run a level)."""
    done = _index(rows)
    nominal_at = nominal_sample(spec)
    needed = [(loop, sc, od, s) for _, s in block_samples(spec.grid)[block] for sc, od in cases]
    needed += [(loop, sc, _reference(spec, od), nominal_at) for sc, od in cases]
    return nominal_at is not None and all(k in done for k in needed)


def margin_table(rows: Sequence[Mapping[str, Any]], spec: SweepSpec) -> str:
    """Markdown: for each one-axis block and controller, the range of levels each trajectory
    and order holds (``margin``), then the range all of them hold; ``none`` when the nominal
    run does not hold, ``not run`` while a level it needs has not run."""
    cases = [(scen, order) for scen in spec.scenarios for order in spec.orders]
    cols: list[list[tuple[str, str]]] = [[c] for c in cases] + [cases]
    head = " | ".join(f"{scen}, {ORDER_LABELS.get(order, order)}" for scen, order in cases)
    lines = [f"| block | controller | {head} | all |", "| --- | --- |" + " --- |" * len(cols)]
    for i, b in enumerate(spec.grid):
        if len(b.axes) != 1:
            continue
        ends = (min(b.axes[0].levels), max(b.axes[0].levels))
        for loop in spec.loops:
            cells = []
            for col in cols:
                m = margin(rows, spec, i, loop, col)
                if not complete(rows, spec, i, loop, col):
                    cells.append("not run")
                    continue
                if m is None:
                    cells.append("none")
                    continue
                lo = f"<={m[0]:g}" if m[0] == ends[0] else f"{m[0]:g}"
                hi = f">={m[1]:g}" if m[1] == ends[1] else f"{m[1]:g}"
                cells.append(f"{lo} only" if m[0] == m[1] else f"{lo} - {hi}")
            lines.append(f"| {b.label} | {_label(loop)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_block(
    rows: Sequence[Mapping[str, Any]], spec: SweepSpec, block: int, target: Path
) -> Path:
    """M_e (top) and the chattering index (bottom) against the block's first axis, one panel
    per trajectory and order, one line per controller (and per level of the other axes);
    log scales (a factor axis too), the chattering limit dashed, runs that did not end ``ok``
    marked x."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    b: GridBlock = spec.grid[block]
    done = _index(rows)
    cols = [(scen, order) for scen in spec.scenarios for order in spec.orders]
    fig, axes = plt.subplots(
        2, len(cols), figsize=(3.6 * len(cols) + 1.0, 6.2), sharex=True, squeeze=False
    )
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = ["-", "--", ":", "-."]
    points = block_samples(spec.grid)[block]
    others = sorted({c[1:] for c, _ in points})
    try:
        for j, (scen, order) in enumerate(cols):
            for i, loop in enumerate(spec.loops):
                for k, rest in enumerate(others):
                    line = sorted((c[0], s) for c, s in points if c[1:] == rest)
                    runs = [(x, done.get((loop, scen, order, s))) for x, s in line]
                    runs = [(x, r) for x, r in runs if r is not None]
                    name = _label(loop) + (f", {_levels_text(rest)}" if rest else "")
                    for row, col in ((0, "M_e_deg"), (1, "chattering_v")):
                        ax = axes[row][j]
                        xs = [x for x, _ in runs]
                        ys = [r[col] for _, r in runs]
                        style = styles[k % len(styles)]
                        color = colors[i % len(colors)]
                        ax.plot(xs, ys, style, marker="o", ms=3, color=color, label=name)
                        bad = [(x, r[col]) for x, r in runs if r["status"] != "ok"]
                        if bad:
                            ax.plot(*zip(*bad, strict=True), "x", color=color, ms=8)
            for row in (0, 1):
                ax = axes[row][j]
                ax.set_yscale("log")
                ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
                if not b.axes[0].absolute:  # factors: 1/2 and 2 equally far from nominal
                    ax.set_xscale("log")
                    ax.set_xticks(b.axes[0].levels, [f"{v:g}" for v in b.axes[0].levels])
                    ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
                ax.axvline(NOMINAL_LEVEL, color="grey", lw=0.8, alpha=0.6)
                ax.grid(True, which="both", alpha=0.3)
            axes[1][j].axhline(MARGIN_CHATTERING_V, color="red", ls="--", lw=0.8)
            axes[0][j].set_title(f"{scen}, {ORDER_LABELS.get(order, order)}")
            axes[1][j].set_xlabel(b.axes[0].label, fontsize=8)
        axes[0][0].set_ylabel("M_e = max |e1| [deg]")
        axes[1][0].set_ylabel("chattering index [V]")
        axes[0][-1].legend(fontsize=7, loc="best")
        fig.suptitle(f"{spec.name}: {b.label} (x: did not end ok)")
        fig.tight_layout()
        with atomic_path(Path(target)) as tmp:
            fig.savefig(tmp, format="png", dpi=100)
    finally:
        plt.close(fig)
    return Path(target)


def figure_name(spec: SweepSpec, block: int) -> str:
    """The file name of a block's figure, ``grid_<label>.png``."""
    return f"grid_{_slug(spec.grid[block].label)}.png"


def markdown(rows: Sequence[Mapping[str, Any]], spec: SweepSpec) -> str:
    """The grid sections of the report: per block its figure and a table per trajectory, then
    the margins."""
    parts = []
    for i, b in enumerate(spec.grid):
        if not has_run(rows, spec, i):
            parts += [f"## {b.label}", "", "Not run yet.", ""]
            continue
        parts += [f"## {b.label}", "", f"![{b.label}]({figure_name(spec, i)})", ""]
        for scen in spec.scenarios:
            parts += [
                f"{scen} trajectory: M_e [deg] / chattering index [V]:",
                "",
                level_table(rows, spec, i, scen),
                "",
            ]
        parts += ["(sat): max |u| reached the valve limit u_max.", ""]
    reference = (
        f"its M_e on the nominal plant in {ORDER_LABELS[REFERENCE_ORDER]} order"
        if REFERENCE_ORDER in spec.orders
        else "its M_e on the nominal plant in the same order"
    )
    parts += [
        "## Margins",
        "",
        f"The range of levels (around the nominal, without a gap) on which a controller stays "
        f"within {MARGIN_ERROR_RATIO:g}x {reference} with a chattering index <= "
        f"{MARGIN_CHATTERING_V:g} V; `none`: the nominal run itself does not; `<=`/`>=`: it "
        "holds to the end of the grid; `not run`: a level it needs has not run yet.",
        "",
        margin_table(rows, spec),
        "",
    ]
    return "\n".join(parts)


def write_grid_report(rows: Sequence[Mapping[str, Any]], spec: SweepSpec, out: Path) -> list[Path]:
    """Write ``grid.csv`` and each block's figure into ``out``; returns their paths."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, GRID_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(grid_table(rows, spec))
    write_text(buf.getvalue(), out / "grid.csv")
    paths = [out / "grid.csv"]
    for i in range(len(spec.grid)):
        if has_run(rows, spec, i):
            paths.append(plot_block(rows, spec, i, out / figure_name(spec, i)))
    return paths
