"""The report of a robustness sweep: per loop, scenario and order the distribution of the
maximum tracking error M_e (box plot, PNG), the failure rate and the worst sample with its
parameters; for a grid study, M_e and the chattering index against the levels and the margins
(ehss.studies.sweep_grid_report).

Written from ``out/samples.csv`` alone (ehss.studies.sweep), so it can be made again at any time,
also of a partial sweep: ``summary.csv`` (one row per loop, scenario and order), ``max_error.png``
(draws) or ``grid.csv`` and ``grid_<block>.png`` (grids), and ``report.md``; ``publish`` puts
the report into a docs page between markers.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ehss.components import catalogue
from ehss.files.atomic import atomic_path, write_text
from ehss.studies.sweep import TABLE, nominal_plant, read_table, sorted_rows
from ehss.studies.sweep_spec import SweepSpec

LABELS = catalogue.labels(short=True)
SUMMARY_COLUMNS = (
    "loop",
    "scenario",
    "order",
    "samples",
    "diverged",
    "failure_rate",
    "M_e_median_deg",
    "M_e_p95_deg",
    "M_e_max_deg",
    "mu_e_median_deg",
    "sigma_e_median_deg",
    "max_abs_u_median",
    "worst_sample",
    "worst_status",
    "worst_M_e_deg",
)


def _label(loop: str) -> str:
    return LABELS.get(loop, loop)


def _worst(rows: Sequence[Mapping[str, Any]]) -> Mapping[str, Any]:
    """A failed sample before a diverged one before the largest M_e (NaN counts as largest)."""
    rank = {"failed": 2, "diverged": 1, "ok": 0}

    def key(r: Mapping[str, Any]) -> tuple[int, float]:
        m = r["M_e_deg"]
        return rank[r["status"]], math.inf if math.isnan(m) else m

    return max(rows, key=key)


def _groups(spec: SweepSpec) -> list[tuple[str, str, str]]:
    """(loop, scenario, order) of every group of the spec, in its order."""
    return [(lp, sc, od) for lp in spec.loops for sc in spec.scenarios for od in spec.orders]


def _in(group: tuple[str, str, str], r: Mapping[str, Any]) -> bool:
    return (r["loop"], r["scenario"], r["order"]) == group


def summarize(rows: Sequence[Mapping[str, Any]], spec: SweepSpec) -> list[dict[str, Any]]:
    """One row per loop, scenario and order with samples: failure rate (``diverged`` /
    samples), the median, 95th percentile and maximum of M_e over the samples that did not
    diverge, medians of mu_e, sigma_e and max |u|, and the worst sample."""
    summary = []
    for loop, scen, order in _groups(spec):
        group = [r for r in rows if _in((loop, scen, order), r)]
        if not group:
            continue
        ok = [r for r in group if not r["diverged"]]

        def stat(col: str, q: float, ok: list = ok) -> float:
            vals = [r[col] for r in ok]
            return float(np.percentile(vals, q)) if vals else math.nan

        worst = _worst(group)
        n_div = sum(bool(r["diverged"]) for r in group)
        summary.append(
            {
                "loop": loop,
                "scenario": scen,
                "order": order,
                "samples": len(group),
                "diverged": n_div,
                "failure_rate": n_div / len(group),
                "M_e_median_deg": stat("M_e_deg", 50),
                "M_e_p95_deg": stat("M_e_deg", 95),
                "M_e_max_deg": stat("M_e_deg", 100),
                "mu_e_median_deg": stat("mu_e_deg", 50),
                "sigma_e_median_deg": stat("sigma_e_deg", 50),
                "max_abs_u_median": stat("max_abs_u", 50),
                "worst_sample": worst["sample"],
                "worst_status": worst["status"],
                "worst_M_e_deg": worst["M_e_deg"],
            }
        )
    return summary


def plot_max_error(rows: Sequence[Mapping[str, Any]], spec: SweepSpec, target: Path) -> Path:
    """Box plot of M_e per loop, one box per scenario (and order, when several), samples that
    did not diverge (log scale; the diverged count is written above each box)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    boxes = [(sc, od) for sc in spec.scenarios for od in spec.orders]
    n_s = len(boxes)
    width = 0.8 / n_s
    fig, ax = plt.subplots(figsize=(max(6.0, 1.8 * len(spec.loops) * n_s), 4.5))
    try:
        colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for j, (scen, order) in enumerate(boxes):
            data, pos, notes = [], [], []
            for i, loop in enumerate(spec.loops):
                group = [r for r in rows if _in((loop, scen, order), r)]
                vals = [r["M_e_deg"] for r in group if not r["diverged"]]
                if not group:
                    continue
                data.append(vals or [math.nan])
                pos.append(i + (j - (n_s - 1) / 2) * width)
                notes.append(sum(bool(r["diverged"]) for r in group))
            if not data:
                continue
            box = ax.boxplot(data, positions=pos, widths=width * 0.85, patch_artist=True)
            for patch in box["boxes"]:
                patch.set_facecolor(colors[j % len(colors)])
                patch.set_alpha(0.6)
            box["boxes"][0].set_label(scen if len(spec.orders) == 1 else f"{scen}, {order}")
            for x, n in zip(pos, notes, strict=True):
                if n:
                    ax.annotate(
                        f"{n} diverged",
                        (x, 1.0),
                        xycoords=("data", "axes fraction"),
                        ha="center",
                        va="bottom",
                        fontsize=8,
                        color="red",
                    )
        ax.set_xticks(range(len(spec.loops)), [_label(loop) for loop in spec.loops])
        ax.set_yscale("log")
        ax.set_ylabel("M_e = max |e1| [deg]")
        ax.set_title(f"{spec.name}: max tracking error per sample (true position)", pad=14)
        ax.grid(True, which="both", axis="y", alpha=0.3)
        ax.legend(loc="upper left")
        fig.tight_layout()
        with atomic_path(Path(target)) as tmp:
            fig.savefig(tmp, format="png", dpi=110)
    finally:
        plt.close(fig)
    return Path(target)


def _g(value: float, digits: int = 3) -> str:
    return "-" if isinstance(value, float) and math.isnan(value) else f"{value:.{digits}g}"


def _trajectory(s: Mapping[str, Any], orders: bool) -> str:
    return f"{s['scenario']} | {s['order']}" if orders else s["scenario"]


def results_table(summary: Sequence[Mapping[str, Any]]) -> str:
    """The per-loop Markdown table of ``summarize`` (with an order column when it has
    several)."""
    orders = len({s["order"] for s in summary}) > 1
    lines = [
        f"| controller | trajectory {'| order ' if orders else ''}| samples | diverged "
        "| failure rate | M_e median [deg] | M_e p95 [deg] | M_e max [deg] | mu_e median [deg] "
        "| max abs u median [V] |",
        f"| --- | --- {'| --- ' if orders else ''}| ---: | ---: | ---: | ---: | ---: | ---: "
        "| ---: | ---: |",
    ]
    for s in summary:
        lines.append(
            f"| {_label(s['loop'])} | {_trajectory(s, orders)} | {s['samples']} | {s['diverged']} "
            f"| {100 * s['failure_rate']:.1f} % | {_g(s['M_e_median_deg'])} "
            f"| {_g(s['M_e_p95_deg'])} | {_g(s['M_e_max_deg'])} | {_g(s['mu_e_median_deg'])} "
            f"| {_g(s['max_abs_u_median'])} |"
        )
    return "\n".join(lines)


def worst_table(
    rows: Sequence[Mapping[str, Any]],
    summary: Sequence[Mapping[str, Any]],
    spec: SweepSpec,
    nominal: Mapping[str, Mapping[str, float]],
) -> str:
    """The worst sample of each loop and scenario with its parameters (and their deviation
    from the nominal, in %)."""
    drawn = [d.name for d in spec.parameters if d.kind != "constant"]
    head = " | ".join(f"{name}" for name in drawn)
    orders = len(spec.orders) > 1
    lines = [
        f"| controller | trajectory {'| order ' if orders else ''}| sample | status | M_e [deg] "
        f"| {head} |",
        f"| --- | --- {'| --- ' if orders else ''}| ---: | --- | ---: |" + " ---: |" * len(drawn),
    ]
    for s in summary:
        row = next(
            r
            for r in rows
            if (r["loop"], r["scenario"], r["order"], r["sample"])
            == (s["loop"], s["scenario"], s["order"], s["worst_sample"])
        )
        nom = nominal.get(f"{s['loop']}_{s['scenario']}", {})
        cells = []
        for name in drawn:
            dev = (row[name] / nom[name] - 1) * 100 if nom.get(name) else math.nan
            cells.append(
                f"{row[name]:.4g} ({dev:+.1f} %)" if math.isfinite(dev) else _g(row[name], 4)
            )
        lines.append(
            f"| {_label(s['loop'])} | {_trajectory(s, orders)} | {s['worst_sample']} "
            f"| {row['status']} "
            f"| {_g(row['M_e_deg'])} | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines)


def _wall_time(out: Path) -> tuple[float, list[str]]:
    path = out / "runs.jsonl"
    if not path.is_file():
        return math.nan, []
    runs = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line]
    runs = [r for r in runs if r["ran"] > 0]
    return sum(r["wall_s"] for r in runs), sorted({r["engine"] for r in runs})


def _loads(out: Path) -> str:
    path = out / "runs.jsonl"
    if not path.is_file():
        return ""
    runs = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line]
    loads = [r["load_average_1min"] for r in runs if r.get("ran") and "load_average_1min" in r]
    cores = {r.get("cores") for r in runs if r.get("ran")} - {None}
    shown = f", {'/'.join(map(str, sorted(cores)))} cores" if cores else ""
    return shown + (f", 1-min load average at the end {max(loads):g}" if loads else "")


def _grid_text(spec: SweepSpec) -> str:
    blocks = "; ".join(
        f"{b.label}: "
        + " x ".join(f"{a.name} {', '.join(f'{v:g}' for v in a.levels)}" for a in b.axes)
        for b in spec.grid
    )
    fixed = ", ".join(f"{d.name} {d.describe()}" for d in spec.parameters)
    return f"grid of {spec.samples} distinct plants ({blocks}){'; ' + fixed if fixed else ''}"


def write_report(spec: SweepSpec, out: Path) -> list[Path]:
    """Write ``summary.csv``, the figures (``max_error.png``, or a grid's ``grid.csv`` and
    block figures) and ``report.md`` of the sweep in ``out``."""
    from ehss.studies import sweep_grid_report

    out = Path(out)
    rows = sorted_rows(read_table(out / TABLE), spec)
    if not rows:
        raise ValueError(f"{out / TABLE}: no sample is done yet")
    summary = summarize(rows, spec)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, SUMMARY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(summary)
    write_text(buf.getvalue(), out / "summary.csv")
    total = spec.samples * len(spec.loops) * len(spec.scenarios) * len(spec.orders)
    wall, engines = _wall_time(out)
    cpu_s = sum(r["cpu_s"] for r in rows)
    loads = _loads(out)
    orders = " and ".join(spec.orders)
    horizon = f"{spec.stop:g} s" if spec.stop is not None else "the SSD's horizon"
    head = [
        f"# Sweep `{spec.name}`",
        "",
        f"Spec: `{spec.source or spec.name}`; seed {spec.seed}; {len(rows)} of {total} "
        f"runs done ({horizon}, order {orders}); ",
        "",
        f"Wall time {wall:.0f} s ({', '.join(engines) or 'unknown engine'}{loads}); the "
        f"runs took {cpu_s:.0f} s of CPU, {cpu_s / len(rows):.2f} s per run.",
        "",
    ]
    diverged = f"diverged: FMU error or M_e > {spec.diverged_deg:g} deg"
    errors = "Errors are of the true position, plant.theta_true - ctrl.theta_ref."
    if spec.grid:
        head[2] += f"{_grid_text(spec)}; {diverged}. {errors}"
        paths = [out / "summary.csv", *sweep_grid_report.write_grid_report(rows, spec, out)]
        body = [sweep_grid_report.markdown(rows, spec)]
    else:
        dists = ", ".join(f"{d.name} {d.describe()}" for d in spec.parameters)
        head[2] += f"{dists}; {diverged}. {errors}"
        png = plot_max_error(rows, spec, out / "max_error.png")
        paths = [out / "summary.csv", png]
        nominal = {}
        for loop, scen in {(r["loop"], r["scenario"]) for r in rows}:
            frozen = out / "packages" / f"{loop}_{scen}.ssp"
            if frozen.is_file():
                nominal[f"{loop}_{scen}"] = nominal_plant(frozen, scen)
        body = [
            "## Per controller and trajectory",
            "",
            results_table(summary),
            "",
            f"![max tracking error]({png.name})",
            "",
            "## Worst sample of each",
            "",
            worst_table(rows, summary, spec, nominal),
            "",
        ]
    write_text("\n".join(head + body), out / "report.md")
    return [*paths, out / "report.md"]


def publish(spec: SweepSpec, out: Path, docs: Path, command: str) -> list[Path]:
    """Put the report of the sweep in ``out`` into ``docs/robustness.md``: its figures copied
    to ``docs/figures/sweep_<name>_<figure>``, its text (headings two levels down, after the
    ``command`` that regenerates it) between the markers ``<!-- sweep <name>: begin -->`` and
    ``<!-- sweep <name>: end -->``, which are appended to the page when missing."""
    out, docs = Path(out), Path(docs)
    text = (out / "report.md").read_text(encoding="utf-8")
    figures = docs / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    copied = []

    def move(match: re.Match[str]) -> str:
        name = match.group(2)
        target = figures / f"sweep_{spec.name}_{name}"
        with atomic_path(target) as tmp:
            shutil.copyfile(out / name, tmp)
        copied.append(target)
        return f"![{match.group(1)}](figures/{target.name})"

    text = re.sub(r"!\[([^\]]*)\]\(([^)/]+\.png)\)", move, text)
    text = re.sub(r"^(#+) ", lambda m: "#" * (len(m.group(1)) + 2) + " ", text, flags=re.M)
    begin, end = f"<!-- sweep {spec.name}: begin -->", f"<!-- sweep {spec.name}: end -->"
    section = "\n".join([begin, f"Regenerated by `{command}`.", "", text.rstrip(), end])
    page = docs / "robustness.md"
    old = page.read_text(encoding="utf-8") if page.is_file() else "# Robustness sweeps\n"
    if begin in old and end in old:
        new = old[: old.index(begin)] + section + old[old.index(end) + len(end) :]
    else:
        new = old.rstrip() + "\n\n" + section + "\n"
    write_text(new, page)
    return [*copied, page]


def sweep_and_report(
    spec_path: Path,
    out: Path | None = None,
    fmus: Path = Path("fmus"),
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    restart: bool = False,
    progress: bool = True,
    report_only: bool = False,
    docs: Path | None = None,
) -> int:
    """What ``ehss sweep`` does: run (or resume) the sweep of the spec at ``spec_path`` into
    ``out`` (default ``results/sweeps/<name>``), then write its report and print its tables
    (with ``docs``, also ``publish`` it there). Returns the exit status: 0, or 130 when
    interrupted (what was done is kept)."""
    import sys

    from ehss.studies import sweep_grid_report
    from ehss.studies.sweep import SweepError, read_spec, run_sweep, sweep_folder

    spec = read_spec(Path(spec_path))
    out = Path(out) if out is not None else Path("results") / "sweeps" / spec.name
    if report_only and sweep_folder(out) is None:  # the report goes only into a sweep's folder
        raise SweepError(f"{out}: no sweep there (no spec.json) to report on")
    status = 0
    if not report_only:
        done = run_sweep(
            spec,
            out,
            Path(fmus),
            workers=workers,
            scheduler=scheduler,
            restart=restart,
            progress=progress,
        )
        print(
            f"ehss sweep: {done.ran} runs in {done.wall_s:.1f} s ({done.engine}); "
            f"{done.done_before + done.ran} of {done.total} samples in {done.table}",
            file=sys.stderr,
        )
        if done.interrupted:
            print("ehss sweep: interrupted; rerun the same command to resume", file=sys.stderr)
            status = 130
    paths = write_report(spec, out)
    rows = sorted_rows(read_table(out / TABLE), spec)
    print(
        sweep_grid_report.markdown(rows, spec)
        if spec.grid
        else results_table(summarize(rows, spec))
    )
    if docs is not None:
        flags = [
            *([f"--out {out}"] if out != Path("results") / "sweeps" / spec.name else []),
            *([f"--workers {workers}"] if workers else []),
            *(["--restart"] if restart else []),
        ]
        command = " ".join(["ehss build && ehss sweep", str(spec_path), *flags, f"--docs {docs}"])
        paths += publish(spec, out, Path(docs), command)
    for path in paths:
        print(path)
    return status
