"""The readback in both orders (docs/hosts.md, "The readback `u_applied`").

Runs a controller core behind ``controller_fmu.readback.ReadbackLoop`` (what the FMUs run) with
the plant core in the plain loop (``ehss.components.monolithic.run_closed_loop(readback=True)``,
bit for bit the SSP in our master), in Gauss-Seidel and in Jacobi order, on both trajectories and
both plants (c_f = 0 and 100), 10 s, and prints per case M_e [deg] and the chattering index [V] in
each order, the Jacobi / Gauss-Seidel ratio of M_e and the loop delay the readback found. One line
per controller and predictor (``arx`` is delay_predictor = 1, ``model`` 2; ``default`` the FMU's):

    .venv/bin/python scripts/readback_study.py arc rbf_smc eso_bc pid --predictors arx model
    .venv/bin/python scripts/readback_study.py arc rbf_smc eso_bc pid  # the defaults

``--confidence C`` runs the learned predictor with another threshold of its confidence test
(``ArxPredictor.CONFIDENCE``; docs/hosts.md, "The ARC in a Jacobi host: the start"):

    .venv/bin/python scripts/readback_study.py arc --confidence 1

The fixed warm-up it replaced and the presumed delay, measured and not adopted, are options of
this script at commit a99894f (``--warm-up 20``, ``--presume``).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from typing import NamedTuple

from study_runner import study_parser

from controller_fmu.arc import ArcController, RbfSmcController
from controller_fmu.delay import OneStepAhead
from controller_fmu.eso_bc import EsoBcController
from controller_fmu.pid import PidController
from controller_fmu.readback import ReadbackLoop
from controller_fmu.slaves import (
    ArcControllerSlave,
    EsoBcControllerSlave,
    PidControllerSlave,
    RbfSmcControllerSlave,
)
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import run_closed_loop
from ehss.studies.metrics import tracking_metrics
from plant_fmu.model import EhssPlant

H = 1e-3
CORES = {
    "arc": (ArcController, ArcControllerSlave),
    "rbf_smc": (RbfSmcController, RbfSmcControllerSlave),
    "eso_bc": (EsoBcController, EsoBcControllerSlave),
    "pid": (PidController, PidControllerSlave),
}
CASES = [(s, c_f) for s in ("slow", "fast") for c_f in (0.0, 100.0)]


class Job(NamedTuple):
    controller: str
    predictor: str
    scenario: str
    c_f: float
    order: str
    stop: float
    confidence: float | None = None


def predictor_of(controller: str, predictor: str) -> str:
    """``default`` -> the FMU's delay_predictor default for that controller."""
    if predictor != "default":
        return predictor
    return OneStepAhead.PREDICTORS[CORES[controller][1].DELAY_PREDICTOR - 1]


def run_case(job: Job) -> tuple[dict[str, float], int | None]:
    """One run's metrics and the delay the readback found at its end."""
    core_class = CORES[job.controller][0]
    loop = ReadbackLoop(core_class(**SCENARIOS[job.scenario]), job.predictor)
    if job.predictor == "arx" and job.confidence is not None:
        loop.arx["arx"].CONFIDENCE = job.confidence
    record = run_closed_loop(
        EhssPlant(c_f=job.c_f), loop, job.stop, H, order=job.order, readback=True
    )
    return tracking_metrics(record["e1"], record["u"]), loop.delay


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=10.0)
    parser.add_argument("controllers", nargs="+", choices=sorted(CORES))
    parser.add_argument(
        "--predictors", nargs="+", default=["default"], choices=["default", "arx", "model"]
    )
    parser.add_argument("--confidence", type=float, help="the learned predictor's threshold")
    args = parser.parse_args(argv)
    print(
        "per case (slow c_f=0, slow 100, fast 0, fast 100): M_e GS / Jacobi [deg], ratio; "
        "chattering GS / Jacobi [V]; delay found GS, Jacobi"
    )
    with ProcessPoolExecutor(2) as pool:
        for controller in args.controllers:
            for choice in args.predictors:
                predictor = predictor_of(controller, choice)
                if predictor == "model" and controller in ("eso_bc", "pid"):
                    continue
                jobs = [
                    Job(controller, predictor, s, c_f, order, args.stop, args.confidence)
                    for s, c_f in CASES
                    for order in ("gs", "jacobi")
                ]
                results = list(pool.map(run_case, jobs))
                for i, (scenario, c_f) in enumerate(CASES):
                    (gs, d_gs), (jac, d_jac) = results[2 * i], results[2 * i + 1]
                    print(
                        f"{controller} {predictor:5s} {scenario} c_f={c_f:g}: M_e"
                        f" {gs['max_deg']:.4f} / {jac['max_deg']:.4f}"
                        f" ({jac['max_deg'] / gs['max_deg']:.3f}x), chattering"
                        f" {gs['chattering_v']:.4f} / {jac['chattering_v']:.4f} V,"
                        f" delay {d_gs}, {d_jac}",
                        flush=True,
                    )


if __name__ == "__main__":
    main()
