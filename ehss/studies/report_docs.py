"""``docs/results.md``: the report of the reproduction, generated from the runs.

The prose around the numbers is written here; every number, every met / NOT met and every
reading of the evidence (which plant variant fits, what the step and the loop delay cost) is
computed from the runs each time, so one command regenerates the whole page:
``.venv/bin/ehss reproduce --out results --sampling --docs docs``.
"""

from __future__ import annotations

import math
import re
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from controller_fmu.arc_parameters import ETA2_RBF_SMC
from ehss.files.atomic import write_text
from ehss.studies.report import (
    ARC_BOUNDS,
    CONTROLLERS,
    FIGURES,
    FIT_FACTOR,
    FIT_SPREAD,
    INDEXES,
    LABELS,
    PLANT_LABEL,
    PLANTS,
    SCENARIOS,
    Check,
    Summaries,
    _sampling_summaries,
    fmt,
    plant_fit,
    sampling_markdown,
    step_checks,
    tables_body,
    u_max,
)
from ehss.studies.sweep_spread import SpreadUse, range_text
from ehss.studies.sweep_spread import markdown as spread_markdown

DOCS = Path(__file__).resolve().parents[2] / "docs"
# a section that states a measured cost: "measured", a figure in deg or V, or an M_e
COSTED = re.compile(r"[Mm]easur|\d\s*(deg|V)\b|M_e")
COMMAND = ".venv/bin/ehss reproduce --out results --sampling --docs docs"


def _anchor(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def deviation_sections(docs: Path = DOCS) -> list[tuple[str, str, str, bool]]:
    """(file, group, heading, measured) of every ``###`` reading in docs/deviations.md and the
    ``docs/_fragments/*-deviations.md`` not merged into it yet; ``measured`` when the section
    states a measured cost of its own (``COSTED``)."""
    files = [docs / "deviations.md", *sorted((docs / "_fragments").glob("*deviations.md"))]
    found = []
    for path in files:
        if not path.is_file():
            continue
        rel = path.relative_to(docs).as_posix()
        group, heading, body = "", None, []
        for line in [*path.read_text(encoding="utf-8").splitlines(), "## (end)"]:
            if line.startswith(("## ", "### ")):
                if heading is not None:
                    found.append((rel, group, heading, bool(COSTED.search("\n".join(body)))))
                heading, body = None, []
                if line.startswith("## "):
                    group = line[3:].strip()
                else:
                    heading = line[4:].strip()
            else:
                body.append(line)
    return found


def _get(summaries: Summaries, plant: str, order: str, s: str, c: str, key: str) -> float:
    value = summaries[(plant, order)][s][c][key]
    return math.nan if value is None else float(value)


def _fit_section(summaries: Summaries) -> str:
    fit = plant_fit(summaries)
    rows = [
        "| Known figure | Paper | "
        + " | ".join(f"ours, {PLANT_LABEL[p]}" for p in PLANTS)
        + " | discriminates | usable |",
        "|---|---:|" + "---:|" * len(PLANTS) + "---|---|",
    ]
    for f in fit["figures"]:
        s, c, key = f["figure"]
        cells = [f"{fmt(f['ours'][p])} ({f['ours'][p] / f['paper']:.2f} x)" for p in PLANTS]
        rows.append(
            f"| {s} {LABELS[c]} {INDEXES[key]} | {f['paper']} | "
            + " | ".join(cells)
            + f" | {'yes' if f['discriminates'] else 'no'} | {'yes' if f['usable'] else 'no'} |"
        )
    used = [f for f in fit["figures"] if f["usable"] and f["discriminates"]]
    named = "; ".join(
        f"{f['figure'][0]} {LABELS[f['figure'][1]]} {INDEXES[f['figure'][2]]} closer on "
        f"{PLANT_LABEL[f['closer']]}"
        for f in used
    )
    if fit["best"] is not None:
        verdict = (
            f"The paper's figures fit the **{PLANT_LABEL[fit['best']]}** plant better, on the "
            f"evidence of {len(used)} usable figure(s) that tell the variants apart: {named}."
            + (" Weak evidence: a single figure." if len(used) == 1 else "")
        )
    elif used:
        verdict = f"The usable figures that tell the variants apart split evenly: {named}."
    else:
        verdict = (
            "None of the paper's known figures tells the two plant variants apart at the "
            "precision we reproduce them: the paper's figures fit **neither variant better**."
        )
    return (
        f"{verdict}\n\nA known figure *discriminates* when our two variants differ by more than "
        f"{FIT_SPREAD:.0%} on it, and is *usable* when ours is within a factor {FIT_FACTOR:g} of "
        "the "
        "paper's on both variants (a law that misses the paper by 10x speaks about the law, not "
        "the plant). The PID's figures depend on the plant and a fixed linear law only (no "
        "model, no adaptation), so where they are usable they check the plant itself. Mean "
        "|ln(ours / paper)| over all known figures, for information: "
        + ", ".join(f"{fit['scores'][p]:.3f} ({PLANT_LABEL[p]})" for p in PLANTS)
        + ".\n\n"
        + "\n".join(rows)
        + "\n"
    )


def _evidence(sampling: Mapping[str, Any] | None) -> dict[str, str]:
    """criterion -> the steps of the sampling study at which it holds (or that it holds at
    none of them)."""
    if sampling is None:
        return {}
    by_step = _sampling_summaries(sampling)
    held: dict[str, list[float]] = {}
    for h in sorted(by_step, reverse=True):
        for chk in step_checks(by_step[h]):
            held.setdefault(chk.criterion, [])
            if chk.met:
                held[chk.criterion].append(h)
    steps = ", ".join(f"{h:g}" for h in sorted(by_step, reverse=True))
    stop = sampling["meta"].get("sampling_stop")
    out = {}
    for crit, hs in held.items():
        if hs:
            out[crit] = (
                f"sampling study (0-{stop:g} s): holds at h = {', '.join(f'{h:g}' for h in hs)} s; "
                f"the coarsest step at which it holds is {max(hs):g} s"
            )
        else:
            out[crit] = (
                f"sampling study (0-{stop:g} s): holds at none of h = {steps} s with the same "
                "gains; gains bound by the step (eta2 <= 1/(4h) of a sampled reaching law) are not "
                "rescaled here, see docs/studies.md, 'ARC: smaller steps', which rescales them"
            )
    return out


def _checks_section(checks: Sequence[Check], sampling: Mapping[str, Any] | None) -> str:
    evidence = _evidence(sampling)
    lines = []
    for chk in checks:
        lines.append(chk.line())
        if not chk.met and chk.criterion in evidence:
            lines.append(f"  - why / by how much: {evidence[chk.criterion]}")
    return "\n".join(lines) + "\n"


def _deviation_section(summaries: Summaries, sampling: Mapping[str, Any] | None) -> str:
    limit = u_max()
    top = max(
        _get(summaries, p, "gs", s, c, "max_abs_u")
        for p in PLANTS
        for s in SCENARIOS
        for c in CONTROLLERS
    )
    at_limit = [
        f"{c} {s} c_f={PLANTS[p]:g}"
        for p in PLANTS
        for s in SCENARIOS
        for c in CONTROLLERS
        if _get(summaries, p, "gs", s, c, "max_abs_u") >= limit * (1 - 1e-9)
    ]
    fric = []
    for c in CONTROLLERS:
        r = [
            _get(summaries, "true", "gs", s, c, "max_deg")
            / _get(summaries, "smooth", "gs", s, c, "max_deg")
            for s in SCENARIOS
        ]
        fric.append(f"{LABELS[c]} x{min(r):.2f}-{max(r):.2f}")
    delay = []
    for c in CONTROLLERS:
        r = [
            _get(summaries, p, "jacobi", s, c, "max_deg")
            / _get(summaries, p, "gs", s, c, "max_deg")
            for p in PLANTS
            for s in SCENARIOS
        ]
        delay.append(f"{LABELS[c]} x{min(r):.2f}-{max(r):.2f}")
    if sampling is not None:
        by_step = _sampling_summaries(sampling)
        hi, lo = max(by_step), min(by_step)
        step_cost = []
        for c in CONTROLLERS:
            r = [
                _get(by_step[hi], p, "gs", s, c, "max_deg")
                / _get(by_step[lo], p, "gs", s, c, "max_deg")
                for p in PLANTS
                for s in SCENARIOS
            ]
            step_cost.append(f"{LABELS[c]} x{min(r):.2f}-{max(r):.2f}")
        step_text = f"M_e at {hi:g} s / M_e at {lo:g} s: " + ", ".join(step_cost)
    else:
        step_text = "not measured in this run (run with --sampling)"
    rows = [
        "| Reading or deviation | Where | What it costs (measured by this reproduction) |",
        "|---|---|---|",
        "| Plant friction not stated: both c_f = 0 (sgn, eq. (3)) and c_f = 100 (tanh, eq. (4)) "
        "are run | [deviations.md](deviations.md#the-friction-the-papers-figures-were-made-with) | "
        f"M_e c_f = 0 / M_e c_f = 100: {', '.join(fric)} |",
        "| Simulation step not stated: 1 kHz sampled-data loop, Gauss-Seidel (no loop delay) | "
        "[deviations.md](deviations.md#sampling-1-khz-gauss-seidel-by-default) | "
        f"{step_text}; one step of loop delay (Jacobi / GS): {', '.join(delay)} |",
        f"| Valve saturation u_max = {limit:g} V (the paper gives none) | "
        "[deviations.md](deviations.md#valve-saturation-10-v) | "
        + (
            f"none: the largest abs(u) is {fmt(top)} V, no run reaches the limit |"
            if not at_limit
            else f"runs reaching the limit: {', '.join(at_limit)} |"
        ),
    ]
    for rel, group, heading, measured in deviation_sections():
        if heading.startswith(("The friction the paper", "Valve saturation", "Sampling: ")):
            continue
        link = f"[{rel}]({rel}#{_anchor(heading)})"
        cost = (
            "stated in the section, measured by the law's author (not rerun here)"
            if measured
            else "no cost stated: a reading with no measured alternative"
        )
        rows.append(f"| {group.split(' (')[0].split(' —')[0]}: {heading} | {link} | {cost} |")
    return (
        "Every reading of the paper we made is in [docs/deviations.md](deviations.md). "
        "The first three rows are "
        "costed here, from this reproduction's runs; the controller-internal readings are costed "
        "where their sections say so (A/B runs of each reading against the printed form are not "
        "part of `ehss reproduce`).\n\n" + "\n".join(rows) + "\n"
    )


def _rbf_smc_section(summaries: Summaries) -> str:
    """The RBF-SMC against the PID in Gauss-Seidel order: by how much, and why."""
    rows = ["| case | RBF-SMC M_e [deg] | PID M_e [deg] | RBF-SMC / PID |", "|---|---:|---:|---:|"]
    ahead = []
    for p in PLANTS:
        for s in SCENARIOS:
            rbf = _get(summaries, p, "gs", s, "rbf_smc", "max_deg")
            pid = _get(summaries, p, "gs", s, "pid", "max_deg")
            rows.append(f"| {s} c_f={PLANTS[p]:g} | {fmt(rbf)} | {fmt(pid)} | {rbf / pid:.2f} |")
            if pid < rbf:
                ahead.append(f"{s} c_f={PLANTS[p]:g} by {(rbf / pid - 1.0):.0%}")
    if not ahead:
        verdict = "The RBF-SMC is ahead of the PID on every case, the paper's order."
    else:
        rest = "" if len(ahead) == len(rows) - 2 else "; the RBF-SMC is ahead on the other cases"
        verdict = f"The PID still beats the RBF-SMC on {', '.join(ahead)}{rest}."
    return (
        f"{verdict}\n\n" + "\n".join(rows) + "\n\n"
        "Why the RBF-SMC is at tenths of a degree at 1 kHz "
        "([deviations.md](deviations.md#rbf-smc-the-configuration)): without "
        "observers, d1 and d2 of (61) reach its sliding variable unopposed, and d1 twice over: the "
        "law's pressure feedback (lambda + k)(x3 + f1_hat - x1d'') lacks d1_hat, so it pushes back "
        "on the very pressure the load needs against d1, (lambda + k) delta1 = 1.7e6 rad/s3 beside "
        "d2's 1e6. Only the reaching gain eta2 opposes them, e1 ~ ((lambda + k) delta1 + delta2) / "
        f"(eta2 lambda k), and at 1 kHz eta2 is held at {ETA2_RBF_SMC:g} by the sampled loop's "
        "margins (the "
        "printed 4.1e4 chatters from about 6000 on). The PID has no such pressure term and meets "
        "the same disturbances with its fixed gains alone. The paper's 0.0358 deg would need eta2 "
        "near 3e4.\n"
    )


def _figures_section() -> str:
    out = []
    for p in PLANTS:
        sub = "" if p == "true" else "smooth_friction/"
        out.append(f"### Plant {PLANT_LABEL[p]}\n")
        for stem, (no, s, kind) in FIGURES.items():
            out.append(
                f"Fig. {no}, {kind}, {s}:\n\n![Fig. {no} {kind} {s} {p}](figures/{sub}{stem}.png)\n"
            )
    return "\n".join(out)


def results_markdown(
    summaries: Summaries,
    checks: Sequence[Check],
    jacobi_checks: Sequence[Check],
    meta: Mapping[str, Any],
    sampling: Mapping[str, Any] | None,
    spread: SpreadUse | None = None,
) -> str:
    """The text of docs/results.md; ``spread``: the numerical-noise ensemble's ranges
    (ehss.sweep_spread), if any."""
    stop = float(meta.get("stop", 20.0))
    met = sum(c.met for c in checks)
    spread = spread or SpreadUse(None, "no ensemble given", {})
    ranges = spread.ranges
    command = COMMAND + (f" --spread {spread.doc['sweep']['folder']}" if spread.doc else "")
    arc_text = ", ".join(
        f"{s} c_f={PLANTS[p]:g}: "
        + range_text(
            _get(summaries, p, "gs", s, "arc", "max_deg"),
            ranges.get((p, "gs"), {}).get(s, {}).get("arc", {}).get("max_deg"),
        )
        + f" deg (bound {b})"
        for (p, s), b in ARC_BOUNDS.items()
    )
    sampling_text = (
        sampling_markdown(sampling).replace("\n## ", "\n### ").split("\n", 1)[1]
        if sampling is not None
        else "Not run (`ehss reproduce --sampling`).\n"
    )
    samp_meta = (sampling or {}).get("meta", {})
    wall = (
        f"`ehss reproduce` ran {meta.get('runs')} runs in "
        f"**{meta.get('wall_time_s', math.nan):.0f} s** wall time on {meta.get('jobs')} worker "
        f"processes ({meta.get('cpu_count')} cores; the runs "
        f"themselves summed to {meta.get('run_time_sum_s', math.nan):.0f} s; load average "
        f"{meta.get('load_average')} when it started), after set-up and `ehss build`, "
        + (
            "the sampling study included."
            if meta.get("sampling")
            else "without the sampling study."
        )
    )
    if sampling is not None and samp_meta.get("date") != meta.get("date"):
        wall += (
            f" The sampling study shown is from an earlier run ({samp_meta.get('date')}, commit "
            f"{samp_meta.get('commit')}): with it, {samp_meta.get('runs')} runs took "
            f"{samp_meta.get('wall_time_s', math.nan):.0f} s (load average "
            f"{samp_meta.get('load_average')} when it started)."
        )
    return f"""# Results: the reproduction of section 5

Generated by `{command}` (text in `ehss/studies/report_docs.py`, every number from the runs; add
`--report-only` to rewrite it from the JSON files in `results/` without running); do not edit
by hand. Run of {meta.get("date")}, commit `{meta.get("commit")}`: the numbers belong to that
commit's controllers.

Every loop is one SSP package (`fmus/<controller>_<scenario>.ssp`) run by our fmpy master
(`ehss/cosim/master.py`) at h = 1 ms over 0-{stop:g} s, with the package's parameter set and the
plant override `c_f` = 0 (true sgn friction) or 100 (smoothed). Metrics: eqs. (62)-(64) of |e1| in
degrees over every 1 ms sample; max |u|; mean |du| per step; the chattering index mean
|u[k+1] - 2 u[k] + u[k-1]|. The result files are `results/summary.json` (c_f = 0, Gauss-Seidel),
`results/summary_smooth_friction.json` (c_f = 100), `results/summary_jacobi.json`,
`results/summary_smooth_friction_jacobi.json`, `results/runs.json`, `results/tables.md`,
`results/sampling.md` and `results/figures/`.

## In short

{met} of {len(checks)} acceptance criteria met at 1 kHz in Gauss-Seidel order (the list is
below, with the numbers). ARC M_e: {arc_text}.

## Which plant variant the paper's figures fit

{_fit_section(summaries)}
## Tables 3 and 4, both orders, and the check lists

The paper column holds the figures section 5.2 prints in its text; the rest of Tables 3-4 is not
in our copy (n/a). ratio = ours / paper.

{tables_body(summaries, checks, jacobi_checks, stop, ranges)}
## Acceptance check list, with the evidence where a criterion is not met

{_checks_section(checks, sampling)}
## Sensitivity to numerical noise

{spread_markdown(spread.doc, spread.why_not)}
## The RBF-SMC against the PID (Gauss-Seidel, 1 kHz)

{_rbf_smc_section(summaries)}
## Deviations from the printed paper and what each costs

{_deviation_section(summaries, sampling)}
## Sampling study

Same gains, communication steps 1, 0.5 and 0.1 ms, Gauss-Seidel order, measured on the
samples at whole milliseconds so that the figures compare with the 1 kHz ones.

{sampling_text}
## Figures (Gauss-Seidel, 1 kHz)

{_figures_section()}
## Wall time

{wall}
"""


def write_docs(
    docs: Path,
    out: Path,
    summaries: Summaries,
    checks: Sequence[Check],
    jacobi_checks: Sequence[Check],
    meta: Mapping[str, Any],
    sampling: Mapping[str, Any] | None,
    spread: SpreadUse | None = None,
) -> list[Path]:
    """Copy the figures into ``docs/figures/`` and write ``docs/results.md`` (``spread``: the
    ehss.studies.sweep_spread.SpreadUse of the run)."""
    written = []
    src = Path(out) / "figures"
    dest = Path(docs) / "figures"
    for png in sorted(src.rglob("*.png")):
        target = dest / png.relative_to(src)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(png, target)
        written.append(target)
    text = results_markdown(summaries, checks, jacobi_checks, meta, sampling, spread)
    written.append(write_text(text, Path(docs) / "results.md"))
    return written
