"""``ehss hosts``: every controller and scenario loop in every host, side by side.

For each SSP package ``<controller>_<scenario>.ssp`` of ``ssp/packages.toml`` it runs our
master in Jacobi order (the reference of the comparison), libcosim, the ecos CLI and ecospy
(``ehss.cosim.hosts``), plus our master in Gauss-Seidel order (no loop delay: it is not expected to
equal the Jacobi hosts; with the readback u_applied the controllers compensate the delay, so
their Jacobi figures are compared with it). Per run: ``tracking_metrics`` (62)-(64) of e1 and u,
M_e over the Gauss-Seidel run's, the max |theta - theta_master| [rad] and the wall time [s]
from loading the package to having the recorded values. ``overrides`` runs every package with other
parameter values (e.g. the plant's c_f = 100), packed into temporary copies.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ehss.components.packages import build_packages, load_table
from ehss.cosim import hosts
from ehss.studies.metrics import tracking_metrics

REFERENCE = "master"
ROWS = ("master", "libcosim", "ecos", "ecos-proxy", "ecospy", "master-gs")
LABELS = {
    "master": "master (Jacobi, fmpy)",
    "libcosim": "libcosim (libcosimpy)",
    "ecos": "ecos CLI",
    "ecos-proxy": "ecos CLI, every FMU proxied (proxyfmu)",
    "ecospy": "ecos engine (ecospy)",
    "master-gs": "master (Gauss-Seidel)",
}


@dataclass
class Row:
    """One loop in one host: metrics, theta difference to the reference, wall time; or why not."""

    loop: str
    host: str
    metrics: dict[str, float] | None = None
    theta_diff: float | None = None
    wall_time: float | None = None
    resolution: float = 0.0
    problem: str | None = None
    run: hosts.HostRun | None = None


def _run(host: str, ssp: Path, stop: float, scenario: str) -> hosts.HostRun:
    if host == "master-gs":
        return hosts.run_master(ssp, stop, order="gs")
    return hosts.run_host(host, ssp, stop, scenario)


def compare(
    fmus: Path,
    stop: float,
    host_names: Sequence[str] = ROWS,
    progress: Callable[[str], None] | None = None,
    loops: Sequence[str] | None = None,
    overrides: dict[str, dict[str, float]] | None = None,
) -> list[Row]:
    """Run every package of the table found in ``fmus`` (or only ``loops``, e.g. "arc_slow")
    to ``stop`` in every host; with ``overrides`` ({"plant": {"c_f": 100.0}}), packages whose
    parameter sets have those values, made from the FMUs in ``fmus``."""
    if overrides:
        with tempfile.TemporaryDirectory(prefix="ehss_hosts_") as folder:
            report = build_packages(Path(fmus), Path(folder), overrides=overrides)
            if report.skipped:
                raise hosts.HostError("; ".join(report.skipped))
            return compare(Path(folder), stop, host_names, progress, loops)
    table = load_table()
    every = [f"{c}_{s}" for c in table["controllers"] for s in table["scenarios"]]
    unknown = sorted(set(loops or ()) - set(every))
    if unknown:
        raise hosts.HostError(f"unknown loop(s) {', '.join(unknown)} (known: {', '.join(every)})")
    rows: list[Row] = []
    for controller in table["controllers"]:
        for scenario in table["scenarios"]:
            loop = f"{controller}_{scenario}"
            if loops and loop not in loops:
                continue
            ssp = Path(fmus) / f"{loop}.ssp"
            if not ssp.is_file():
                raise hosts.HostError(f"{ssp} not found: run `ehss build` first")
            ref: hosts.HostRun | None = None  # our Jacobi master's run, stepped first
            for host in sorted(host_names, key=lambda h: h != REFERENCE):
                if progress:
                    progress(f"{loop}: {host}")
                row = _row(loop, host, ssp, stop, scenario, ref)
                rows.append(row)
                if host == REFERENCE:
                    ref = row.run
    for row in rows:
        row.run = None  # keep the numbers, not the series
    return rows


def _row(
    loop: str, host: str, ssp: Path, stop: float, scenario: str, ref: hosts.HostRun | None
) -> Row:
    try:
        run = _run(host, ssp, stop, scenario)
    except hosts.HostError as err:
        return Row(loop, host, problem=str(err))
    if host == REFERENCE:
        ref = run  # the reference against itself: 0
    return Row(
        loop,
        host,
        metrics=tracking_metrics(run["ctrl.e1"], run["ctrl.u"]),
        theta_diff=hosts.max_theta_difference(run, ref) if ref is not None else None,
        wall_time=run.wall_time,
        resolution=run.resolution,
        run=run,
    )


def _num(value: float | None, fmt: str) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return format(value, fmt)


def markdown(
    rows: Sequence[Row], stop: float, overrides: dict[str, dict[str, float]] | None = None
) -> str:
    """The comparison as a Markdown document."""
    settings = "".join(
        f" --set {comp}.{name}={value:g}"
        for comp, values in (overrides or {}).items()
        for name, value in values.items()
    )
    lines = [
        f"# Hosts: every loop in every host, {stop:g} s",
        "",
        f"Made by `ehss hosts --stop {stop:g}{settings}` (docs/hosts.md). |dtheta| = max_k "
        "|theta(t_k) - theta_master(t_k)| against "
        "our master in Jacobi order, the order of libcosim and ecos. The ecos CLI's CSV holds 6 "
        "decimals (|dtheta| <= 5e-7 rad is its rounding). Gauss-Seidel has no loop delay, and the "
        "controllers compensate the delay they read from the readback u_applied in Jacobi order "
        "(one step ahead): the two differ by design; M_e / GS is M_e over the Gauss-Seidel run's. "
        "Metrics: eqs. (62)-(64) of |e1| in degrees, max |u| and the "
        "chattering index mean |u[k+1] - 2 u[k] + u[k-1]|. Wall time: load to recorded values.",
        "",
        "| loop | host | max abs dtheta [rad] | wall [s] | M_e [deg] | M_e / GS | mu_e [deg] "
        "| sigma_e [deg] | max abs u [V] | chattering [V] |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    gs = {r.loop: r.metrics["max_deg"] for r in rows if r.host == "master-gs" and r.metrics}
    for row in rows:
        label = LABELS.get(row.host, row.host)
        if row.problem is not None:
            lines.append(f"| {row.loop} | {label} | {row.problem} | | | | | | | |")
            continue
        m = row.metrics or {}
        ratio = m["max_deg"] / gs[row.loop] if row.loop in gs and gs[row.loop] > 0 else None
        lines.append(
            f"| {row.loop} | {label} | {_num(row.theta_diff, '.3g')} | "
            f"{_num(row.wall_time, '.2f')} | {_num(m.get('max_deg'), '.4f')} | "
            f"{_num(ratio, '.3f')} | "
            f"{_num(m.get('mean_deg'), '.4f')} | {_num(m.get('std_deg'), '.4f')} | "
            f"{_num(m.get('max_abs_u'), '.4f')} | {_num(m.get('chattering_v'), '.3g')} |"
        )
    return "\n".join(lines) + "\n"


def disagreements(rows: Sequence[Row]) -> list[str]:
    """Jacobi hosts that failed or differ from our master by more than their resolution."""
    bad = []
    for row in rows:
        if row.host == "master-gs":  # other timing by design
            continue
        if row.problem is not None:
            bad.append(f"{row.loop} {row.host}: {row.problem}")
        elif row.theta_diff is not None and row.theta_diff > row.resolution + 1e-9:
            bad.append(f"{row.loop} {row.host}: |dtheta| = {row.theta_diff:.3g} rad")
    return bad
