"""The spread of the reproduction's figures over a numerical-noise ensemble.

A grid sweep (ehss.studies.sweep_grid) such as ``ssp/sweeps/sensitivity.toml`` runs every loop
of the reproduction (controller, trajectory, plant ``c_f``, master order) on a few *members*
that differ only where the physics does not: the plant integrator's ``rel_tol`` and a last-bit
perturbation of ``theta0``. Per loop and metric the spread is the min and max over the members
and the relative spread (max - min) / min; a spread over ``SPREAD_FLAG`` marks a figure that
last-bit differences decide. The reproduction (ehss.studies.reproduce, ``--spread``) then
prints such a figure as its range and judges the acceptance criteria at the range's worst end
(ehss.studies.report).

Everything here is computed from the sweep's ``samples.csv`` and ``spec.json``: ``spread_doc``
is the document the reproduction keeps as ``spread.json``; ``ranges`` and ``ends`` turn it into
the ranges of Tables 3-4; ``markdown`` is the section of docs/results.md.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from ehss.studies.figure_text import range_text
from ehss.studies.sweep_grid_report import ORDER_LABELS, _label
from ehss.studies.sweep_spec import SweepSpec
from ehss.studies.tasks import CONTROLLERS, ORDERS, PLANTS, SCENARIOS

SPREAD_FLAG = 0.02  # a relative spread above this is a figure that numerical noise decides
# reproduction metric -> sweep column (the sweep does not record mean |du|)
METRICS = {
    "max_deg": "M_e_deg",
    "mean_deg": "mu_e_deg",
    "std_deg": "sigma_e_deg",
    "max_abs_u": "max_abs_u",
    "chattering_v": "chattering_v",
}
METRIC_LABELS = {
    "max_deg": "M_e [deg]",
    "mean_deg": "mu_e [deg]",
    "std_deg": "sigma_e [deg]",
    "max_abs_u": "max abs u [V]",
    "chattering_v": "chattering [V]",
}
TOLERANCE = "rel_tol"  # the plant integrator's tolerance, for ``convergence``
SHORT = {m: label.rsplit(" [", 1)[0] for m, label in METRIC_LABELS.items()}
CASE = "c_f"  # the plant parameter that tells the reproduction's plants apart (PLANTS)
PLANT_OF = {c_f: plant for plant, c_f in PLANTS.items()}
SPREAD_FILE = "spread.json"

# (plant, order, scenario, controller) -> metric -> spread record
Spreads = dict[tuple[str, str, str, str], dict[str, dict[str, Any]]]
# (plant, order) -> scenario -> controller -> metric -> (low, high): a summaries' shape
Ranges = dict[tuple[str, str], dict[str, dict[str, dict[str, tuple[float, float]]]]]


class SpreadUse(NamedTuple):
    """What the reproduction does with a spread document: ``doc`` (None: no ensemble),
    ``why_not`` (None: it applies) and the ``ranges`` it applies (empty when it does not)."""

    doc: dict[str, Any] | None
    why_not: str | None
    ranges: Ranges


class SpreadError(ValueError):
    """A sweep that gives no spread of the reproduction's loops, with one line why."""


def relative_spread(low: float, high: float) -> float:
    """(high - low) / low; 0 for equal ends, inf for a non-finite end or a range from <= 0."""
    if not (math.isfinite(low) and math.isfinite(high)):
        return math.inf
    if high == low:
        return 0.0
    return (high - low) / low if low > 0 else math.inf


def flagged(record: Mapping[str, Any]) -> bool:
    """Whether a spread record (``spreads``) spreads by more than ``SPREAD_FLAG``."""
    return not relative_spread(record["low"], record["high"]) <= SPREAD_FLAG


def member_label(row: Mapping[str, Any], parameters: Sequence[str]) -> str:
    """A member of the ensemble by its parameters, e.g. ``rel_tol 1e-08, theta0 0``."""
    return ", ".join(f"{name} {row[name]:g}" for name in parameters)


def members(spec: SweepSpec) -> tuple[str, ...]:
    """The parameters the members differ in: the grid's, but ``CASE``."""
    from ehss.studies.sweep_grid import grid_parameters

    return tuple(p for p in grid_parameters(spec.grid) if p != CASE)


def spreads(rows: Sequence[Mapping[str, Any]], spec: SweepSpec) -> Spreads:
    """Per loop and metric the spread over the members that have run: ``low``, ``high``,
    ``relative``, ``members`` (how many), ``at_low`` / ``at_high`` (which member), and ``bad``
    (members that did not end ``ok``). A loop is (plant of ``PLANTS`` by ``c_f``, order,
    scenario, controller); rows of a ``c_f`` that is not one of the reproduction's are left
    out. A NaN metric (a run that failed before any row) makes the range NaN."""
    if CASE not in (p for b in spec.grid for a in b.axes for p in a.parameters):
        raise SpreadError(f"{spec.source or spec.name}: a spread needs a grid over {CASE}")
    names = members(spec)
    groups: dict[tuple[str, str, str, str], list[Mapping[str, Any]]] = {}
    for r in rows:
        plant = PLANT_OF.get(float(r[CASE]))
        if plant is not None:
            groups.setdefault((plant, r["order"], r["scenario"], r["loop"]), []).append(r)
    out: Spreads = {}
    for key, group in groups.items():
        bad = [member_label(r, names) for r in group if r["status"] != "ok"]
        per: dict[str, dict[str, Any]] = {}
        for metric, column in METRICS.items():
            values = [(float(r[column]), member_label(r, names)) for r in group]
            if any(math.isnan(v) for v, _ in values):
                lo = hi = (math.nan, "a member without rows")
            else:
                lo, hi = min(values), max(values)
            per[metric] = {
                "low": lo[0],
                "high": hi[0],
                "relative": relative_spread(lo[0], hi[0]),
                "members": len(group),
                "at_low": lo[1],
                "at_high": hi[1],
                "bad": bad,
            }
        out[key] = per
    return out


def convergence(rows: Sequence[Mapping[str, Any]], spec: SweepSpec) -> list[dict[str, Any]]:
    """Where the metrics stop moving with the plant's ``rel_tol``: per tolerance of the
    members (the other member parameters at their defaults) and metric, the largest relative
    distance ``|v / v_tight - 1|`` of any loop from its value at the tightest tolerance
    (``worst``) and which loop it is (``where``); empty when the members do not vary
    ``rel_tol``."""
    from fmu_support.params import defaults
    from plant_fmu.parameters import PLANT_PARAMETERS

    if TOLERANCE not in members(spec):
        return []
    nominal = defaults(PLANT_PARAMETERS)
    others = [p for p in members(spec) if p != TOLERANCE]
    plain = [
        r for r in rows if all(r[p] == nominal[p] for p in others) and float(r[CASE]) in PLANT_OF
    ]
    if not plain:
        return []
    tight = min(float(r[TOLERANCE]) for r in plain)
    key = ("loop", "scenario", "order", CASE)
    ref = {tuple(r[k] for k in key): r for r in plain if float(r[TOLERANCE]) == tight}
    out = []
    for tol in sorted({float(r[TOLERANCE]) for r in plain}, reverse=True):
        worst, where, runs = dict.fromkeys(METRICS, 0.0), dict.fromkeys(METRICS, "-"), 0
        for r in plain:
            base = ref.get(tuple(r[k] for k in key))
            if float(r[TOLERANCE]) != tol or base is None:
                continue
            runs += 1
            for metric, column in METRICS.items():
                a, b = float(r[column]), float(base[column])
                d = 0.0 if a == b else (abs(a / b - 1.0) if b != 0 else math.inf)
                d = math.inf if math.isnan(d) else d
                if d > worst[metric]:
                    worst[metric] = d
                    where[metric] = (
                        f"{_label(r['loop'])} {r['scenario']} c_f={float(r[CASE]):g} "
                        f"{ORDER_LABELS.get(r['order'], r['order'])}"
                    )
        out.append({"rel_tol": tol, "runs": runs, "worst": worst, "where": where})
    return out


def expected_members(spec: SweepSpec) -> int:
    """Members per loop in the full ensemble: the grid's plants that share a ``c_f``."""
    per = {}
    for point in spec.points:
        c_f = next((v for name, _, v in point if name == CASE), None)
        per[c_f] = per.get(c_f, 0) + 1
    return max(per.values(), default=0)


def _finite(value: float) -> float | str:
    return value if math.isfinite(value) else str(value)


def spread_doc(folder: Path) -> dict[str, Any]:
    """The spread document of the sweep in ``folder`` (its ``spec.json`` and ``samples.csv``):
    ``sweep`` (name, source, stop, step, runs done of the total, members per loop, the
    packages' sha256) and ``spreads`` (one record per loop and metric, JSON-safe)."""
    from ehss.studies.sweep import SPEC_FILE, TABLE, read_table, sorted_rows, sweep_folder

    folder = Path(folder)
    if not ((folder / SPEC_FILE).is_file() and (folder / TABLE).is_file()):
        raise SpreadError(f"--spread {folder}: no sweep there ({SPEC_FILE} and {TABLE})")
    meta = sweep_folder(folder)
    assert meta is not None  # it has a spec.json
    spec = _spec_of(meta, str(folder / "spec.json"))
    rows = sorted_rows(read_table(folder / TABLE), spec)
    if not rows:
        raise SpreadError(f"{folder / TABLE}: no run done yet")
    total = spec.samples * len(spec.loops) * len(spec.scenarios) * len(spec.orders)
    records = []
    for (plant, order, scen, loop), per in spreads(rows, spec).items():
        for metric, rec in per.items():
            records.append(
                {
                    "plant": plant,
                    "order": order,
                    "scenario": scen,
                    "controller": loop,
                    "metric": metric,
                    **{k: _finite(v) if isinstance(v, float) else v for k, v in rec.items()},
                }
            )
    return {
        "sweep": {
            "name": spec.name,
            "folder": str(folder),
            "stop": spec.stop,
            "step": spec.step,
            "runs": len(rows),
            "total": total,
            "members": expected_members(spec),
            "parameters": list(members(spec)),
            "packages": meta["packages"],
        },
        "spreads": records,
        "convergence": [
            {**c, "worst": {m: _finite(v) for m, v in c["worst"].items()}}
            for c in convergence(rows, spec)
        ],
    }


def _spec_of(meta: Mapping[str, Any], source: str) -> SweepSpec:
    """The SweepSpec a sweep's ``spec.json`` records, rebuilt from its plain data (and checked
    to give the same data back)."""
    from ehss.studies.sweep_grid import Axis, GridBlock
    from ehss.studies.sweep_spec import Distribution

    doc = dict(meta["spec"])
    try:
        grid = tuple(
            GridBlock(
                b["label"],
                tuple(
                    Axis(
                        a["name"],
                        tuple(a["levels"]),
                        tuple((n, e) for n, e in a["exponents"]),
                        a["absolute"],
                        a["through"],
                    )
                    for a in b["axes"]
                ),
            )
            for b in doc["grid"]
        )
        spec = SweepSpec(
            **{
                **doc,
                "loops": tuple(doc["loops"]),
                "scenarios": tuple(doc["scenarios"]),
                "orders": tuple(doc["orders"]),
                "parameters": tuple(Distribution(**d) for d in doc["parameters"]),
                "grid": grid,
                "source": source,
            }
        )
    except (KeyError, TypeError, ValueError) as err:
        raise SpreadError(f"{source}: not the spec.json of a grid sweep ({err})") from None
    if spec.fingerprint() != json.dumps(doc, sort_keys=True):
        raise SpreadError(f"{source}: not the spec.json of a grid sweep")
    return spec


def read_doc(path: Path) -> dict[str, Any] | None:
    """A ``spread.json`` that a reproduction kept, or None when there is none."""
    path = Path(path)
    if not path.is_file():
        return None
    doc = json.loads(path.read_text(encoding="utf-8"))
    for rec in doc["spreads"]:
        for k in ("low", "high", "relative"):
            rec[k] = float(rec[k])
    for rec in doc.setdefault("convergence", []):
        rec["worst"] = {m: float(v) for m, v in rec["worst"].items()}
    return doc


def applies(doc: Mapping[str, Any] | None, meta: Mapping[str, Any]) -> str | None:
    """Why the spread ``doc`` does not belong to the reproduction ``meta`` describes (another
    horizon, step or build of the packages), or None when it does."""
    if doc is None:
        return "no ensemble given (`ehss reproduce --spread <sweep folder>`)"
    sweep = doc["sweep"]
    if sweep["stop"] is None or not math.isclose(sweep["stop"], float(meta.get("stop", 0.0))):
        return f"the ensemble ran 0-{sweep['stop']} s, the reproduction 0-{meta.get('stop')} s"
    if sweep["step"] is not None and not math.isclose(sweep["step"], float(meta.get("step", 0))):
        return f"the ensemble ran at h = {sweep['step']} s, the reproduction at {meta.get('step')}"
    ours = meta.get("packages") or {}
    other = [n for n, digest in sweep["packages"].items() if ours.get(n) != digest]
    if other:
        return f"the ensemble ran other builds of {', '.join(sorted(other))} than the reproduction"
    return None


def use(
    doc: dict[str, Any] | None, meta: Mapping[str, Any], summaries: Mapping[tuple[str, str], Any]
) -> SpreadUse:
    """The ranges of ``doc`` for the reproduction of ``meta`` and ``summaries`` (``applies``)."""
    why_not = applies(doc, meta)
    found = ranges(doc, summaries) if doc is not None and why_not is None else {}
    return SpreadUse(doc, why_not, found)


def ranges(doc: Mapping[str, Any], summaries: Mapping[tuple[str, str], Any]) -> Ranges:
    """The range of each figure that spreads by more than ``SPREAD_FLAG`` over the ensemble
    and the reproduction's own run together (its own value is one more member); a figure that
    does not is left out, as is one of a loop the ensemble has not run."""
    out: Ranges = {}
    for rec in doc["spreads"]:
        plant, order, s, c, metric = (
            rec[k] for k in ("plant", "order", "scenario", "controller", "metric")
        )
        own = summaries.get((plant, order), {}).get(s, {}).get(c, {}).get(metric)
        own = math.nan if own is None else float(own)
        lo, hi = rec["low"], rec["high"]
        if math.isnan(lo) or math.isnan(own):
            lo = hi = math.nan
        else:
            lo, hi = min(lo, own), max(hi, own)
        if not relative_spread(lo, hi) <= SPREAD_FLAG:
            out.setdefault((plant, order), {}).setdefault(s, {}).setdefault(c, {})[metric] = (
                lo,
                hi,
            )
    return out


def ends(summaries: Mapping[tuple[str, str], Any], found: Ranges | None) -> tuple[dict, dict]:
    """(low, high): two copies of ``summaries`` with each ranged figure at its low and its high
    end; a figure without a range is its own value in both."""
    low = {
        k: {s: {c: dict(m) for c, m in v.items()} for s, v in d.items()}
        for k, d in summaries.items()
    }
    high = {
        k: {s: {c: dict(m) for c, m in v.items()} for s, v in d.items()}
        for k, d in summaries.items()
    }
    for key, per_s in (found or {}).items():
        for s, per_c in per_s.items():
            for c, per_m in per_c.items():
                for metric, (lo, hi) in per_m.items():
                    if key in low and s in low[key] and c in low[key][s]:
                        low[key][s][c][metric] = lo
                        high[key][s][c][metric] = hi
    return low, high


def _percent(relative: float) -> str:
    if math.isinf(relative):
        return "inf"
    if math.isnan(relative):
        return "n/a"
    return f"{100 * relative:.2g} %" if relative < 0.1 else f"{100 * relative:.0f} %"


def spread_table(doc: Mapping[str, Any]) -> str:
    """Markdown: one line per loop the ensemble has run, one column per metric, cells
    ``min-max (spread)``, the spread in bold above ``SPREAD_FLAG``."""
    by_loop: dict[tuple[str, str, str, str], dict[str, Mapping[str, Any]]] = {}
    for rec in doc["spreads"]:
        key = (rec["plant"], rec["order"], rec["scenario"], rec["controller"])
        by_loop.setdefault(key, {})[rec["metric"]] = rec
    order = [(p, o, s, c) for o in ORDERS for p in PLANTS for s in SCENARIOS for c in CONTROLLERS]
    head = " | ".join(METRIC_LABELS[m] for m in METRICS)
    lines = [
        f"| c_f | order | trajectory | controller | members | {head} |",
        "|---:|---|---|---|---:|" + "---|" * len(METRICS),
    ]
    for key in order:
        per = by_loop.get(key)
        if per is None:
            continue
        p, o, s, c = key
        cells = []
        for metric in METRICS:
            rec = per.get(metric)
            if rec is None:
                cells.append("-")
                continue
            text = f"{range_text(None, (rec['low'], rec['high']))} ({_percent(rec['relative'])})"
            cells.append(f"**{text}**" if flagged(rec) else text)
        first = next(iter(per.values()))
        n = f"{first['members']}" + (f" ({len(first['bad'])} not ok)" if first["bad"] else "")
        lines.append(
            f"| {PLANTS[p]:g} | {ORDER_LABELS.get(o, o)} | {s} | {_label(c)} | {n} | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(lines)


def convergence_table(doc: Mapping[str, Any]) -> str:
    """Markdown: per rel_tol and metric the largest distance of any loop from the tightest
    member's value, and which loop."""
    rows = doc.get("convergence") or []
    if not rows:
        return ""
    head = " | ".join(SHORT[m] for m in METRICS)
    lines = [f"| rel_tol | runs | {head} |", "|---:|---:|" + "---|" * len(METRICS)]
    for r in rows:
        cells = [
            _percent(r["worst"][m]) + ("" if r["where"][m] == "-" else f" ({r['where'][m]})")
            for m in METRICS
        ]
        lines.append(f"| {r['rel_tol']:g} | {r['runs']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown(doc: Mapping[str, Any] | None, why_not: str | None) -> str:
    """The section of docs/results.md: what the ensemble is, the spread table, and which
    figures spread by more than ``SPREAD_FLAG`` (or why there are no ranges)."""
    if doc is None:
        return (
            f"Not measured in this run: {why_not}. The ensemble is "
            "`ehss sweep ssp/sweeps/sensitivity.toml`; Tables 3-4 then give the range of each "
            f"figure that spreads by more than {SPREAD_FLAG:.0%}.\n"
        )
    sweep = doc["sweep"]
    tight = f"rel_tol {min((c['rel_tol'] for c in doc.get('convergence') or []), default=0):g}"
    spread_of = [
        f"{PLANTS[r['plant']]:g} {ORDER_LABELS.get(r['order'], r['order'])} {r['scenario']} "
        f"{_label(r['controller'])} {SHORT[r['metric']]} "
        f"({_percent(r['relative'])}: {r['at_low']} low, {r['at_high']} high)"
        for r in doc["spreads"]
        if flagged(r)
    ]
    partial = (
        f" The ensemble is partial: {sweep['runs']} of {sweep['total']} runs."
        if sweep["runs"] < sweep["total"]
        else ""
    )
    loops = {(r["plant"], r["order"], r["scenario"], r["controller"]) for r in doc["spreads"]}
    every = len(PLANTS) * len(ORDERS) * len(SCENARIOS) * len(CONTROLLERS)
    if len(loops) < every:
        partial += (
            f" It covers {len(loops)} of the reproduction's {every} loops; the others keep "
            "their single value."
        )
    used = (
        f"Tables 3-4 and the acceptance list give the range (min-max, the reproduction's "
        f"own run included) of each figure that spreads by more than {SPREAD_FLAG:.0%} and judge "
        "each criterion at the range's worst end."
        if why_not is None
        else f"These ranges are **not** applied to Tables 3-4: {why_not}."
    )
    return (
        f"Each loop of the reproduction run again on {sweep['members']} members that differ only "
        f"in numerical noise: the plant integrator's rel_tol 1e-6 ... 1e-12 and theta0 "
        f"perturbed by 1e-12 rad (`ehss sweep ssp/sweeps/sensitivity.toml`, sweep "
        f"`{sweep['name']}`, 0-{sweep['stop']:g} s, {sweep['runs']} runs; metrics of the true "
        f"error plant.theta_true - ctrl.theta_ref, equal to the reproduction's without noise). "
        f"Cells: min-max over the members (relative spread (max - min) / min); bold above "
        f"{SPREAD_FLAG:.0%}. mean abs du is not measured by the sweep.{partial} {used}\n\n"
        + spread_table(doc)
        + "\n\n"
        + (
            "Figures that spread by more than 2 %: " + "; ".join(spread_of) + ".\n"
            if spread_of
            else f"No figure spreads by more than {SPREAD_FLAG:.0%}.\n"
        )
        + (
            "\nWhere the figures stop moving with the plant's rel_tol (theta0 unperturbed): "
            "per tolerance and figure, the largest relative distance abs(v / v_tight - 1) of "
            f"any loop from its value at the tightest tolerance ({tight}), and which loop.\n\n"
            + convergence_table(doc)
            + "\n"
            if doc.get("convergence")
            else ""
        )
    )
