"""Baseline study: ESO-BC and PID (section 5.1, controllers 3 and 4) against the paper's figures.

For both trajectories (65)-(66), 0-20 s, on the true-friction plant (c_f = 0) and the smoothed
one (c_f = 100), at the 1 ms communication step: M_e, mu_e, sigma_e (deg), max |u|, mean |du|
and the chattering index of each core in closed loop with the plant core (Gauss-Seidel), and M_e
over the start (0-0.5 s) and after it. Where a target is missed at 1 ms, the same run at
0.5 ms and 0.1 ms (metrics taken on the 1 ms grid, so the chattering index stays comparable).
Then each core's step cost.

    .venv/bin/python scripts/baseline_study.py [--stop 20] [--jobs 2]
"""

from __future__ import annotations

import math

from study_runner import run_all, step_cost, study_parser

from controller_fmu.eso_bc import EsoBcController
from controller_fmu.pid import PidController
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import run_closed_loop
from ehss.studies.metrics import START_S, start_and_after_max_deg, tracking_metrics
from plant_fmu.model import EhssPlant

CONTROLLERS = {"ESO-BC": EsoBcController, "PID": PidController}
PAPER = {  # section 5.2: (M_e, mu_e, sigma_e) in degrees, None where not printed
    ("ESO-BC", "slow"): (0.0315, None, None),
    ("PID", "slow"): (0.4684, 0.2169, 0.1326),
    ("PID", "fast"): (0.5364, None, None),
}
CHATTER_LIMIT = 0.02  # V


def run(case: tuple[str, str, float, float, float]) -> tuple[tuple, dict[str, float]]:
    """One closed-loop run; metrics on the 1 ms grid."""
    name, scenario, c_f, step, stop_time = case
    controller = CONTROLLERS[name](**SCENARIOS[scenario])
    rec = run_closed_loop(EhssPlant(c_f=c_f), controller, stop_time, step=step)
    every = max(1, round(1e-3 / step))
    metrics = tracking_metrics(rec["e1"][::every], rec["u"][::every])
    metrics["start_deg"], metrics["after_start_deg"] = start_and_after_max_deg(
        rec["time"], rec["e1"]
    )
    return case, metrics


def misses(name: str, scenario: str, c_f: float, m: dict[str, float]) -> list[str]:
    """The targets this run misses (on c_f = 0: ESO-BC slow M_e <= 0.063 deg, PID slow within
    30 % of the paper), and chattering anywhere."""
    out = []
    if m["chattering_v"] > CHATTER_LIMIT:
        out.append("chattering")
    if c_f == 0.0 and name == "ESO-BC" and scenario == "slow" and m["max_deg"] > 0.063:
        out.append("M_e > 0.063")
    if c_f == 0.0 and name == "PID" and scenario == "slow":
        for value, paper in zip(
            (m["max_deg"], m["mean_deg"], m["std_deg"]), PAPER[("PID", "slow")], strict=True
        ):
            if abs(value - paper) > 0.3 * paper:
                out.append("not within 30 % of the paper")
                break
    return out


def fmt(x: float | None, width: int = 7, digits: int = 4) -> str:
    return f"{'-':>{width}}" if x is None else f"{x:{width}.{digits}f}"


def table(results: dict[tuple, dict[str, float]], step: float) -> list[tuple]:
    print(f"\ncommunication step {step * 1e3:g} ms")
    head = "controller scenario c_f |   M_e    mu_e  sigma_e | paper M_e  mu_e  sigma_e |"
    print(head + f" max|u|  mean|du|  chatter | M_e <{START_S:g} s  after | misses")
    missed = []
    for (name, scenario, c_f, h, _), m in results.items():
        if h != step:
            continue
        paper = PAPER.get((name, scenario), (None, None, None))
        bad = misses(name, scenario, c_f, m)
        if bad:
            missed.append((name, scenario, c_f))
        print(
            f"{name:10} {scenario:8} {c_f:3g} |"
            f"{fmt(m['max_deg'])} {fmt(m['mean_deg'])} {fmt(m['std_deg'])} |"
            f"  {fmt(paper[0])} {fmt(paper[1], 6)} {fmt(paper[2], 6)} |"
            f" {fmt(m['max_abs_u'], 6, 3)} {fmt(m['mean_abs_du'], 8, 4)} "
            f"{fmt(m['chattering_v'], 8, 4)} | {fmt(m['start_deg'], 9)} {fmt(m['after_start_deg'])}"
            f" | {', '.join(bad)}"
        )
    return missed


def closed_loop_like(samples: int = 20000) -> list[tuple[float, float, float]]:
    """(t, theta, p_L) of a closed-loop-like input for the step cost, 1 ms apart."""
    return [
        (k * 1e-3, 0.3 * (1.0 - math.cos(k * 1e-3)), 2e6 * math.sin(math.pi * k * 1e-3))
        for k in range(samples)
    ]


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=20.0, jobs=2)
    args = parser.parse_args(argv)
    cases = [
        (name, scenario, c_f, 1e-3, args.stop)
        for name in CONTROLLERS
        for scenario in SCENARIOS
        for c_f in (0.0, 100.0)
    ]
    results = dict(run_all(run, cases, args.jobs))
    missed = table(results, 1e-3)
    if missed:
        finer = [
            (name, scenario, c_f, step, args.stop)
            for step in (5e-4, 1e-4)
            for name, scenario, c_f in missed
        ]
        fine = dict(run_all(run, finer, args.jobs))
        for step in (5e-4, 1e-4):
            table(fine, step)
    print("\nstep cost (one controller step, this machine)")
    for name in CONTROLLERS:
        median, p99 = step_cost(CONTROLLERS[name](**SCENARIOS["slow"]), closed_loop_like())
        print(f"{name:10} median {median:6.1f} us   p99 {p99:6.1f} us")


if __name__ == "__main__":
    main()
