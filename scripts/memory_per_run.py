"""Resident memory and memory maps of one process over many ``simulate_ssp`` runs.

    python scripts/memory_per_run.py fmus/pid_slow.ssp --runs 1000 --stop 0.01

prints, after chosen runs, the process's RSS (VmRSS of /proc/self/status) and its number of
memory mappings (lines of /proc/self/maps), then the growth per run from run 10 on (the first
runs import modules and fill caches once). Linux only.
"""

from __future__ import annotations

from pathlib import Path

from study_runner import study_parser

from ehss.cosim.master import simulate_ssp


def rss_mb() -> float:
    """The resident set size of this process [MB]."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def mappings() -> int:
    """The number of memory mappings of this process."""
    return len(Path("/proc/self/maps").read_text().splitlines())


def measure(ssp: Path, runs: int, stop: float, report: set[int]) -> list[tuple[int, float, int]]:
    """(run, RSS [MB], mappings) after each run in ``report``."""
    rows = []
    for run in range(1, runs + 1):
        simulate_ssp(ssp, stop=stop, quiet=True)
        if run in report:
            rows.append((run, rss_mb(), mappings()))
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=0.01)
    parser.add_argument("ssp", type=Path)
    parser.add_argument("--runs", type=int, default=1000)
    args = parser.parse_args(argv)
    if args.runs <= 10:
        parser.error(f"--runs must exceed 10 (the growth is measured from run 10), not {args.runs}")
    report = {1, 10, args.runs} | {r for r in range(100, args.runs + 1, 100)}
    rows = measure(args.ssp, args.runs, args.stop, report)
    print("run  rss_mb  maps")
    for run, rss, maps in rows:
        print(f"{run:4d}  {rss:6.1f}  {maps:5d}")
    (r0, rss0, maps0), (r1, rss1, maps1) = rows[1], rows[-1]
    per_run = r1 - r0
    print(
        f"runs {r0}-{r1}: {(rss1 - rss0) / per_run * 1024:+.1f} kB and "
        f"{(maps1 - maps0) / per_run:+.2f} mappings per run"
    )


if __name__ == "__main__":
    main()
