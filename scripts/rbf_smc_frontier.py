"""The RBF-SMC's 1 kHz frontier: M_e against the chattering index over eta2, L, sub-steps, phi.

The law is the paper's (Section 5.1 item 2: the ARC core without observers, the printed lambda,
k, eta1 = 1500 and networks); the grid varies what the paper leaves to the sampled loop: the
proportional reaching gain eta2 of (43), the Lipschitz constant L of the differentiator (27)
(gains ``levant_gains(3, L)``), its internal sub-steps per sample and the boundary layer phi of
the switching term (0: the printed sgn). Each line is one grid point
over the four cases (slow/fast x c_f = 0/100): M_e [deg] per case, the largest mu_e, the largest
chattering index [V] and max |u| [V]; ``met`` marks the points within the RBF-SMC's targets (slow
M_e <= 0.8 deg, fast <= 0.9 deg, chattering <= 0.02 V). ``--order jacobi`` runs the loop with one
step of delay, ``--delay-compensation`` 1 or 2 with the FMUs' compensation
(controller_fmu/delay.py). Example (docs/deviations.md, "RBF-SMC"):

    .venv/bin/python scripts/rbf_smc_frontier.py --stop 5
    .venv/bin/python scripts/rbf_smc_frontier.py --stop 5 --eta2 2000 3000 --order jacobi \
        --delay-compensation 1
    .venv/bin/python scripts/rbf_smc_frontier.py --stop 20 --eta2 2500 --l-theta 1000 --substeps 10
"""

from __future__ import annotations

import itertools
from typing import Any, NamedTuple

import numpy as np
from study_runner import assignments, run_all, study_parser

from controller_fmu.arc import RbfSmcController
from controller_fmu.delay import OneStepAhead
from controller_fmu.levant import levant_gains
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import Compensated, run_closed_loop
from ehss.studies.metrics import tracking_metrics
from plant_fmu.model import EhssPlant

H = 1e-3
CASES = (("slow", 0.0), ("slow", 100.0), ("fast", 0.0), ("fast", 100.0))
TARGET_DEG = {"slow": 0.8, "fast": 0.9}
CHATTER_LIMIT_V = 0.02


class Point(NamedTuple):
    """One grid point: the reaching gain, (27)'s Lipschitz constant and sub-steps, the boundary
    layer."""

    eta2: float
    l_theta: float
    substeps: int
    phi: float


class Job(NamedTuple):
    point: Point
    scenario: str
    c_f: float
    stop: float
    order: str
    delay_compensation: int
    plant: tuple[tuple[str, float], ...]


def gains(point: Point) -> dict[str, float]:
    """The RBF-SMC overrides of one grid point."""
    zeta = levant_gains(3, point.l_theta)
    out = {"eta2": point.eta2, "diff_substeps": point.substeps, "phi": point.phi}
    return out | {f"zeta{i + 1}": g for i, g in enumerate(zeta)}


def run(job: Job) -> dict[str, float]:
    """One closed-loop run's metrics (the error on the true theta, as with noise it must be)."""
    core: Any = RbfSmcController(**(SCENARIOS[job.scenario] | gains(job.point)))
    if job.delay_compensation:
        core = Compensated(core, OneStepAhead.PREDICTORS[job.delay_compensation - 1], H)
    plant = EhssPlant(c_f=job.c_f, **dict(job.plant))
    try:
        record = run_closed_loop(plant, core, job.stop, H, order=job.order)
    except FloatingPointError:  # the plant integrator gives up under a runaway input
        return {"max_deg": np.inf, "mean_deg": np.inf, "chattering_v": np.inf, "max_abs_u": np.inf}
    return tracking_metrics(record["theta_true"] - record["theta_ref"], record["u"])


def line(point: Point, metrics: list[dict[str, float]]) -> str:
    """The table row of one grid point."""
    m_e = [m["max_deg"] for m in metrics]
    chatter = max(m["chattering_v"] for m in metrics)
    met = chatter <= CHATTER_LIMIT_V and all(
        m <= TARGET_DEG[s] for m, (s, _) in zip(m_e, CASES, strict=True)
    )
    return (
        f"| {point.eta2:g} | {point.l_theta:g} | {point.substeps} | {point.phi:g} | "
        + " / ".join(f"{x:.3f}" for x in m_e)
        + f" | {max(m['mean_deg'] for m in metrics):.3f} | {chatter:.4f}"
        + f" | {max(m['max_abs_u'] for m in metrics):.2f} | {'met' if met else ''} |"
    )


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=5.0, jobs=1)
    parser.add_argument(
        "--eta2", type=float, nargs="+", default=[1000.0, 2000.0, 3000.0, 4000.0, 6000.0]
    )
    parser.add_argument(
        "--l-theta",
        type=float,
        nargs="+",
        default=[300.0, 1e3, 1e4, 1.5e5],
        help="Lipschitz constants L of (27) [rad/s4]",
    )
    parser.add_argument("--substeps", type=int, nargs="+", default=[1, 10, 50])
    parser.add_argument(
        "--phi",
        type=float,
        nargs="+",
        default=[RbfSmcController().params["phi"]],
        help="boundary layers of sat(sigma/phi) [rad/s2]; 0 is the printed sgn (default: the "
        "preset's)",
    )
    parser.add_argument("--order", choices=("gs", "jacobi"), default="gs")
    parser.add_argument("--delay-compensation", type=int, choices=(0, 1, 2), default=0)
    parser.add_argument(
        "--plant",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a plant parameter for every run: theta_noise=1e-6 (rad), ...",
    )
    args = parser.parse_args(argv)
    plant = tuple(assignments(parser, "--plant", args.plant, lambda p: EhssPlant(**p)).items())
    print(
        f"RBF-SMC frontier, 0-{args.stop:g} s at 1 ms, order {args.order}, delay_compensation "
        f"{args.delay_compensation}" + (f", plant {dict(plant)}" if plant else "")
    )
    print(
        "| eta2 [1/s] | L [rad/s4] | sub-steps | phi [rad/s2] "
        "| M_e slow 0 / slow 100 / fast 0 / fast 100 [deg] | largest mu_e [deg] "
        "| largest chattering [V] | max abs(u) [V] | targets |"
    )
    print("| ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | --- |")
    grid = itertools.product(args.eta2, args.l_theta, args.substeps, args.phi)
    points = [Point(*values) for values in grid]
    jobs = [
        Job(p, s, c_f, args.stop, args.order, args.delay_compensation, plant)
        for p in points
        for s, c_f in CASES
    ]
    results = run_all(run, jobs, args.jobs)
    for p in points:
        print(line(p, [next(results) for _ in CASES]), flush=True)


if __name__ == "__main__":
    main()
