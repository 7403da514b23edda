"""Delay-compensation predictors in the Jacobi loop (docs/hosts.md, "Delay compensation").

Runs a controller core with the plant core in the plain Jacobi loop (one step of loop delay,
``ehss.components.monolithic.run_closed_loop(order="jacobi")``) on both trajectories and both
plants, with the compensation of ``controller_fmu/delay.py`` driven by one of the predictors below,
and prints M_e [deg] per case and the largest chattering index. ``none`` is the uncompensated
Jacobi loop,
``gs`` the Gauss-Seidel loop; ``arx`` and ``model`` are what the FMUs do with
delay_compensation = 1 (the online least-squares predictor, ``--forgetting``) and 2 (the core's
own model: ARC, RBF-SMC); ``oracle`` predicts with the plant's own next sample (``oracle-theta``
and ``oracle-p`` only one of the two, the other from ``arx``). The others are
the alternatives measured and not adopted:
``held-u`` is ``model`` with the core's observers and networks advanced on the command the plant
really held over the last interval (not the core's own latest), ``held-u-only`` that alone
without prediction, ``preview`` (ESO-BC) its law (59) with the reference at t + h on the samples
at t, ``full-jerk`` (ARC) ``model`` with the third derivative of theta taken as the whole rate of
the model's acceleration, x3' + f1_hat' + d1_hat', ``p-second`` ``model`` with a second-order p_L
term, the oil spring p_L'' = -(4 beta_e D_m / V_t) theta''.

    .venv/bin/python scripts/delay_study.py eso_bc taylor eso-model eso-state eso-held-u eso-law
    .venv/bin/python scripts/delay_study.py pid taylor extrapolate
    .venv/bin/python scripts/delay_study.py arc gs arx model --metrics
    .venv/bin/python scripts/delay_study.py arc_plain gs none arx model --metrics  # plain est.
    .venv/bin/python scripts/delay_study.py arc model taylor held-u held-u-only
    .venv/bin/python scripts/delay_study.py eso_bc held-u-only preview
    .venv/bin/python scripts/delay_study.py arc oracle-own-u oracle-theta oracle-p arx
"""

from __future__ import annotations

import argparse
import copy
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any, NamedTuple

import numpy as np
from study_runner import study_parser

from controller_fmu.arc import ArcController, RbfSmcController
from controller_fmu.arc_parameters import PLAIN_VELOCITY_FORM
from controller_fmu.delay import ArxPredictor, OneStepAhead
from controller_fmu.eso_bc import EsoBcController
from controller_fmu.pid import PidController
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import Compensated as FmuCompensation
from ehss.components.monolithic import run_closed_loop
from ehss.studies.metrics import tracking_metrics
from fmu_support.timegrid import snapped_interval
from plant_fmu.model import EhssPlant

H = 1e-3


def plain_arc(**parameters: float) -> ArcController:
    """The ARC with the plain differentiator (27), kappa1 = 10 ms (the plain estimator)."""
    return ArcController(**(parameters | PLAIN_VELOCITY_FORM))


CORES: dict[str, Callable[..., Any]] = {
    "arc": ArcController,
    "arc_plain": plain_arc,
    "rbf_smc": RbfSmcController,
    "eso_bc": EsoBcController,
    "pid": PidController,
}
Prediction = tuple[float, float]


def taylor(core: Any, theta: float, p_L: float, u: float) -> Prediction:
    """The first predictor: theta + h omega + h^2/2 acc, p_L + h p_L' from the diagnostics."""
    d = core.diagnostics()
    to_pa = core.params["J"] / core.params["D_m"]
    theta_ahead = theta + H * d.get("omega_est", 0.0) + 0.5 * H * H * d.get("acc_est", 0.0)
    return theta_ahead, p_L + H * d.get("x3_rate_est", 0.0) * to_pa


def extrapolate(core: Any, theta: float, p_L: float, u: float) -> Prediction:
    """Linear extrapolation of the samples, 2 y_k - y_k-1."""
    previous = getattr(core, "_previous_sample", (theta, p_L))
    core._previous_sample = (theta, p_L)
    return 2.0 * theta - previous[0], 2.0 * p_L - previous[1]


def _eso_rates(core: EsoBcController, p_L: float, u: float) -> tuple[float, float, float]:
    """x3, theta'' and x3' of the ESO-BC's nominal model (60) with the held u."""
    x3 = p_L * core.params["D_m"] / core.params["J"]
    acc = x3 + core.f10(core.x2_hat) + core.d1_hat
    sign_u = 1.0 if u > 0.0 else -1.0 if u < 0.0 else 0.0
    x3_rate = core.f20(core.x2_hat, x3) + core.g20(x3, sign_u) * u + core.d2_hat
    return x3, acc, x3_rate


def eso_model(core: Any, theta: float, p_L: float, u: float) -> Prediction:
    """A Taylor step of the ESO-BC's nominal model from the measurement."""
    _, acc, x3_rate = _eso_rates(core, p_L, u)
    theta_ahead = theta + H * core.x2_hat + 0.5 * H * H * acc + H**3 / 6.0 * x3_rate
    return theta_ahead, p_L + H * x3_rate * core.params["J"] / core.params["D_m"]


def eso_state(core: Any, theta: float, p_L: float, u: float) -> Prediction:
    """The same step from the ESO's own states x1_hat, x3_hat (zero predicted innovation)."""
    _, acc, x3_rate = _eso_rates(core, p_L, u)
    theta_ahead = core.x1_hat + H * core.x2_hat + 0.5 * H * H * acc + H**3 / 6.0 * x3_rate
    return theta_ahead, (core.x3_hat + H * x3_rate) * core.params["J"] / core.params["D_m"]


PREDICTORS: dict[str, Callable[[Any, float, float, float], Prediction]] = {
    "taylor": taylor,
    "extrapolate": extrapolate,
    "eso-model": eso_model,
    "eso-state": eso_state,
}


class Compensated:
    """controller_fmu.delay.OneStepAhead with another predictor (or the ESO-BC's law alone)."""

    def __init__(self, core: Any, variant: str) -> None:
        self.core, self.variant, self.u_held = core, variant, 0.0
        if variant in ("held-u", "full-jerk", "p-second"):
            core.enable_prediction()

    def step(self, t: float, theta: float, p_L: float) -> float:
        core = self.core
        u_now = core.step(t, theta, p_L)
        if self.variant == "preview":  # the law with the reference one step ahead
            diag = (core.theta_ref, core.e1)
            x3 = p_L * core.params["D_m"] / core.params["J"]
            core.u = u = core.control(t + H, theta, x3)
            core.theta_ref, core.e1 = diag
            return u
        if self.variant == "held-u-only":  # no prediction: the observers get the held u
            core.u, self.u_held = self.u_held, u_now
            return u_now
        if self.variant in ("eso-held-u", "held-u"):  # advance with the u the plant really holds
            core.u = self.u_held
        ahead = copy.deepcopy(core)
        if self.variant == "eso-law":  # the law at t + h on the ESO propagated by its model
            x3, acc, x3_rate = _eso_rates(core, p_L, self.u_held)
            ahead.x2_hat = core.x2_hat + H * acc
            ahead.x1_hat = core.x1_hat + H * core.x2_hat
            u = ahead.control(t + H, ahead.x1_hat, x3 + H * x3_rate)
        elif self.variant == "held-u":  # the core's own predictor
            u = ahead.step(t + H, *core.predict_measurements(H, self.u_held))
        elif self.variant == "p-second":  # p_L'' = -(4 beta_e D_m / V_t) theta'' (the oil spring)
            theta_ahead, p_ahead = core.predict_measurements(H, self.u_held)
            q = core.params
            acc = p_L * q["D_m"] / q["J"] + core.diag["f1_hat"] + core._observed[0]
            stiffness = 4.0 * q["beta_e_nom"] * q["D_m"] / q["V_t_nom"]
            u = ahead.step(t + H, theta_ahead, p_ahead - 0.5 * H * H * stiffness * acc)
        elif self.variant == "full-jerk":  # theta''' = d/dt (x3 + f1_hat + d1_hat), not x3' alone
            theta_ahead, p_ahead = core.predict_measurements(H, self.u_held)
            d = core.diagnostics()
            theta_ahead += H**3 / 6.0 * (d["df1_hat"] + core.dob1.rate)
            u = ahead.step(t + H, theta_ahead, p_ahead)

        else:
            predict = PREDICTORS.get(self.variant, eso_model)
            u = ahead.step(t + H, *predict(core, theta, p_L, self.u_held))
        self.u_held = u
        return u

    def diagnostics(self) -> dict[str, float]:
        return self.core.diagnostics()


class Oracle:
    """The compensation with the plant's own next sample as the prediction (a copy of the plant
    stepped with the held command), plus Gaussian errors of the given sizes: how accurate a
    predictor must be for a controller. ``oracle`` advances the core on the command the plant
    really held, ``oracle-own-u`` on its own latest, as ``model`` and ``arx`` do. With no error
    either is the Gauss-Seidel run but for the first interval, over which a Jacobi host holds
    u = 0. ``oracle-theta`` takes theta from the oracle and p_L from ``arx``, ``oracle-p`` the
    other way round (on the core's own latest u): which of the two predictions matters."""

    def __init__(
        self, core: Any, plant: EhssPlant, variant: str, error: tuple[float, float], seed: int
    ) -> None:
        self.core, self.plant, self.u_held, self.u_before = core, plant, 0.0, 0.0
        self.held_u = variant == "oracle"
        self.from_arx = {"oracle-theta": 1, "oracle-p": 0}.get(variant)  # the arx-predicted one
        self.arx = ArxPredictor(0.999) if self.from_arx is not None else None
        self.error = error
        self.rng = np.random.default_rng(seed)

    def step(self, t: float, theta: float, p_L: float) -> float:
        core = self.core
        core.step(t, theta, p_L)
        if self.held_u:
            core.u = self.u_held
        plant = copy.deepcopy(self.plant)
        t0, h = snapped_interval(t, H)
        plant.step(t0, h, self.u_held)
        theta_next, p_next = plant.measurement(t0 + h)
        theta_next += self.error[0] * self.rng.standard_normal()
        p_next += self.error[1] * self.rng.standard_normal()
        if self.arx is not None:
            arx = self.arx.predict(theta, p_L, self.u_held, self.u_before, H)
            if self.from_arx == 0:
                theta_next = arx[0]
            else:
                p_next = arx[1]
        self.u_before = self.u_held
        self.u_held = copy.deepcopy(core).step(t + H, theta_next, p_next)
        return self.u_held

    def diagnostics(self) -> dict[str, float]:
        return self.core.diagnostics()


class Job(NamedTuple):
    """One run: a controller, a variant, a case, and the study's settings."""

    controller: str
    variant: str
    scenario: str
    c_f: float
    stop: float
    after: float
    theta_noise: float = 0.0
    seed: int = 0
    oracle_error: tuple[float, float] = (0.0, 0.0)
    forgetting: float = 0.999


def run_case(job: Job) -> dict[str, float]:
    """One run's metrics; ``max_after`` is M_e over t >= ``after`` (past the start)."""
    core = CORES[job.controller](**SCENARIOS[job.scenario])
    plant = EhssPlant(c_f=job.c_f, theta_noise=job.theta_noise, noise_seed=job.seed)
    variant, stop, after = job.variant, job.stop, job.after
    order = "gs" if variant == "gs" else "jacobi"
    if variant in OneStepAhead.PREDICTORS:
        core = FmuCompensation(core, variant, H, job.forgetting)
    elif variant.startswith("oracle"):
        core = Oracle(core, plant, variant, job.oracle_error, job.seed)
    elif variant not in ("gs", "none"):
        core = Compensated(core, variant)
    record = run_closed_loop(plant, core, stop, H, order=order)
    metrics = tracking_metrics(record["e1"], record["u"])
    late = record["time"] >= after
    metrics["max_after"] = float(np.degrees(np.max(np.abs(record["e1"][late]))))
    return metrics


def _job(
    args: argparse.Namespace,
    variant: str,
    scenario: str,
    c_f: float,
    theta_noise: float = 0.0,
    seed: int = 0,
) -> Job:
    error = (float(args.oracle_error[0]), float(args.oracle_error[1]))
    return Job(
        args.controller,
        variant,
        scenario,
        c_f,
        args.stop,
        args.after,
        theta_noise,
        seed,
        error,
        args.forgetting,
    )


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=10.0)
    parser.add_argument("controller", choices=sorted(CORES))
    variants = ["gs", "none", *OneStepAhead.PREDICTORS, *PREDICTORS, "eso-held-u", "eso-law"]
    variants += ["held-u", "held-u-only", "preview", "full-jerk", "p-second"]
    variants += ["oracle", "oracle-own-u", "oracle-theta", "oracle-p"]
    parser.add_argument("variants", nargs="+", choices=variants)
    parser.add_argument(
        "--after", type=float, default=0.5, help="also M_e over t >= AFTER [s] (default 0.5)"
    )
    parser.add_argument(
        "--seeds",
        type=int,
        default=0,
        help="run each case with noise seeds 0..N-1 and print the median M_e and its range "
        "(how much M_e moves under a perturbation too small to matter; default: one run, no noise)",
    )
    parser.add_argument(
        "--theta-noise", type=float, default=1e-8, help="theta noise with --seeds [rad] (1e-8)"
    )
    parser.add_argument(
        "--oracle-error",
        nargs=2,
        type=float,
        default=(0.0, 0.0),
        metavar=("THETA", "P_L"),
        help="std. dev. of the Gaussian errors added to the oracle's prediction [rad, Pa]",
    )
    parser.add_argument(
        "--forgetting", type=float, default=0.999, help="forgetting factor of arx (0.999)"
    )
    parser.add_argument(
        "--metrics",
        action="store_true",
        help="one line per case: M_e, mu_e, sigma_e, max |u|, chattering",
    )
    args = parser.parse_args(argv)
    if not 0.0 <= args.after < args.stop:
        parser.error(f"--after must lie in [0, --stop), not {args.after:g} (--stop {args.stop:g})")
    cases = [(s, c_f) for s in ("slow", "fast") for c_f in (0.0, 100.0)]
    if args.metrics:
        _print_metrics(args, cases)
        return
    if args.seeds > 0:
        _print_spread(args, cases)
        return
    print(
        f"M_e [deg] slow c_f=0 / slow 100 / fast 0 / fast 100, the same over t >= {args.after:g} s,"
        " largest chattering [V]"
    )
    with ProcessPoolExecutor(2) as pool:
        for variant in args.variants:
            jobs = [_job(args, variant, s, c_f) for s, c_f in cases]
            metrics = list(pool.map(run_case, jobs))
            m_e = " / ".join(f"{m['max_deg']:.4f}" for m in metrics)
            late = " / ".join(f"{m['max_after']:.4f}" for m in metrics)
            chattering = max(m["chattering_v"] for m in metrics)
            print(
                f"{args.controller} {variant:12s} {m_e}  [{late}]  {chattering:.4f} V", flush=True
            )


def _print_metrics(args: argparse.Namespace, cases: list[tuple[str, float]]) -> None:
    """M_e, mu_e, sigma_e [deg] and the chattering index [V] of every case."""
    with ProcessPoolExecutor(2) as pool:
        for variant in args.variants:
            jobs = [_job(args, variant, s, c_f) for s, c_f in cases]
            for (scenario, c_f), m in zip(cases, pool.map(run_case, jobs), strict=True):
                print(
                    f"{args.controller} {variant:12s} {scenario} c_f={c_f:g}:"
                    f" M_e {m['max_deg']:.4f} mu_e {m['mean_deg']:.4f}"
                    f" sigma_e {m['std_deg']:.4f} deg,"
                    f" max|u| {m['max_abs_u']:.2f} V, chattering {m['chattering_v']:.4f} V",
                    flush=True,
                )


def _print_spread(args: argparse.Namespace, cases: list[tuple[str, float]]) -> None:
    """Median M_e per case over the seeds, with its range, and the largest chattering."""
    print(
        f"M_e [deg] median (min-max) over {args.seeds} seeds of {args.theta_noise:g} rad theta "
        "noise: slow c_f=0 / slow 100 / fast 0 / fast 100, largest chattering [V]"
    )
    with ProcessPoolExecutor(2) as pool:
        for variant in args.variants:
            cells = []
            chattering = 0.0
            for scenario, c_f in cases:
                jobs = [
                    _job(args, variant, scenario, c_f, args.theta_noise, seed)
                    for seed in range(args.seeds)
                ]
                metrics = list(pool.map(run_case, jobs))
                m_e = np.array([m["max_deg"] for m in metrics])
                chattering = max(chattering, *(m["chattering_v"] for m in metrics))
                cells.append(f"{np.median(m_e):.4f} ({m_e.min():.4f}-{m_e.max():.4f})")
            print(
                f"{args.controller} {variant:12s} {' / '.join(cells)}  {chattering:.4f} V",
                flush=True,
            )


if __name__ == "__main__":
    main()
