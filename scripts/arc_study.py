"""The ARC study: figures for slow/fast x c_f in {0, 100}, final and printed gains.

Runs the plant core and the ARC core in the plain closed loop (ehss.components.monolithic,
Gauss-Seidel) and prints M_e, mu_e, sigma_e of |e1| (deg, eqs. (62)-(64)), max |u|, mean |du| and
the chattering index, then the controller core's step cost. Example:

    .venv/bin/python scripts/arc_study.py                 # 0-20 s at 1 ms, both gain sets
    .venv/bin/python scripts/arc_study.py --step 1e-4     # the same law at 0.1 ms
    .venv/bin/python scripts/arc_study.py --rbf-smc       # the RBF-SMC configuration
    .venv/bin/python scripts/arc_study.py --set eta2=500  # one parameter changed
    .venv/bin/python scripts/arc_study.py --step 1e-4 --scaled   # gains scaled with the step
    .venv/bin/python scripts/arc_study.py --plain        # also the plain estimator
    .venv/bin/python scripts/arc_study.py --l-theta 3e7  # (27)'s gains from one Lipschitz L
    .venv/bin/python scripts/arc_study.py --true-initial-rates  # diagnostic: the start transient
    .venv/bin/python scripts/arc_study.py --true-initial-rates d2  # only d2'(0), the cause
    .venv/bin/python scripts/arc_study.py --trace slow 100  # the first 0.2 s of one case
    .venv/bin/python scripts/arc_study.py --plant theta_noise=1e-6 --plain  # encoder noise
"""

from __future__ import annotations

from typing import Any

import numpy as np
from study_runner import assignments, step_cost, study_parser

from controller_fmu.arc import ArcController, RbfSmcController
from controller_fmu.arc_parameters import (
    PLAIN_VELOCITY_FORM,
    PRINTED_ARC,
    step_scaled_gains,
)
from controller_fmu.levant import levant_gains
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import run_closed_loop
from ehss.studies.metrics import start_and_after_max_deg, tracking_metrics
from plant_fmu.model import EhssPlant

PAPER_SLOW_MAX_DEG = 0.0148  # Section 5.2.1, the proposed controller
RATE_CHOICES = ("both", "d1", "d2")  # --true-initial-rates
TARGETS = {("slow", 100.0): 0.03, ("fast", 100.0): 0.05, ("slow", 0.0): 0.045, ("fast", 0.0): 0.08}


class TrueInitialRates:
    """Diagnostic, not in the product: the ARC core whose observers (37) and differentiators
    (27), (28) start with the true initial rates of the disturbances (61), d1'(0) and d2'(0)
    (the values start at their true 0), or only those of one disturbance (``which`` "d1" or
    "d2"). The rest of the start error is then not the rate states' transient
    (docs/studies.md, "ARC: where the remaining maximum comes from")."""

    def __init__(self, controller: ArcController, plant: EhssPlant, which: str = "both") -> None:
        if which not in RATE_CHOICES:
            raise ValueError(f"which must be one of {RATE_CHOICES}, not {which!r}")
        self.controller = controller
        p = plant.params
        rate1 = p["d1_amplitude"] * p["d_frequency"] if which != "d2" else 0.0
        rate2 = p["d2_amplitude"] * p["d_frequency"] if which != "d1" else 0.0
        self.rates = (rate1, rate2)
        self.first = True

    def step(self, t: float, theta: float, p_L: float) -> float:
        c = self.controller
        u = c.step(t, theta, p_L)
        if self.first:  # the first call initialises the states; then set the rate states
            self.first = False
            rate1, rate2 = self.rates
            c.dob1.q, c.dob2.q = rate1, rate2
            if c.known_theta:  # its top state estimates the d1 residual's rate
                c.diff_theta.z[3] = rate1
            if c.known_x3:
                c.diff_x3.z[2] = rate2
        return u

    def diagnostics(self) -> dict[str, float]:
        return self.controller.diagnostics()


def run_case(
    cls: type,
    scenario: str,
    c_f: float,
    stop: float,
    step: float,
    gains: dict,
    true_initial_rates: str = "",
    plant_params: dict | None = None,
) -> dict:
    """One closed-loop run; returns the metrics plus the largest unclipped controller output and
    the largest |e1| [deg] over the start (0-0.5 s) and after it. ``true_initial_rates`` "both",
    "d1" or "d2" wraps the core in the diagnostic ``TrueInitialRates``; "" runs it as it is.
    ``plant_params`` are further plant parameters (measurement noise, say); the error is the
    true theta's, theta_true - x1d, which is the core's e1 when there is no noise."""
    plant = EhssPlant(c_f=c_f, **(plant_params or {}))
    controller = cls(**(SCENARIOS[scenario] | gains))
    if true_initial_rates:
        controller = TrueInitialRates(controller, plant, true_initial_rates)
    record = run_closed_loop(plant, controller, stop, step)
    e1_true = record["theta_true"] - record["theta_ref"]
    metrics = tracking_metrics(e1_true, record["u"])
    metrics["max_abs_u_unsat"] = float(np.max(np.abs(record["u_unsat"])))
    metrics["start_deg"], metrics["after_start_deg"] = start_and_after_max_deg(
        record["time"], e1_true
    )
    return metrics


def print_trace(
    cls: type,
    scenario: str,
    c_f: float,
    gains: dict,
    step: float,
    plant_params: dict | None = None,
    stop: float = 0.2,
) -> None:
    """The start of one case, every 4 ms: e1, the plant's omega, sigma, and d2 - d2_hat (the
    injected d2 of (61) minus the d2 observer's estimate, which also carries the networks'
    misfit)."""
    plant = EhssPlant(c_f=c_f, **(plant_params or {}))
    record = run_closed_loop(plant, cls(**(SCENARIOS[scenario] | gains)), stop, step)
    print(f"\nstart of {scenario} c_f={c_f:g} (every 4 ms)")
    print(f"{'t s':>7}{'e1 deg':>10}{'omega rad/s':>13}{'sigma':>10}{'d2 - d2_hat':>13}")
    every = max(1, round(4e-3 / step))
    columns = ("time", "e1", "omega", "sigma", "d2_hat")
    for t, e1, omega, sigma, d2_hat in zip(*(record[c][::every] for c in columns), strict=True):
        d2 = plant.disturbances(float(t))[1]
        print(f"{t:7.3f}{np.degrees(e1):+10.4f}{omega:+13.4f}{sigma:+10.1f}{d2 - d2_hat:13.0f}")
    e1_deg = np.degrees(np.abs(record["e1"]))
    k = int(np.argmax(e1_deg))
    print(
        f"max |e1| {e1_deg[k]:.4f} deg at t = {record['time'][k]:.3f} s; max |sigma| "
        f"{np.max(np.abs(record['sigma'])):.1f}; min omega {np.min(record['omega']):+.4f} rad/s"
    )


def core_step_cost(cls: type, gains: dict, n: int = 5000) -> tuple[float, float]:
    """Median and p99 of one core step [us], fed the samples of a recorded closed-loop run."""
    record = run_closed_loop(EhssPlant(c_f=0.0), cls(**(SCENARIOS["fast"] | gains)), n * 1e-3)
    columns = (record[name].tolist() for name in ("time", "theta", "p_L"))
    samples = zip(*columns, strict=True)
    return step_cost(cls(**(SCENARIOS["fast"] | gains)), samples)


def print_table(
    title: str, cls: type, gains: dict, stop: float, step: float, **options: Any
) -> None:
    """One table of the four cases; ``options`` go to ``run_case``."""
    print(f"\n{title} (0-{stop:g} s, step {step * 1e3:g} ms)")
    header = (
        f"{'case':<14}{'M_e deg':>9}{'mu_e deg':>10}{'sigma_e':>9}{'max|u| V':>10}"
        f"{'|u|unsat':>10}{'mean|du|':>10}{'chatter V':>11}{'target':>8}"
        f"{'0-0.5 s':>9}{'after':>8}"
    )
    print(header)
    for scenario in ("slow", "fast"):
        for c_f in (0.0, 100.0):
            label = scenario + " c_f=" + format(c_f, "g")
            try:
                m = run_case(cls, scenario, c_f, stop, step, gains, **options)
            except FloatingPointError as exc:  # the plant integrator gives up under chattering
                print(f"{label:<14}failed: {exc}", flush=True)
                continue
            print(
                f"{label:<14}{m['max_deg']:>9.4f}"
                f"{m['mean_deg']:>10.4f}{m['std_deg']:>9.4f}{m['max_abs_u']:>10.3f}"
                f"{m['max_abs_u_unsat']:>10.3g}{m['mean_abs_du']:>10.4f}"
                f"{m['chattering_v']:>11.4f}{TARGETS[(scenario, c_f)]:>8.3f}"
                f"{m['start_deg']:>9.4f}{m['after_start_deg']:>8.4f}",
                flush=True,
            )


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=20.0)
    parser.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    parser.add_argument("--rbf-smc", action="store_true", help="study the RBF-SMC configuration")
    parser.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help="override a parameter"
    )
    parser.add_argument(
        "--plant",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a plant parameter for every run: theta_noise=1e-6 (rad), p_L_noise=1e4 (Pa), ...",
    )
    parser.add_argument(
        "--scaled", action="store_true", help="scale eta2, phi and the differentiators with --step"
    )
    parser.add_argument(
        "--plain",
        action="store_true",
        help="also the plain estimator: the plain differentiator (27) with kappa1 10 ms",
    )
    parser.add_argument(
        "--l-theta", type=float, metavar="L", help="(27)'s gains from one Lipschitz L [rad/s4]"
    )
    parser.add_argument(
        "--l-x3", type=float, metavar="L", help="(28)'s gains from one Lipschitz L [rad/s5]"
    )
    parser.add_argument(
        "--true-initial-rates",
        nargs="?",
        const="both",
        default="",
        choices=RATE_CHOICES,
        help="diagnostic: start the rate states at the true d1'(0), d2'(0) of (61), or those of "
        "d1 or d2 alone",
    )
    parser.add_argument(
        "--trace",
        nargs=2,
        metavar=("SCENARIO", "C_F"),
        help="print the first 0.2 s of one case (slow|fast, 0|100) and stop",
    )
    parser.add_argument("--no-printed", action="store_true", help="skip the printed-gains table")
    parser.add_argument("--no-cost", action="store_true", help="skip the step-cost measurement")
    args = parser.parse_args(argv)
    cls = RbfSmcController if args.rbf_smc else ArcController
    name = "RBF-SMC" if args.rbf_smc else "ARC"
    print(f"paper, slow trajectory, proposed controller: M_e = {PAPER_SLOW_MAX_DEG} deg")
    overrides = assignments(parser, "--set", args.set, lambda g: cls(**g))
    plant = assignments(parser, "--plant", args.plant, lambda p: EhssPlant(**p))
    if plant:
        print(f"plant parameters in every run: {plant}")
    if args.l_theta:
        overrides |= {f"zeta{i + 1}": g for i, g in enumerate(levant_gains(3, args.l_theta))}
    if args.l_x3:
        overrides |= {f"xi{i + 1}": g for i, g in enumerate(levant_gains(2, args.l_x3))}
    if args.scaled:
        overrides = step_scaled_gains(args.step, cls(**overrides).params) | overrides
    if args.trace:
        scenario, c_f = args.trace
        if scenario not in SCENARIOS:
            parser.error(f"--trace: scenario must be one of {sorted(SCENARIOS)}, not {scenario!r}")
        try:
            c_f_value = float(c_f)
        except ValueError:
            parser.error(f"--trace: C_F must be a number, not {c_f!r}")
        print_trace(cls, scenario, c_f_value, overrides, args.step, plant)
        return
    title = f"{name}, final gains" + (f" with {overrides}" if overrides else "")
    if args.true_initial_rates:
        rates = "d1, d2" if args.true_initial_rates == "both" else args.true_initial_rates
        title += f", true initial rates of {rates} (diagnostic)"

    def table(title: str, gains: dict, **options: Any) -> None:
        print_table(title, cls, gains, args.stop, args.step, plant_params=plant, **options)

    table(title, overrides, true_initial_rates=args.true_initial_rates)
    if args.plain:
        table(
            f"{name}, the plain estimator: plain (27), kappa1 10 ms",
            overrides | PLAIN_VELOCITY_FORM,
        )
    if not args.no_printed:
        table(f"{name}, gains as printed", PRINTED_ARC)
        table(
            f"{name}, gains as printed, s' from the differentiator's acceleration",
            PRINTED_ARC | {"sigma_from_model": 0},
        )
    if not args.no_cost:
        median, p99 = core_step_cost(cls, {})
        print(f"\n{name} core step cost: median {median:.1f} us, p99 {p99:.1f} us")
        median, p99 = core_step_cost(cls, PRINTED_ARC)
        print(f"{name} core step cost, printed gains: median {median:.1f} us, p99 {p99:.1f} us")


if __name__ == "__main__":
    main()
