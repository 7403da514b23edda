"""The same laws at smaller communication steps, 0-20 s by default (docs/studies.md, "ARC: smaller
steps").

Runs each controller core with the plant core in a plain Gauss-Seidel loop at ``--step``,
records e1 and u every 1 ms (so the chattering index stays comparable with the 1 kHz runs and a
10 us run needs little memory), and prints M_e, mu_e, sigma_e (deg), the chattering index and
max |u|. The ARC and the RBF-SMC take their step-bound gains
(``controller_fmu.arc_parameters.step_scaled_gains``: eta2 = 1/(4T), phi = eta1/eta2,
L T^2 fixed); ESO-BC and PID are unchanged (they have no step-bound gain). Example (about
3 min per case at 10 us):

    .venv/bin/python scripts/step_study.py --step 1e-5 --controllers RBF-SMC ESO-BC PID
"""

from __future__ import annotations

import time

from study_runner import run_all, study_parser

from controller_fmu.arc import ArcController, RbfSmcController
from controller_fmu.arc_parameters import step_scaled_gains
from controller_fmu.eso_bc import EsoBcController
from controller_fmu.pid import PidController
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import run_closed_loop
from ehss.studies.metrics import tracking_metrics
from plant_fmu.model import EhssPlant

RECORD_EVERY = 1e-3  # [s]


def make_controller(name: str, scenario: str, step: float) -> object:
    ref = SCENARIOS[scenario]
    if name in ("ARC", "RBF-SMC"):
        cls = ArcController if name == "ARC" else RbfSmcController
        return cls(**(ref | step_scaled_gains(step, cls().params)))
    if name == "ESO-BC":
        return EsoBcController(**ref)
    return PidController(**ref)


def run_case(job: tuple[str, str, float, float, float]) -> tuple[tuple, dict, float]:
    """One run; returns the job, its metrics on the 1 ms grid and its wall time."""
    name, scenario, c_f, step, stop = job
    controller, plant = make_controller(name, scenario, step), EhssPlant(c_f=c_f)
    start = time.perf_counter()
    every = max(1, round(RECORD_EVERY / step))
    record = run_closed_loop(plant, controller, stop, step, record_every=every)
    metrics = tracking_metrics(record["e1"], record["u"])
    return job, metrics, time.perf_counter() - start


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=20.0, jobs=2)
    parser.add_argument("--step", type=float, required=True, help="communication step [s]")
    parser.add_argument(
        "--controllers",
        nargs="+",
        default=["RBF-SMC", "ESO-BC", "PID"],
        choices=["ARC", "RBF-SMC", "ESO-BC", "PID"],
    )
    args = parser.parse_args(argv)
    jobs = [
        (name, scenario, c_f, args.step, args.stop)
        for name in args.controllers
        for scenario in ("slow", "fast")
        for c_f in (0.0, 100.0)
    ]
    for (name, scenario, c_f, step, _), m, wall in run_all(run_case, jobs, args.jobs):
        print(
            f"{name:8s} {scenario} c_f={c_f:5.0f} step={step:g}: M_e {m['max_deg']:.4f} "
            f"mu_e {m['mean_deg']:.4f} sigma_e {m['std_deg']:.4f} "
            f"chattering {m['chattering_v']:.4f} max|u| {m['max_abs_u']:.2f} ({wall:.0f} s)",
            flush=True,
        )


if __name__ == "__main__":
    main()
