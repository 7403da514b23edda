"""The ARC's g2 adaptation on plants of higher gain: g2_hat / g2 over time (beside Fig. 6).

The paper's answer to a plant gain unlike the nominal is the g2 network of (33), (36) and the G2
network of (46), (47); the core adds the plant-gain ratio estimate rho_hat (docs/deviations.md,
"The ARC's plant-gain estimate"). On plants whose valve gain k_t is ``--factors`` times Table
1's, slow trajectory, c_f = 0, Gauss-Seidel, 1 ms, this runs the default ARC and prints, per
plant, g2_hat / g2 at the start, at 0.5 s and its mean over the last second, the share of the gap
1 - g2_hat / g2 closed, and M_e [deg] and the chattering index [V]: the default (the estimate and
the networks), the networks alone (``gain_memory`` = 0) and neither (``gain_memory`` = 0,
gamma_g2 = gamma_G2 = 0); ``--rates`` adds faster g2 networks beside the estimate. g2 is the
plant's own, (D_m/J)(4 beta_e k_t / V_t) sqrt(P_s - sgn(u) p_L) of (10)-(12), at the sampled p_L
and the command held over the interval. ``--png`` writes the figure.

    .venv/bin/python scripts/arc_adaptation.py --png docs/figures/g2_adaptation_slow.png
    .venv/bin/python scripts/arc_adaptation.py --stop 5 --factors 1.5 --rates 10 100
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from study_runner import run_all, study_parser

from controller_fmu.arc import ArcController
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import run_closed_loop
from ehss.studies.metrics import tracking_metrics
from plant_fmu.model import EhssPlant
from plant_fmu.parameters import PLANT_PARAMETERS

K_T = next(p.default for p in PLANT_PARAMETERS if p.name == "k_t")


def true_g2(plant: EhssPlant, p_L: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The plant's g2 of (12) with the D_m/J factor: (D_m/J)(4 beta_e / V_t) k_t sqrt(P_s -
    sgn(u) p_L), sqrt(P_s) at u = 0 (the valve's flow law, eq. (10))."""
    p = plant.params
    coef = p["D_m"] / p["J"] * 4.0 * p["beta_e"] / p["V_t"] * p["k_t"]
    return coef * np.sqrt(np.maximum(p["P_s"] - np.sign(u) * p_L, 0.0))


def run(job: tuple[float, float, bool, float]) -> dict[str, np.ndarray | float]:
    """One run on the plant with k_t scaled by ``factor``; ``rate`` is gamma_g2 (and gamma_G2
    the default's when it is the default's, 0 when 0), ``estimate`` whether the gain ratio is
    estimated; returns the ratio trace and the metrics."""
    factor, rate, estimate, stop = job
    plant = EhssPlant(c_f=0.0, k_t=K_T * factor)
    gains = {"gamma_g2": rate} if rate > 0.0 else {"gamma_g2": 0.0, "gamma_G2": 0.0}
    gains |= {} if estimate else {"gain_memory": 0.0}
    record = run_closed_loop(plant, ArcController(**(SCENARIOS["slow"] | gains)), stop)
    u_held = np.concatenate(([0.0], record["u"][:-1]))  # the command over the sampled interval
    ratio = record["g2_hat"] / true_g2(plant, record["p_L"], u_held)
    m = tracking_metrics(record["theta_true"] - record["theta_ref"], record["u"])
    metrics = {"M_e": m["max_deg"], "chatter": m["chattering_v"]}
    return {"time": record["time"], "ratio": ratio} | metrics


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=10.0, jobs=2)
    parser.add_argument("--factors", type=float, nargs="+", default=[1.0, 1.5, 2.0, 2.5])
    parser.add_argument(
        "--rates", type=float, nargs="*", default=[], help="further gamma_g2 values to run"
    )
    parser.add_argument("--png", type=Path, help="write the figure here")
    args = parser.parse_args(argv)
    default_rate = ArcController().params["gamma_g2"]
    variants = [(default_rate, True), (default_rate, False), (0.0, False)]
    variants += [(rate, True) for rate in args.rates]
    jobs = [(f, r, e, args.stop) for f in args.factors for r, e in variants]
    results = dict(zip(jobs, run_all(run, jobs, args.jobs), strict=True))
    print(
        f"slow, c_f = 0, 0-{args.stop:g} s: g2_hat / g2 at t = 0, at 0.5 s and over the last "
        "second, the share of the gap closed, M_e [deg], chattering [V]"
    )
    for job, r in results.items():
        factor, rate, estimate, _ = job
        ratio, t = r["ratio"], r["time"]
        start, end = float(ratio[1]), float(np.mean(ratio[t >= t[-1] - 1.0]))
        half = float(ratio[min(np.searchsorted(t, 0.5), len(t) - 1)])
        closed = (end - start) / (1.0 - start) if abs(1.0 - start) > 1e-9 else math.nan
        label = ("estimate, " if estimate else "") + f"gamma_g2 {rate:g}"
        label += " (default)" if estimate and rate == default_rate else ""
        label += ", gamma_G2 0" if rate == 0.0 else ""
        print(
            f"  k_t x{factor:g}, {label:<38} g2_hat/g2 {start:.3f} -> {half:.3f} -> {end:.3f}, "
            f"closed {closed:+.1%}, M_e {r['M_e']:.4f} deg, chattering {r['chatter']:.4f} V"
        )
    if args.png:
        plot(results, default_rate, args.png)
        print(f"wrote {args.png}")


def plot(results: dict, default_rate: float, png: Path) -> None:
    """g2_hat / g2 against time, one line per plant: the default (solid) and the networks alone
    (dashed); the runs with neither are left out (their ratio is the datasheet's, constant but
    for p_L) and so are those of ``--rates``."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4))
    for (factor, rate, estimate, _), r in results.items():
        if rate != default_rate:
            continue
        style = "-" if estimate else "--"
        label = f"k_t x{factor:g}, " + ("default" if estimate else "networks alone")
        ax.plot(r["time"][1:], r["ratio"][1:], style, lw=1.0, label=label)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("g2_hat / g2")
    ax.set_title("ARC, slow trajectory, c_f = 0: g2_hat on plants of higher valve gain")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
