"""The ``ehss`` command: a thin layer that parses arguments and calls the library."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _build(args: argparse.Namespace) -> int:
    from ehss.build import build_all

    for fmu in build_all(Path(args.out)):
        print(fmu)
    return 0


def _plot(args: argparse.Namespace) -> int:
    from ehss.plots import plot_csv_columns

    print(plot_csv_columns(args.csv, args.out))
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ehss", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    build = sub.add_parser("build", help="build every FMU (and SSP package) into fmus/")
    build.add_argument("--out", default="fmus", help="output folder (default: fmus)")
    build.set_defaults(run=_build)
    plot = sub.add_parser("plot", help="plot a result CSV (e.g. from fmpy simulate) to a PNG")
    plot.add_argument("csv", help="result CSV: first column time, quoted header")
    plot.add_argument("--out", required=True, help="PNG file to write")
    plot.set_defaults(run=_plot)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        return args.run(args)
    except KeyboardInterrupt:
        print("ehss: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # one readable line, never a traceback
        print(f"ehss {args.command}: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
