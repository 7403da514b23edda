"""The ``ehss`` command: a thin layer that parses arguments and calls the library."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

# the rows of ehss.studies.hosts_report.ROWS
HOST_ROWS = ("master", "libcosim", "ecos", "ecos-proxy", "ecospy", "master-gs")


def _build(args: argparse.Namespace) -> int:
    from ehss.components.build import build_all
    from ehss.components.packages import build_packages

    for fmu in build_all(Path(args.out)):
        print(fmu)
    report = build_packages(Path(args.out))
    for ssp in report.built:
        print(ssp)
    for reason in report.skipped:
        print(f"ehss build: {reason}", file=sys.stderr)
    return 0


def _assignment(text: str) -> tuple[str, str, float]:
    """``component.variable=value`` of ``--set``."""
    target, eq, value = text.partition("=")
    comp, dot, var = target.strip().partition(".")
    if not (eq and dot and comp and var):
        raise argparse.ArgumentTypeError(f"--set {text!r}: expected component.variable=value")
    try:
        return comp, var.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--set {text!r}: {value!r} is not a number") from None


def _simulate(args: argparse.Namespace) -> int:
    from ehss.cosim.master import SimulationError, SimulationInterrupted, simulate_ssp
    from ehss.files.names import check_plain_name
    from ehss.studies.results import write_run

    overrides: dict[str, dict[str, float]] = {}
    for comp, var, value in args.set or ():
        overrides.setdefault(comp, {})[var] = value
    name = check_plain_name(args.name or Path(os.path.abspath(args.ssp)).stem, "--name")
    try:
        result = simulate_ssp(
            Path(args.ssp),
            parameter_set=args.parameter_set,
            overrides=overrides,
            order=args.order,
            step=args.step,
            start=args.start,
            stop=args.stop,
            record=args.record,
            quiet=args.quiet,
        )
    except SimulationError as err:
        if err.partial is not None:
            err.partial.settings["ssp"] = str(args.ssp)
            for path in write_run(err.partial, Path(args.out), name):
                print(f"ehss simulate: wrote {path} (incomplete)", file=sys.stderr)
        if isinstance(err, SimulationInterrupted):
            raise KeyboardInterrupt from None
        raise
    for path in write_run(result, Path(args.out), name):
        print(path)
    return 0


def _plot(args: argparse.Namespace) -> int:
    from ehss.files.plots import plot_csv_columns

    print(plot_csv_columns(args.csv, args.out))
    return 0


def _hosts(args: argparse.Namespace) -> int:
    from ehss.files.atomic import write_text
    from ehss.studies.hosts_report import ROWS, compare, disagreements, markdown

    if not args.stop > 0:
        raise ValueError(f"--stop {args.stop!r}: must be positive")
    names = args.hosts or list(ROWS)
    progress = lambda message: print(message, file=sys.stderr)  # noqa: E731
    overrides: dict[str, dict[str, float]] = {}
    for comp, var, value in args.set or ():
        overrides.setdefault(comp, {})[var] = value
    rows = compare(Path(args.fmus), args.stop, names, progress, args.loops, overrides)
    text = markdown(rows, args.stop, overrides)
    write_text(text, Path(args.out) / "hosts.md")
    print(text + f"\nwrote {Path(args.out) / 'hosts.md'}")
    for problem in disagreements(rows):
        print(f"ehss hosts: {problem}", file=sys.stderr)
    return 1 if disagreements(rows) else 0


def _validate(args: argparse.Namespace) -> int:
    from ehss.cosim.validate import (
        Tolerance,
        ValidationError,
        parse_start_values,
        parse_tolerances,
        report,
        validate_fmu,
    )
    from ehss.cosim.validate_report import write_json, write_junit, write_plots

    fmu = Path(args.fmu)
    reference = Path(args.reference) if args.reference else None
    try:
        if args.spread:
            from ehss.cosim.validate_spread import measure, write_tolerances

            progress = lambda message: print(message, file=sys.stderr)  # noqa: E731
            spread = measure(fmu, reference, progress)
            print(spread.table())
            if args.write_tolerances:
                try:
                    print(write_tolerances(Path(args.write_tolerances), spread))
                except OSError as err:
                    raise ValidationError(f"cannot write the tolerances: {err}") from None
            return 0
        atol, default_atol = parse_tolerances(args.atol, "--atol")
        rtol, default_rtol = parse_tolerances(args.rtol, "--rtol")
        if not (args.time_tolerance >= 0.0):
            raise ValidationError(f"--time-tolerance {args.time_tolerance!r}: must be >= 0")
        tolerance = Tolerance(
            atol, rtol, default_atol, default_rtol or 0.0, args.time_tolerance, args.tube
        )
        checks = validate_fmu(
            fmu,
            inputs=Path(args.inputs) if args.inputs else None,
            reference=reference,
            start_values=parse_start_values(args.start_values),
            tolerance=tolerance,
            result=Path(args.result) if args.result else None,
        )
    except ValidationError as err:
        print(f"ehss validate: {err}", file=sys.stderr)
        return 2
    try:  # the reports first, so that the verdict is the last line
        written = [write_junit(Path(args.junit), fmu.name, checks)] if args.junit else []
        written += [write_json(Path(args.json), fmu.name, checks)] if args.json else []
        written += write_plots(Path(args.plot), fmu.stem, checks) if args.plot else []
    except OSError as err:
        print(f"ehss validate: cannot write the report: {err}", file=sys.stderr)
        return 2
    for path in written:
        print(f"wrote {path}")
    return report({fmu.name: checks})


def _reference(args: argparse.Namespace) -> int:
    from ehss.components.reference import check_all, update
    from ehss.cosim.validate import report

    if args.update:
        for path in update(Path(args.fmus)):
            print(path)
        return 0
    return report(check_all(Path(args.fmus)))


def _sweep(args: argparse.Namespace) -> int:
    from ehss.studies.sweep_report import sweep_and_report

    return sweep_and_report(
        Path(args.spec),
        Path(args.out) if args.out else None,
        Path(args.fmus),
        workers=args.workers,
        scheduler=args.scheduler,
        restart=args.restart,
        progress=not args.quiet,
        report_only=args.report_only,
        docs=Path(args.docs) if args.docs else None,
    )


def _bench(args: argparse.Namespace) -> int:
    from ehss.studies.bench import run_bench, table, write_json

    loops = tuple(args.loops.split(",")) if args.loops else None
    kwargs = {"loops": loops} if loops else {}
    report = run_bench(args.fmus, runs=args.runs, stop=args.stop, **kwargs)
    print(table(report))
    if args.json:
        print(write_json(report, args.json))
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from ehss.studies.reproduce import regenerate, reproduce

    docs = Path(args.docs) if args.docs else None
    spread = Path(args.spread) if args.spread else None
    report = (
        regenerate(Path(args.out), docs, spread)
        if args.report_only
        else reproduce(
            Path(args.out),
            fmus=Path(args.fmus),
            jobs=args.jobs,
            stop=args.stop,
            sampling=args.sampling,
            sampling_stop=args.sampling_stop,
            docs=docs,
            quiet=args.quiet,
            spread=spread,
        )
    )
    print(report["tables"])
    where = f"{args.out} and {args.docs}" if args.docs else args.out
    print(f"wrote {len(report['files'])} files into {where}")
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ehss", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    build = sub.add_parser("build", help="build every FMU (and SSP package) into fmus/")
    build.add_argument("--out", default="fmus", help="output folder (default: fmus)")
    build.set_defaults(run=_build)
    sim = sub.add_parser("simulate", help="run an SSP package with the fixed-step master")
    sim.add_argument("ssp", help="SSP package (.ssp zip or unpacked folder)")
    sim.add_argument("--parameter-set", help="parameter set to apply (default: the only one)")
    sim.add_argument("--order", choices=("gs", "jacobi"), default="gs", help="default: gs")
    sim.add_argument("--step", type=float, help="communication step [s] (default: the SSD's)")
    sim.add_argument("--start", type=float, help="start time [s] (default: the SSD's)")
    sim.add_argument("--stop", type=float, help="stop time [s] (default: the SSD's)")
    sim.add_argument("--out", default="results", help="output folder (default: results)")
    sim.add_argument("--name", help="base name of the output files (default: the SSP's)")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.add_argument(
        "--set",
        action="append",
        type=_assignment,
        metavar="COMP.VAR=VALUE",
        help="override a parameter after the parameter set (repeatable)",
    )
    sim.add_argument(
        "--record",
        nargs="+",
        metavar="COMP.VAR",
        help="variables to record (default: every output of every component)",
    )
    sim.set_defaults(run=_simulate)
    hosts = sub.add_parser("hosts", help="every loop in our master, libcosim and ecos, compared")
    hosts.add_argument("--stop", type=float, default=10.0, help="stop time [s] (default: 10)")
    hosts.add_argument("--out", default="results", help="folder of hosts.md (default: results)")
    hosts.add_argument("--fmus", default="fmus", help="folder of the SSPs (default: fmus)")
    hosts.add_argument("--hosts", nargs="+", choices=HOST_ROWS, help="default: all")
    hosts.add_argument("--loops", nargs="+", metavar="LOOP", help="e.g. arc_slow (default: all)")
    hosts.add_argument(
        "--set",
        action="append",
        type=_assignment,
        metavar="COMP.VAR=VALUE",
        help="a parameter value in every package, e.g. plant.c_f=100 (repeatable)",
    )
    hosts.set_defaults(run=_hosts)
    val = sub.add_parser(
        "validate",
        help="an FMU's outputs against reference results: exit 0 pass, 1 fail, 2 bad input",
    )
    val.add_argument("fmu", help="the FMU")
    val.add_argument("--inputs", help="input CSV (default: the reference's, else the FMU's own)")
    val.add_argument("--reference", help="reference CSV (default: the FMU's own)")
    val.add_argument("--result", help="check this result CSV (e.g. from another host) instead")
    val.add_argument("--start-values", nargs="+", metavar="NAME VALUE", help="as fmpy's")
    val.add_argument(
        "--atol",
        nargs="+",
        action="extend",
        metavar="[NAME=]VALUE",
        help="absolute band per variable or for all (default: the shipped _tol.csv)",
    )
    val.add_argument(
        "--rtol",
        nargs="+",
        action="extend",
        metavar="[NAME=]VALUE",
        help="band += RTOL |ref|, per variable or for all (default: 0)",
    )
    val.add_argument(
        "--time-tolerance", type=float, default=0.0, help="time shift allowed [s] (default: 0)"
    )
    val.add_argument("--tube", action="store_true", help="the cross-tool 10 %% tube instead")
    val.add_argument("--junit", metavar="FILE", help="write a JUnit XML report")
    val.add_argument("--json", metavar="FILE", help="write a JSON report")
    val.add_argument("--plot", metavar="DIR", help="PNG of each failing variable into DIR")
    val.add_argument(
        "--spread", action="store_true", help="measure the legitimate spread and default band"
    )
    val.add_argument("--write-tolerances", metavar="FILE", help="with --spread: write _tol.csv")
    val.set_defaults(run=_validate)
    ref = sub.add_parser("reference", help="check the FMUs against reference/ (or --update it)")
    ref.add_argument("--update", action="store_true", help="regenerate reference/ from the FMUs")
    ref.add_argument("--fmus", default="fmus", help="folder of the FMUs and SSPs (default: fmus)")
    ref.set_defaults(run=_reference)
    bench = sub.add_parser("bench", help="real-time factors and per-call costs of every loop")
    bench.add_argument("--json", help="also write the figures to this JSON file")
    bench.add_argument("--fmus", default="fmus", help="folder of the built SSPs (default: fmus)")
    bench.add_argument("--runs", type=int, default=5, help="runs per loop for the medians")
    bench.add_argument("--stop", type=float, default=10.0, help="simulated seconds per run")
    bench.add_argument("--loops", help="comma-separated subset of arc,rbf_smc,eso_bc,pid")
    bench.set_defaults(run=_bench)
    rep = sub.add_parser("reproduce", help="the paper's section 5: every loop, tables, figures")
    rep.add_argument("--out", default="results", help="output folder (default: results)")
    rep.add_argument("--fmus", default="fmus", help="folder of the SSPs (default: fmus)")
    rep.add_argument("--jobs", type=int, help="worker processes (default: all cores)")
    rep.add_argument("--stop", type=float, default=20.0, help="stop time [s] (default: 20)")
    rep.add_argument("--sampling", action="store_true", help="also the sampling study")
    rep.add_argument(
        "--sampling-stop", type=float, default=20.0, help="its stop time [s] (default: 20)"
    )
    rep.add_argument("--docs", help="also write DOCS/results.md and DOCS/figures/")
    rep.add_argument("--quiet", action="store_true", help="no line per run")
    rep.add_argument(
        "--spread",
        metavar="SWEEP",
        help="folder of the numerical-noise sweep (ehss sweep ssp/sweeps/sensitivity.toml): "
        "the ranges of the figures it spreads, kept as OUT/spread.json",
    )
    rep.add_argument(
        "--report-only",
        action="store_true",
        help="run nothing: rewrite the tables (and --docs) from the JSON files in --out",
    )
    rep.set_defaults(run=_reproduce)
    plot = sub.add_parser("plot", help="plot a result CSV (e.g. from fmpy simulate) to a PNG")
    plot.add_argument("csv", help="result CSV: first column time, quoted header")
    plot.add_argument("--out", required=True, help="PNG file to write")
    plot.set_defaults(run=_plot)
    sweep = sub.add_parser("sweep", help="robustness sweep: seeded runs of a spec, resumable")
    sweep.add_argument("spec", help="sweep spec, TOML or YAML (e.g. ssp/sweeps/robustness.toml)")
    sweep.add_argument("--out", help="output folder (default: results/sweeps/<spec name>)")
    sweep.add_argument("--fmus", default="fmus", help="folder of the SSPs (default: fmus)")
    sweep.add_argument("--workers", type=int, help="local processes (default: all cores)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler")
    sweep.add_argument("--restart", action="store_true", help="discard earlier results in --out")
    sweep.add_argument("--report-only", action="store_true", help="only rewrite the report")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    sweep.add_argument(
        "--docs", metavar="DIR", help="also put the report into DIR/robustness.md and DIR/figures"
    )
    sweep.set_defaults(run=_sweep)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; SIGTERM ends it as Ctrl-C does (temporary folders removed, partial
    results written), with exit status 143 instead of 130."""
    from ehss.processes.signals import sigterm_as_sigint

    args = make_parser().parse_args(argv)
    with sigterm_as_sigint() as terminated:
        try:
            code = args.run(args)
        except KeyboardInterrupt:
            print(f"ehss: {'terminated' if terminated[0] else 'interrupted'}", file=sys.stderr)
            code = 130
        except Exception as err:  # one readable line, never a traceback
            print(f"ehss {args.command}: {err}", file=sys.stderr)
            code = 1
    return 143 if code == 130 and terminated[0] else code


if __name__ == "__main__":
    sys.exit(main())
