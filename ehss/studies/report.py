"""The reproduction's documents: Tables 3-4 beside the paper, the acceptance check list, the
sampling study, the paper's Figs. 3-9, and ``docs/results.md``.

Every number written here comes from the runs (ehss.studies.reproduce) or from ``PAPER``, the
figures the paper's section 5.2 prints in its text; the rest of Tables 3-4 is not in our copy:
"n/a".
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ehss.components import catalogue
from ehss.studies.figure_text import fmt, range_text
from ehss.studies.tasks import (
    CONTROLLERS,
    ORDERS,
    PLANTS,
    SAMPLING_STEPS,
    SCENARIOS,
    STEP,
    SUMMARY_FILES,
    Outcome,
    Task,
)

LABELS = catalogue.labels()
SHORT = catalogue.labels(short=True)
INDEXES = {"max_deg": "M_e [deg]", "mean_deg": "mu_e [deg]", "std_deg": "sigma_e [deg]"}
TABLE_NO = {"slow": 3, "fast": 4}
TRAJECTORY = {"slow": "slow-motion trajectory (65)", "fast": "fast-motion trajectory (66)"}
PLANT_LABEL = {"true": "c_f = 0 (true sgn friction)", "smooth": "c_f = 100 (smoothed)"}
ORDER_LABEL = {"gs": "Gauss-Seidel", "jacobi": "Jacobi (one step of loop delay)"}

# The paper's figures known from its section 5.2 text: (scenario, controller, index) -> deg.
PAPER: dict[tuple[str, str, str], float] = {
    ("slow", "arc", "max_deg"): 0.0148,
    ("slow", "eso_bc", "max_deg"): 0.0315,
    ("slow", "rbf_smc", "max_deg"): 0.0358,
    ("slow", "pid", "max_deg"): 0.4684,
    ("slow", "pid", "mean_deg"): 0.2169,
    ("slow", "pid", "std_deg"): 0.1326,
    ("fast", "rbf_smc", "max_deg"): 0.0621,
    ("fast", "pid", "max_deg"): 0.5364,
}
# The acceptance bounds of the reproduction.
CHATTERING_MAX_V = 0.02
ARC_BOUNDS = {  # (plant, scenario) -> max M_e [deg]
    ("smooth", "slow"): 0.03,
    ("smooth", "fast"): 0.05,
    ("true", "slow"): 0.045,
    ("true", "fast"): 0.08,
}
PID_TOLERANCE = 0.30
ORDERING = ("arc", "eso_bc", "rbf_smc", "pid")  # ascending M_e the paper reports

Summaries = Mapping[tuple[str, str], Mapping[str, Mapping[str, Mapping[str, float | None]]]]


def u_max() -> float:
    """The plant's valve saturation [V] (its parameter table's default; the SSPs keep it)."""
    from fmu_support.params import defaults
    from plant_fmu.parameters import PLANT_PARAMETERS

    return float(defaults(PLANT_PARAMETERS)["u_max"])


def _ratio(ours: float | None, paper: float | None) -> str:
    if ours is None or paper is None or not math.isfinite(ours):
        return "n/a"
    return f"{ours / paper:.2f}"


# -- the check list ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Check:
    """One acceptance criterion: what, met or not, and the numbers."""

    criterion: str
    met: bool
    detail: str

    def line(self) -> str:
        return f"- [{'x' if self.met else ' '}] **{'met' if self.met else 'NOT met'}**: " + (
            f"{self.criterion}: {self.detail}"
        )


def _m(summaries: Summaries, plant: str, order: str, scn: str, ctrl: str, key: str) -> float:
    value = summaries[(plant, order)][scn][ctrl][key]
    return math.nan if value is None else float(value)


def _shown(
    low: Summaries, high: Summaries, plant: str, order: str, s: str, c: str, key: str
) -> str:
    """A figure of a check's detail: its value, or its range ``low-high``
    (ehss.studies.sweep_spread)."""
    lo, hi = _m(low, plant, order, s, c, key), _m(high, plant, order, s, c, key)
    return fmt(lo) if fmt(lo) == fmt(hi) else f"{fmt(lo)}-{fmt(hi)}"


def _every_run_within(
    summaries: Summaries,
    order: str,
    runs: list[tuple[str, str, str]],
    key: str,
    limit: float,
    label: str,
) -> Check:
    """Check that metric ``key`` [V] is <= ``limit`` in every run (``summaries``: the worst
    ends); names the runs over it, or the largest."""
    values = {r: _m(summaries, r[0], order, r[1], r[2], key) for r in runs}
    over = [
        f"{c} {s} c_f={PLANTS[p]:g}: {fmt(v)} V"
        for (p, s, c), v in values.items()
        if not v <= limit
    ]
    top = max(values, key=lambda r: values[r] if math.isfinite(values[r]) else math.inf)
    detail = (
        ("over: " + "; ".join(over))
        if over
        else f"largest {fmt(values[top])} V ({top[2]} {top[1]} c_f={PLANTS[top[0]]:g})"
    )
    return Check(f"{label} for every run", not over, detail)


def step_checks(
    summaries: Summaries, order: str = "gs", ranges: Mapping | None = None
) -> list[Check]:
    """The criteria that depend on the loop only (not on run completeness): chattering, max |u|,
    the ordering, the ARC bounds, the PID figures; on ``summaries[(plant, order)]``. A figure
    with a range in ``ranges`` (ehss.sweep_spread: it spreads over the numerical-noise
    ensemble) is judged at the worst end: its high end against a bound, a law's high end
    below the next law's low end for the ordering, the end farther from the paper's figure."""
    from ehss.studies.sweep_spread import ends

    low, high = ends(summaries, ranges)
    checks = []
    limit = u_max()
    runs = [(p, s, c) for p in PLANTS for s in SCENARIOS for c in CONTROLLERS]
    for key, limit_v, label in (
        ("chattering_v", CHATTERING_MAX_V, f"chattering_v <= {CHATTERING_MAX_V} V"),
        ("max_abs_u", limit, f"max |u| <= u_max = {limit:g} V"),
    ):
        checks.append(_every_run_within(high, order, runs, key, limit_v, label))
    for p in PLANTS:
        for s in SCENARIOS:
            values = [_m(summaries, p, order, s, c, "max_deg") for c in ORDERING]
            lows = [_m(low, p, order, s, c, "max_deg") for c in ORDERING]
            highs = [_m(high, p, order, s, c, "max_deg") for c in ORDERING]
            met = all(a < b for a, b in zip(highs, lows[1:], strict=False))
            chain = " < ".join(
                f"{SHORT[c]} {_shown(low, high, p, order, s, c, 'max_deg')}" for c in ORDERING
            )
            ranked = sorted(
                zip(values, ORDERING, strict=True), key=lambda x: (math.isnan(x[0]), x[0])
            )
            actual = " < ".join(SHORT[c] for _, c in ranked)
            checks.append(
                Check(
                    f"ordering ARC < ESO-BC < RBF-SMC < PID on M_e, {s}, c_f = {PLANTS[p]:g}",
                    met,
                    f"{chain} deg" + ("" if met else f" (ours: {actual})"),
                )
            )
    for (p, s), bound in ARC_BOUNDS.items():
        v = _m(high, p, order, s, "arc", "max_deg")
        shown = _shown(low, high, p, order, s, "arc", "max_deg")
        worst = "" if shown == fmt(v) else "; its high end"
        checks.append(
            Check(
                f"ARC M_e <= {bound} deg, {s}, c_f = {PLANTS[p]:g}",
                v <= bound,
                f"{shown} deg ({fmt(v / bound, 3)} x the bound{worst})",
            )
        )
    parts, ok = [], True
    for key in INDEXES:
        paper = PAPER[("slow", "pid", key)]
        devs = [_m(ends_, "true", order, "slow", "pid", key) / paper - 1.0 for ends_ in (low, high)]
        dev = max(devs, key=lambda d: abs(d) if math.isfinite(d) else math.inf)
        ok = ok and abs(dev) <= PID_TOLERANCE
        shown = _shown(low, high, "true", order, "slow", "pid", key)
        parts.append(f"{INDEXES[key].split()[0]} {shown} vs {paper} ({dev:+.0%})")
    checks.append(
        Check(
            f"PID slow on c_f = 0 within {PID_TOLERANCE:.0%} of the paper's "
            f"{PAPER[('slow', 'pid', 'max_deg')]} / {PAPER[('slow', 'pid', 'mean_deg')]} / "
            f"{PAPER[('slow', 'pid', 'std_deg')]} deg",
            ok,
            "; ".join(parts),
        )
    )
    return checks


def check_list(
    summaries: Summaries, runs: Sequence[Outcome], order: str = "gs", ranges: Mapping | None = None
) -> list[Check]:
    """The acceptance list on the runs of ``order``: every run finite (both plants, four
    controllers, two trajectories), then ``step_checks`` (at the worst end of ``ranges``)."""
    mine = [o for o in runs if o.task.order == order]
    bad = [f"{o.task.label()}: {o.error or 'non-finite metric'}" for o in mine if not o.finite]
    first = Check(
        "every run finite and complete (both plants, 4 controllers, 2 trajectories)",
        not bad and bool(mine),
        f"{len(mine) - len(bad)} of {len(mine)}" + (": " + "; ".join(bad) if bad else ""),
    )
    return [first, *step_checks(summaries, order, ranges)]


# -- tables ------------------------------------------------------------------------------------


def _range(ranges: Mapping | None, plant: str, order: str, s: str, c: str, key: str) -> Any:
    """The (low, high) range of a figure in ``ranges`` (ehss.studies.sweep_spread), or None."""
    return (ranges or {}).get((plant, order), {}).get(s, {}).get(c, {}).get(key)


def index_table(
    summaries: Summaries, scenario: str, order: str, ranges: Mapping | None = None
) -> str:
    """Table 3 (slow) or 4 (fast): M_e, mu_e, sigma_e per controller, the paper's known figure,
    ours on both plants and ours / paper; a figure with a range in ``ranges`` as its range."""
    head = ["Controller", "Index", "Paper"]
    for p in PLANTS:
        head += [f"ours, c_f = {PLANTS[p]:g}", "ratio"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * 2 + "---:|" * (len(head) - 2)]
    for c in CONTROLLERS:
        for i, key in enumerate(INDEXES):
            paper = PAPER.get((scenario, c, key))
            row = [LABELS[c] if i == 0 else "", INDEXES[key], fmt(paper)]
            for p in PLANTS:
                ours = summaries[(p, order)][scenario][c][key]
                found = _range(ranges, p, order, scenario, c, key)
                ratio = _ratio(ours, paper)
                if found is not None and paper is not None:
                    ratio = "-".join(_ratio(v, paper) for v in found)
                row += [range_text(ours, found), ratio]
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def input_table(
    summaries: Summaries, scenario: str, order: str, ranges: Mapping | None = None
) -> str:
    """max |u|, mean |du| and the chattering index per controller on both plants (ranges as in
    ``index_table``)."""
    head = ["Controller"]
    for p in PLANTS:
        cf = f"{PLANTS[p]:g}"
        head += [f"max abs u [V] c_f={cf}", f"mean abs du [V] c_f={cf}", f"chattering [V] c_f={cf}"]
    lines = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
    for c in CONTROLLERS:
        row = [LABELS[c]]
        for p in PLANTS:
            m = summaries[(p, order)][scenario][c]
            row += [
                range_text(m[k], _range(ranges, p, order, scenario, c, k))
                for k in ("max_abs_u", "mean_abs_du", "chattering_v")
            ]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def order_cost_table(summaries: Summaries) -> str:
    """M_e in Jacobi order over M_e in Gauss-Seidel order: what one step of delay costs."""
    head = ["Controller"] + [f"{s}, c_f = {PLANTS[p]:g}" for s in SCENARIOS for p in PLANTS]
    lines = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
    for c in CONTROLLERS:
        row = [LABELS[c]]
        for s in SCENARIOS:
            for p in PLANTS:
                gs = summaries[(p, "gs")][s][c]["max_deg"]
                jac = summaries[(p, "jacobi")][s][c]["max_deg"]
                row.append(
                    "n/a"
                    if gs is None or jac is None
                    else f"{fmt(jac)} / {fmt(gs)} = {jac / gs:.2f}"
                )
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def tables_body(
    summaries: Summaries,
    checks: Sequence[Check],
    jacobi_checks: Sequence[Check],
    stop: float,
    ranges: Mapping | None = None,
) -> str:
    """The tables in both orders and the check lists, as Markdown sections (level 3); a figure
    with a range in ``ranges`` shows it."""
    out = []
    for order in ORDERS:
        for s in SCENARIOS:
            index = index_table(summaries, s, order, ranges)
            inputs = input_table(summaries, s, order, ranges)
            out.append(
                f"### Table {TABLE_NO[s]}, {TRAJECTORY[s]}: {ORDER_LABEL[order]}, "
                f"h = {STEP:g} s, 0-{stop:g} s\n\n{index}\n\n"
                f"Control input, {s}, {ORDER_LABEL[order]}:\n\n{inputs}\n"
            )
    if ranges:
        from ehss.studies.sweep_spread import SPREAD_FLAG

        out.append(
            f"A figure given as low-high spreads by more than {SPREAD_FLAG:.0%} over the "
            "numerical-noise "
            "ensemble (min-max, ssp/sweeps/sensitivity.toml); ratio: both ends over the paper's.\n"
        )
    out.append(
        "### What one step of loop delay costs: M_e Jacobi / M_e Gauss-Seidel [deg]\n\n"
        + order_cost_table(summaries)
        + "\n"
    )
    out.append(
        "### Acceptance check list (Gauss-Seidel, the paper's sampled-data loop)\n\n"
        + "\n".join(c.line() for c in checks)
        + "\n"
    )
    out.append(
        "### The same criteria in Jacobi order (for information)\n\n"
        + "\n".join(c.line() for c in jacobi_checks)
        + "\n"
    )
    return "\n".join(out)


def tables_markdown(
    summaries: Summaries,
    checks: Sequence[Check],
    meta: Mapping[str, Any],
    jacobi_checks: Sequence[Check] = (),
    ranges: Mapping | None = None,
) -> str:
    """``results/tables.md``: the paper's Tables 3 and 4 with ours beside, both orders, and the
    check lists."""
    head = (
        "# Reproduction: Tables 3 and 4 beside the paper\n\n"
        f"Generated by `ehss reproduce` ({meta.get('date')}, commit {meta.get('commit')}); "
        f"{meta.get('runs')} runs on {meta.get('jobs')} processes in "
        f"{meta.get('wall_time_s', math.nan):.0f} s. Paper: the figures section 5.2 prints in "
        "its text; the rest of its Tables 3-4 is not in our copy (n/a). ratio = ours / paper.\n"
        "Metrics: eqs. (62)-(64) of |e1| = |theta - x1d| over every 1 ms sample.\n\n"
    )
    stop = float(meta.get("stop", 20.0))
    return head + tables_body(summaries, checks, jacobi_checks, stop, ranges)


FIT_SPREAD = 0.02  # a known figure discriminates when the two variants differ by more
FIT_FACTOR = 2.0  # ... and it is usable when ours is within this factor of the paper's on both


def plant_fit(summaries: Summaries) -> dict[str, Any]:
    """Which plant variant the paper's known figures fit (GS, 1 kHz).

    Per known figure and variant, err = |ln(ours / paper)|. A figure *discriminates* when the
    two variants' values differ by more than ``FIT_SPREAD`` (relative), and it is *usable*
    when ours is within ``FIT_FACTOR`` of the paper's on both (a law that misses the paper by
    10x says something about the law, not the plant). ``best`` is the variant closer on more
    usable discriminating figures (None if there are none or it is a tie); ``scores`` the mean
    err per variant over every figure, for information."""
    figures = []
    for (s, c, key), paper in PAPER.items():
        ours = {p: summaries[(p, "gs")][s][c][key] for p in PLANTS}
        err = {p: abs(math.log(v / paper)) if v and v > 0 else math.inf for p, v in ours.items()}
        vals = [v for v in ours.values() if v is not None and v > 0]
        spread = (max(vals) / min(vals) - 1.0) if len(vals) == len(PLANTS) else math.inf
        usable = all(e <= math.log(FIT_FACTOR) for e in err.values())
        figures.append(
            {
                "figure": (s, c, key),
                "paper": paper,
                "ours": ours,
                "err": err,
                "discriminates": spread > FIT_SPREAD,
                "usable": usable,
                "closer": min(err, key=err.__getitem__),
            }
        )
    votes = dict.fromkeys(PLANTS, 0)
    for f in figures:
        if f["usable"] and f["discriminates"]:
            votes[f["closer"]] += 1
    ranked = sorted(votes.items(), key=lambda kv: -kv[1])
    best = ranked[0][0] if ranked[0][1] > ranked[1][1] else None
    scores = {p: float(np.mean([f["err"][p] for f in figures])) for p in PLANTS}
    return {"figures": figures, "votes": votes, "best": best, "scores": scores}


# -- sampling study ----------------------------------------------------------------------------


def _sampling_summaries(doc: Mapping[str, Any]) -> dict[float, dict]:
    """{step: {(plant, "gs"): {scenario: {controller: metrics}}}} of a sampling.json."""
    by_step: dict[float, dict] = {}
    for run in doc["runs"]:
        key = (run["plant"], "gs")
        per = by_step.setdefault(run["step"], {})
        metrics = run["metrics"] or {}
        per.setdefault(key, {}).setdefault(run["scenario"], {})[run["controller"]] = {
            k: metrics.get(k)
            for k in ("max_deg", "mean_deg", "std_deg", "max_abs_u", "mean_abs_du", "chattering_v")
        }
    return by_step


def sampling_markdown(doc: Mapping[str, Any]) -> str:
    """``results/sampling.md``: M_e, mu_e and the chattering index of every loop at each
    communication step (same gains), what 1 kHz costs, and the step-dependent criteria."""
    by_step = _sampling_summaries(doc)
    steps = sorted(by_step, reverse=True)
    stop = doc["meta"].get("sampling_stop")
    out = [
        "# Sampling study: what the 1 kHz communication step costs each law\n",
        f"Every loop in Gauss-Seidel order at h = {', '.join(f'{h:g}' for h in steps)} s, the same "
        f"gains, 0-{stop:g} s (generated by `ehss reproduce --sampling`). cost of 1 kHz = M_e at "
        f"{max(steps):g} s / M_e at {min(steps):g} s.\n",
    ]
    for p in PLANTS:
        for s in SCENARIOS:
            head = ["Controller"]
            head += [f"M_e [deg] h={h:g}" for h in steps]
            head += [f"mu_e [deg] h={h:g}" for h in steps]
            head += [f"chattering [V] h={h:g}" for h in steps]
            head.append("cost of 1 kHz")
            lines = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
            for c in CONTROLLERS:
                row = [LABELS[c]]
                for key in ("max_deg", "mean_deg", "chattering_v"):
                    row += [fmt(by_step[h][(p, "gs")][s][c][key]) for h in steps]
                hi = by_step[max(steps)][(p, "gs")][s][c]["max_deg"]
                lo = by_step[min(steps)][(p, "gs")][s][c]["max_deg"]
                row.append(f"{hi / lo:.2f}" if hi is not None and lo else "n/a")
                lines.append("| " + " | ".join(row) + " |")
            out.append(f"## {TRAJECTORY[s]}, {PLANT_LABEL[p]}\n\n" + "\n".join(lines) + "\n")
    out.append("## The criteria that depend on the step, at each step\n")
    crit: dict[str, list[str]] = {}
    for h in steps:
        for chk in step_checks(by_step[h]):
            crit.setdefault(chk.criterion, []).append(
                f"h={h:g}: {'met' if chk.met else 'NOT met'} ({chk.detail})"
            )
    for criterion, states in crit.items():
        out.append(f"- {criterion}\n" + "\n".join(f"  - {s}" for s in states))
    out.append("")
    return "\n".join(out)


# -- figures -----------------------------------------------------------------------------------


def _disturbance(scenario: str) -> dict[str, float]:
    """d1, d2 amplitudes and frequency of eq. (61) as the packages bind them (ssp/packages.toml
    over the plant's defaults)."""
    from ehss.components.packages import load_table
    from fmu_support.params import defaults
    from plant_fmu.parameters import PLANT_PARAMETERS

    values = defaults(PLANT_PARAMETERS) | load_table()["scenarios"][scenario].get("plant", {})
    return {k: float(values[k]) for k in ("d1_amplitude", "d2_amplitude", "d_frequency")}


FIGURES = {  # file stem -> (paper figure, scenario, what)
    "fig3_tracking_slow": (3, "slow", "tracking"),
    "fig4_errors_slow": (4, "slow", "errors"),
    "fig5_disturbances_slow": (5, "slow", "disturbances"),
    "fig6_weights_slow": (6, "slow", "weights"),
    "fig7_inputs_slow": (7, "slow", "inputs"),
    "fig8_tracking_fast": (8, "fast", "tracking"),
    "fig9_errors_fast": (9, "fast", "errors"),
}
WEIGHTS = ("f1", "df1", "f2", "g2", "G1", "G2")


def _figure(kind: str, runs: Mapping[str, Mapping[str, np.ndarray]], scenario: str, title: str):
    from matplotlib import pyplot as plt

    if kind == "tracking":
        fig, axes = plt.subplots(2, 1, figsize=(9, 7))
        first = next(iter(runs.values()))
        t, ref = first["time"], first["ctrl.theta_ref"]
        period = 2 * math.pi / (math.pi / 2 if scenario == "slow" else 2 * math.pi)
        window = (t > 1.0) & (t < 1.0 + period)
        peak = t[window][np.argmax(ref[window])] if window.any() else t[len(t) // 2]
        zoom = (t >= peak - period / 10) & (t <= peak + period / 10)
        for ax, sel in ((axes[0], slice(None)), (axes[1], zoom)):
            ax.plot(t[sel], ref[sel], "k-", lw=2.0, label="reference x1d")
            for c, cols in runs.items():
                ax.plot(cols["time"][sel], cols["plant.theta"][sel], "--", lw=1.2, label=SHORT[c])
            ax.set_ylabel("theta [rad]")
            ax.grid(True, alpha=0.3)
        axes[0].legend(loc="upper right", ncol=5, fontsize=8)
        axes[1].set_title("zoom around the first peak", fontsize=9)
        axes[1].set_xlabel("time [s]")
    elif kind in ("errors", "inputs"):
        fig, axes = plt.subplots(len(runs), 1, figsize=(9, 2.1 * len(runs) + 1), sharex=True)
        for ax, (c, cols) in zip(np.atleast_1d(axes), runs.items(), strict=True):
            if kind == "errors":
                e = np.degrees(cols["ctrl.e1"])
                ax.plot(cols["time"], e, lw=0.8)
                ax.set_ylabel("e1 [deg]")
                ax.set_title(f"{SHORT[c]}: M_e {fmt(float(np.max(np.abs(e))))} deg", fontsize=9)
            else:
                ax.plot(cols["time"], cols["ctrl.u"], lw=0.8)
                ax.set_ylabel("u [V]")
                ax.set_title(SHORT[c], fontsize=9)
            ax.grid(True, alpha=0.3)
        np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    elif kind == "disturbances":
        cols = runs["arc"]
        d = _disturbance(scenario)
        t = cols["time"]
        fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for ax, name, amp, unit in (
            (axes[0], "d1", d["d1_amplitude"], "rad/s2"),
            (axes[1], "d2", d["d2_amplitude"], "rad/s3"),
        ):
            ax.plot(t, cols[f"ctrl.{name}_hat"], lw=1.0, label=f"{name} estimate (ARC)")
            ax.plot(t, amp * np.sin(d["d_frequency"] * t), "k--", lw=1.0, label=f"injected {name}")
            ax.set_ylabel(f"{name} [{unit}]")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize=8)
        axes[-1].set_xlabel("time [s]")
    else:  # weights
        cols = runs["arc"]
        fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
        for ax, name in zip(axes.ravel(), WEIGHTS, strict=True):
            ax.plot(cols["time"], cols[f"ctrl.W_{name}_norm"], lw=1.0)
            ax.set_title(f"||W_{name}||", fontsize=9)
            ax.grid(True, alpha=0.3)
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def write_figures(outcomes: Mapping[Task, Outcome], folder: Path, stop: float) -> list[Path]:
    """The paper's Figs. 3-9 from the GS 1 kHz runs: ``folder/*.png`` for the true-friction
    plant, ``folder/smooth_friction/*.png`` for the smoothed one. A figure whose runs did not
    complete is left out."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    from ehss.files.atomic import atomic_path

    written = []
    for p in PLANTS:
        where = Path(folder) / ("" if p == "true" else "smooth_friction")
        for stem, (no, s, kind) in FIGURES.items():
            wanted = ("arc",) if kind in ("disturbances", "weights") else CONTROLLERS
            runs = {}
            for c in wanted:
                o = outcomes.get(Task(c, s, p, "gs", STEP, stop))
                if o is not None and o.columns is not None:
                    runs[c] = o.columns
            if len(runs) != len(wanted):
                continue
            title = f"Fig. {no} ({kind}), {TRAJECTORY[s]}, plant {PLANT_LABEL[p]}, h = 1 ms, GS"
            fig = _figure(kind, runs, s, title)
            target = where / f"{stem}.png"
            try:
                with atomic_path(target) as tmp:
                    fig.savefig(tmp, format="png", dpi=80)
            finally:
                plt.close(fig)
            written.append(target)
    return written


# -- docs/results.md ---------------------------------------------------------------------------


__all__ = [
    "Check",
    "PAPER",
    "SAMPLING_STEPS",
    "SUMMARY_FILES",
    "check_list",
    "plant_fit",
    "sampling_markdown",
    "step_checks",
    "tables_markdown",
    "write_figures",
]
