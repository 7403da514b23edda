"""The ARC's design criteria in one command: plant-gain margin, loop delay, sensor noise, nominal.

Each criterion runs the plant core and a controller core in the plain closed loop
(``ehss.components.monolithic.run_closed_loop``, 1 ms) and prints its figures against its limit
(docs/deviations.md, "The ARC's stability margins"):

- nominal: Gauss-Seidel, 0-``--stop-nominal`` s (20), M_e and the chattering index of the four
  cases against the goal and the floor;
- delay: Jacobi order (one step of loop delay) with ``delay_compensation`` 0, 1 (the learned
  predictor) and 2 (the core's model), M_e over its Gauss-Seidel figure (limit 1.5) and the
  chattering index (limit 0.02 V), both trajectories, both plants (c_f = 0, 100);
- noise: theta noise 1e-6 rad and p_L noise 1e4 Pa together, M_e over the noise-free figure
  (limit 1.25) and the chattering index (limit 0.03 V);
- gain: the plant-gain factor f applied through k_t, through 4 beta_e / V_t (beta_e), through both
  (sqrt(f) on each) and the friction B, tau_c0, tau_s0 together +-30 % (the plants of
  ssp/sweeps/margins.toml), c_f = 0, both trajectories, both
  orders (the ARC in Jacobi order with ``--jacobi-compensation``, the ESO-BC's bare core
  uncompensated; with ``--readback`` both through the readback, as their FMUs run them); a plant
  holds when M_e <= 2x the controller's own nominal max (Gauss-Seidel, as docs/robustness.md's
  margins) and the chattering index <= 0.02 V. The ARC must hold wherever the ESO-BC does;
- analysis: the stable plant-gain range of the sampled loop with exact states
  (``sampled_gain_range``);
- draws (only when asked for): the delay criterion on 17 plants within 2 % of Table 1's k_t
  (``--draw-parameters``: of other parameters too, each its own ensemble; the friction B, tau_c0,
  tau_s0 together on 9 plants within 10 %); ``--readback``: the Jacobi runs as the FMUs run
  them with the readback connected;
- frontier (only when asked for): the short probes of the frontier tables (``frontier``).

    .venv/bin/python scripts/arc_margins.py                       # every criterion, the default
    .venv/bin/python scripts/arc_margins.py --only analysis delay --set lam=500
    .venv/bin/python scripts/arc_margins.py --only gain --factors 1 2 --stop 4
    .venv/bin/python scripts/arc_margins.py --only draws --stop 3
    .venv/bin/python scripts/arc_margins.py --only draws --stop 3 \
        --draw-parameters k_t beta_e J V_t friction [--readback]
    .venv/bin/python scripts/arc_margins.py --only gain --readback --factors 1.96 2 2.04
    .venv/bin/python scripts/arc_margins.py --only frontier --set lam=500 --l-theta 6e7
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from typing import Any, NamedTuple

import numpy as np
from study_runner import assignments, study_parser

from controller_fmu.arc import ArcController
from controller_fmu.delay import OneStepAhead
from controller_fmu.eso_bc import EsoBcController
from controller_fmu.levant import levant_gains
from controller_fmu.readback import ReadbackLoop
from controller_fmu.slaves import DELAY_FORGETTING, ArcControllerSlave, EsoBcControllerSlave
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import Compensated, run_closed_loop
from ehss.studies.metrics import tracking_metrics
from plant_fmu.model import EhssPlant
from plant_fmu.parameters import PLANT_PARAMETERS

H = 1e-3
CHATTER_LIMIT_V = 0.02
NOISE_CHATTER_LIMIT_V = 0.03
DELAY_RATIO = 1.5
NOISE_RATIO = 1.25
GAIN_RATIO = 2.0
NOISE = {"theta_noise": 1e-6, "p_L_noise": 1e4}
CASES = (("slow", 0.0), ("slow", 100.0), ("fast", 0.0), ("fast", 100.0))
GOAL_DEG = {("slow", 0.0): 0.045, ("fast", 0.0): 0.08, ("slow", 100.0): 0.05, ("fast", 100.0): 0.05}
FLOOR_DEG = {("slow", 0.0): 0.06, ("fast", 0.0): 0.09, ("slow", 100.0): 0.06, ("fast", 100.0): 0.06}
FACTORS = (0.5, 0.7, 1.0, 1.5, 2.0, 2.5)
PATHS = ("k_t", "beta_e", "both")
FRICTION = ("B", "tau_c0", "tau_s0")  # scaled together by the "friction" variant
CONTROLLERS: dict[str, Callable[..., Any]] = {"ARC": ArcController, "ESO-BC": EsoBcController}
# the predictor each controller FMU compensates a detected delay with (its delay_predictor default)
FMU_DELAY_PREDICTOR = {
    "ARC": ArcControllerSlave.DELAY_PREDICTOR,
    "ESO-BC": EsoBcControllerSlave.DELAY_PREDICTOR,
}
_PLANT_DEFAULTS = {p.name: p.default for p in PLANT_PARAMETERS}


def sampled_gain_range(
    lam: float, k: float, eta2: float, delay: int = 0, step: float = H
) -> tuple[float, float] | None:
    """The range of plant-gain factors g = g2 / g2_hat around 1 over which the sampled surface
    loop is stable, or None when it is unstable at g = 1.

    The law (43) with exact states makes the tracking error a triple integrator,
    e1''' = g v, driven through a zero-order hold by v = -(K1 e1 + K2 e2 + K3 e3) with the gains
    of the continuous poles lambda, k, eta2 of (14), (15), (43): K1 = lambda k eta2,
    K2 = lambda k + eta2 (lambda + k), K3 = lambda + k + eta2 (the direct x3 feedback).
    ``delay`` = 1 adds one sample of loop delay (Jacobi order). ``eta2`` is the reaching gain
    in effect around sigma = 0: inside the boundary layer sat(sigma / phi) that is
    eta2 + eta1 / phi. The loop is conditionally stable (in continuous time too: by Routh it
    needs g > K1 / (K2 K3)), so both ends are found by bisection of the spectral radius, the
    upper one up to g = 20.
    """
    if delay not in (0, 1):
        raise ValueError(f"delay must be 0 or 1 samples, not {delay!r}")
    t = step
    a = np.array([[1.0, t, t * t / 2.0], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
    b = np.array([t**3 / 6.0, t * t / 2.0, t])
    gains = np.array([eta2 * lam * k, lam * k + eta2 * (lam + k), lam + k + eta2])

    def stable(g: float) -> bool:
        if delay == 0:
            m = a - g * np.outer(b, gains)
        else:  # state [e, u_held]: the command computed at t_k is applied over [t_k+1, t_k+2]
            m = np.zeros((4, 4))
            m[:3, :3] = a
            m[:3, 3] = g * b
            m[3, :3] = -gains
        return float(np.max(np.abs(np.linalg.eigvals(m)))) < 1.0

    if not stable(1.0):
        return None

    def edge(inside: float, outside: float) -> float:
        for _ in range(50):
            mid = 0.5 * (inside + outside)
            inside, outside = (mid, outside) if stable(mid) else (inside, mid)
        return inside

    high = 20.0 if stable(20.0) else edge(1.0, 20.0)
    return edge(1.0, 0.0), high


def effective_reaching_gain(params: dict[str, float]) -> float:
    """eta2 plus the slope eta1 / phi of the switching term inside its boundary layer (43)."""
    phi = params["phi"]
    return params["eta2"] + (params["eta1"] / phi if phi > 0.0 else math.inf)


def plant_variant(path: str, factor: float) -> dict[str, float]:
    """Plant parameters of one margins-study plant: the plant-gain factor through k_t, through
    4 beta_e / V_t (beta_e), through both (sqrt(factor) on each), or the friction scaled."""
    d = _PLANT_DEFAULTS
    if path == "k_t":
        return {"k_t": d["k_t"] * factor}
    if path == "beta_e":
        return {"beta_e": d["beta_e"] * factor}
    if path == "both":
        return {"k_t": d["k_t"] * math.sqrt(factor), "beta_e": d["beta_e"] * math.sqrt(factor)}
    if path == "friction":
        return {name: d[name] * factor for name in FRICTION}
    raise ValueError(f"unknown plant variant {path!r}")


class Run(NamedTuple):
    """One closed-loop run of the study."""

    controller: str
    scenario: str
    c_f: float
    stop: float
    order: str = "gs"
    compensation: int = 0
    plant: tuple[tuple[str, float], ...] = ()
    gains: tuple[tuple[str, float], ...] = ()
    readback: bool = False  # run as the FMUs do with the readback connected (ReadbackLoop)


def run(job: Run) -> tuple[float, float]:
    """M_e [deg] of the true theta and the chattering index [V]; inf where the run fails."""
    plant = EhssPlant(c_f=job.c_f, **dict(job.plant))
    gains = dict(job.gains) if job.controller == "ARC" else {}
    core = CONTROLLERS[job.controller](**(SCENARIOS[job.scenario] | gains))
    if job.readback:  # the controller FMU's loop: it sees the delay and picks its compensation
        predictor = OneStepAhead.PREDICTORS[FMU_DELAY_PREDICTOR[job.controller] - 1]
        core = ReadbackLoop(core, predictor, None, DELAY_FORGETTING.default)
    elif job.compensation:
        core = Compensated(core, OneStepAhead.PREDICTORS[job.compensation - 1], H)
    try:
        record = run_closed_loop(plant, core, job.stop, H, order=job.order, readback=job.readback)
    except FloatingPointError:  # the plant integrator gives up under a limit cycle
        return math.inf, math.inf
    m = tracking_metrics(record["theta_true"] - record["theta_ref"], record["u"])
    return m["max_deg"], m["chattering_v"]


def run_all(jobs: list[Run], workers: int) -> dict[Run, tuple[float, float]]:
    """Every run, ``workers`` processes."""
    if workers <= 1:
        return {job: run(job) for job in jobs}
    with ProcessPoolExecutor(workers) as pool:
        return dict(zip(jobs, pool.map(run, jobs), strict=True))


def _label(scenario: str, c_f: float) -> str:
    return f"{scenario} c_f={c_f:g}"


def nominal(args: argparse.Namespace, gains: tuple) -> None:
    jobs = [Run("ARC", s, c_f, args.stop_nominal, gains=gains) for s, c_f in CASES]
    res = run_all(jobs, args.jobs)
    print(f"\nnominal: Gauss-Seidel, 0-{args.stop_nominal:g} s (limit {CHATTER_LIMIT_V} V)")
    for job in jobs:
        key = (job.scenario, job.c_f)
        m_e, chatter = res[job]
        verdict = "goal" if m_e <= GOAL_DEG[key] else "floor" if m_e <= FLOOR_DEG[key] else "MISS"
        verdict += "" if chatter <= CHATTER_LIMIT_V else ", CHATTERS"
        print(
            f"  {_label(*key):<14} M_e {m_e:.4f} deg  chattering {chatter:.4f} V  "
            f"goal {GOAL_DEG[key]} floor {FLOOR_DEG[key]}: {verdict}"
        )


def delay(args: argparse.Namespace, gains: tuple) -> None:
    jobs = [
        Run("ARC", s, c_f, args.stop, order, comp, gains=gains)
        for s, c_f in CASES
        for order, comp in (("gs", 0), ("jacobi", 0), ("jacobi", 1), ("jacobi", 2))
    ]
    res = run_all(jobs, args.jobs)
    print(
        f"\ndelay: Jacobi / Gauss-Seidel M_e (limit {DELAY_RATIO}) and chattering [V] "
        f"(limit {CHATTER_LIMIT_V}), 0-{args.stop:g} s"
    )
    for s, c_f in CASES:
        gs = res[Run("ARC", s, c_f, args.stop, "gs", 0, gains=gains)]
        cells = [f"GS {gs[0]:.4f} deg {gs[1]:.4f} V"]
        for comp in (0, 1, 2):
            m_e, chatter = res[Run("ARC", s, c_f, args.stop, "jacobi", comp, gains=gains)]
            ok = m_e <= DELAY_RATIO * gs[0] and chatter <= CHATTER_LIMIT_V
            cells.append(
                f"dc={comp} {m_e:.4f} deg x{m_e / gs[0]:.2f} {chatter:.4f} V {'ok' if ok else '--'}"
            )
        print(f"  {_label(s, c_f):<14} " + " | ".join(cells))


# factors of the near-nominal plants of the delay ensembles: within 2 % of Table 1 (the friction
# within 10 %)
DRAW_FACTORS = tuple(0.98 + 0.0025 * i for i in range(17))
FRICTION_DRAW_FACTORS = tuple(0.9 + 0.025 * i for i in range(9))


def draw_plants(parameter: str) -> list[tuple[float, dict[str, float]]]:
    """The ensemble of ``parameter`` (a plant parameter, or ``friction``): (factor, plant)."""
    if parameter == "friction":
        return [(f, plant_variant("friction", f)) for f in FRICTION_DRAW_FACTORS]
    return [(f, {parameter: _PLANT_DEFAULTS[parameter] * f}) for f in DRAW_FACTORS]


def delay_draws(args: argparse.Namespace, gains: tuple) -> None:
    """The delay criterion over near-nominal plants (k_t x 0.98-1.02, 17 plants, and the
    ensembles of ``--draw-parameters``): where a case's maximum is a break-away from stiction,
    its Jacobi / Gauss-Seidel ratio is a draw over them. ``--readback``: the Jacobi runs as the
    FMUs with the readback connected run them (``ReadbackLoop``: the delay detected from the
    start, then the learned predictor)."""
    ensembles = {name: draw_plants(name) for name in args.draw_parameters}
    jacobi = "Jacobi through the readback" if args.readback else "Jacobi (learned predictor)"
    jobs = {
        (name, s, c_f, f, order): Run(
            "ARC",
            s,
            c_f,
            args.stop,
            order,
            int(order == "jacobi" and not args.readback),
            tuple(plant.items()),
            gains,
            readback=order == "jacobi" and args.readback,
        )
        for name, plants in ensembles.items()
        for s, c_f in CASES
        for f, plant in plants
        for order in ("gs", "jacobi")
    }
    res = run_all(list(jobs.values()), args.jobs)
    for name, plants in ensembles.items():
        factors = [f for f, _ in plants]
        print(
            f"\ndelay draws: {jacobi} / Gauss-Seidel M_e on {len(plants)} "
            f"plants {name} x {factors[0]:g}-{factors[-1]:g}, 0-{args.stop:g} s "
            f"(limit {DELAY_RATIO})"
        )
        for s, c_f in CASES:
            ratios = [
                res[jobs[name, s, c_f, f, "jacobi"]][0] / res[jobs[name, s, c_f, f, "gs"]][0]
                for f in factors
            ]
            chatter = max(res[jobs[name, s, c_f, f, "jacobi"]][1] for f in factors)
            above = sum(r > DELAY_RATIO for r in ratios)
            print(
                f"  {_label(s, c_f):<14} ratio {min(ratios):.2f}-{max(ratios):.2f}, median "
                f"{float(np.median(ratios)):.2f}, above {DELAY_RATIO}: {above} of {len(ratios)}; "
                f"chattering up to {chatter:.4f} V"
            )


def noise(args: argparse.Namespace, gains: tuple) -> None:
    plant = tuple(NOISE.items())
    jobs = [Run("ARC", s, c_f, args.stop, gains=gains) for s, c_f in CASES]
    jobs += [Run("ARC", s, c_f, args.stop, plant=plant, gains=gains) for s, c_f in CASES]
    res = run_all(jobs, args.jobs)
    print(
        f"\nnoise: theta 1e-6 rad and p_L 1e4 Pa, M_e over the noise-free figure (limit "
        f"{NOISE_RATIO}), chattering (limit {NOISE_CHATTER_LIMIT_V} V), 0-{args.stop:g} s"
    )
    for s, c_f in CASES:
        clean = res[Run("ARC", s, c_f, args.stop, gains=gains)]
        m_e, chatter = res[Run("ARC", s, c_f, args.stop, plant=plant, gains=gains)]
        ok = m_e <= NOISE_RATIO * clean[0] and chatter <= NOISE_CHATTER_LIMIT_V
        print(
            f"  {_label(s, c_f):<14} noise-free {clean[0]:.4f} deg {clean[1]:.4f} V | noisy "
            f"{m_e:.4f} deg x{m_e / clean[0]:.2f} {chatter:.4f} V {'ok' if ok else '--'}"
        )


def gain_plants(factors: Iterable[float]) -> list[tuple[str, float]]:
    """(path, factor) of every plant of the gain criterion, the nominal plant first."""
    plants = [("k_t", 1.0)]
    plants += [(p, f) for p in PATHS for f in factors if f != 1.0]
    return plants + [("friction", 0.7), ("friction", 1.3)]


def gain(args: argparse.Namespace, gains: tuple) -> None:
    plants = gain_plants(args.factors)
    orders = {"ARC": (("gs", 0), ("jacobi", args.jacobi_compensation))}
    orders["ESO-BC"] = (("gs", 0), ("jacobi", 0))

    def job(name: str, s: str, order: tuple[str, int], plant: tuple[str, float]) -> Run:
        params = tuple(plant_variant(*plant).items())
        if args.readback and order[0] == "jacobi":  # as the FMUs run it: from its readback
            return Run(name, s, 0.0, args.stop, "jacobi", 0, params, gains, readback=True)
        return Run(name, s, 0.0, args.stop, order[0], order[1], params, gains)

    jobs = [
        job(name, s, order, plant)
        for name in CONTROLLERS
        for s in ("slow", "fast")
        for order in orders[name]
        for plant in plants
    ]
    res = run_all(jobs, args.jobs)
    print(
        f"\ngain: M_e [deg] / chattering [V], c_f = 0, 0-{args.stop:g} s; '*' holds (M_e <= "
        f"{GAIN_RATIO}x the controller's nominal Gauss-Seidel M_e, chattering <= "
        f"{CHATTER_LIMIT_V} V); "
        + (
            "Jacobi through the readback, as the FMUs run them"
            if args.readback
            else f"ARC Jacobi with delay_compensation = {args.jacobi_compensation}"
        )
    )
    missing = []
    for s in ("slow", "fast"):
        for i in range(2):
            print(f"  {s}, {orders['ARC'][i][0]}:")
            held: dict[str, dict[tuple[str, float], bool]] = {}
            for name in CONTROLLERS:
                nominal_m = res[job(name, s, orders[name][0], plants[0])][0]  # Gauss-Seidel
                held[name] = {}
                for plant in plants:
                    m_e, chatter = res[job(name, s, orders[name][i], plant)]
                    ok = m_e <= GAIN_RATIO * nominal_m and chatter <= CHATTER_LIMIT_V
                    held[name][plant] = ok
            for path in (*PATHS, "friction"):
                cells = []
                for plant in plants:
                    if plant[0] != path and plant != plants[0]:
                        continue
                    if path == "friction" and plant == plants[0]:
                        continue
                    arc = res[job("ARC", s, orders["ARC"][i], plant)]
                    eso = res[job("ESO-BC", s, orders["ESO-BC"][i], plant)]
                    mark = {n: "*" if held[n][plant] else " " for n in CONTROLLERS}
                    cells.append(
                        f"{plant[1]:g}: ARC {arc[0]:.3f}/{arc[1]:.3f}{mark['ARC']} "
                        f"ESO {eso[0]:.3f}/{eso[1]:.3f}{mark['ESO-BC']}"
                    )
                    if held["ESO-BC"][plant] and not held["ARC"][plant]:
                        missing.append(f"{s} {orders['ARC'][i][0]} {plant[0]} x{plant[1]:g}")
                print(f"    {path:<7}" + " | ".join(cells))
            for name in CONTROLLERS:
                print(f"    {name} holds the gain factors: {_range(held[name], plants)}")
    print("  ARC misses where the ESO-BC holds: " + (", ".join(missing) or "none"))


def _range(held: dict[tuple[str, float], bool], plants: list[tuple[str, float]]) -> str:
    """Per path, the contiguous factor range around 1 that holds."""
    parts = []
    for path in PATHS:
        factors = sorted({1.0} | {f for p, f in plants if p == path})
        ok = {f: held[(path, f)] if f != 1.0 else held[plants[0]] for f in factors}
        if not ok[1.0]:
            parts.append(f"{path} none")
            continue
        i = factors.index(1.0)
        lo = hi = i
        while lo > 0 and ok[factors[lo - 1]]:
            lo -= 1
        while hi < len(factors) - 1 and ok[factors[hi + 1]]:
            hi += 1
        parts.append(f"{path} {factors[lo]:g}-{factors[hi]:g}")
    return ", ".join(parts)


def analysis(args: argparse.Namespace, gains: tuple) -> None:
    p = ArcController(**dict(gains)).params
    eta2 = effective_reaching_gain(p)
    lam, k = p["lam"], p["k"]
    print(
        f"\nanalysis: sampled loop with exact states, lambda {lam:g}, k {k:g}, eta2 + eta1/phi "
        f"{eta2:g} /s (direct x3 gain (lambda + k + eta2) T = {(lam + k + eta2) * H:.3f})"
    )
    for d in (0, 1):
        bounds = sampled_gain_range(lam, k, eta2, d)
        text = "unstable at g = 1" if bounds is None else f"{bounds[0]:.3f}-{bounds[1]:.2f}"
        print(f"  stable plant-gain factors g2 / g2_hat, {d} sample(s) of delay: {text}")


STIFFER = {"beta_e": 1.3, "V_t": 0.8, "B": 0.7, "k_t": 1.2}  # factors: g2 about 1.95 times


def frontier(args: argparse.Namespace, gains: tuple) -> None:
    """The short probes of the frontier tables in docs/deviations.md (slow trajectory): theta
    noise alone (c_f = 100, 1.5 s), the stiffer plant (c_f = 0, 2.5 s), beta_e x 2 (3 s), Jacobi
    order with the learned predictor on B x 0.7 and tau_s0 x 1.3 (3 s), theta and p_L noise
    (c_f = 100, 3 s), and the nominal plant (c_f = 100 and 0, 10 s)."""
    d = _PLANT_DEFAULTS
    stiffer = tuple((name, d[name] * f) for name, f in STIFFER.items())
    probes = {
        "theta noise": Run("ARC", "slow", 100.0, 1.5, plant=(("theta_noise", 1e-6),)),
        "stiffer plant": Run("ARC", "slow", 0.0, 2.5, plant=stiffer),
        "beta_e x2": Run("ARC", "slow", 0.0, 3.0, plant=(("beta_e", 2.0 * d["beta_e"]),)),
        "Jacobi B x0.7": Run("ARC", "slow", 0.0, 3.0, "jacobi", 1, (("B", 0.7 * d["B"]),)),
        "Jacobi tau_s0 x1.3": Run(
            "ARC", "slow", 0.0, 3.0, "jacobi", 1, (("tau_s0", 1.3 * d["tau_s0"]),)
        ),
        "theta+p_L noise": Run("ARC", "slow", 100.0, 3.0, plant=tuple(NOISE.items())),
        "nominal c_f=100": Run("ARC", "slow", 100.0, 10.0),
        "nominal c_f=0": Run("ARC", "slow", 0.0, 10.0),
    }
    jobs = {name: job._replace(gains=gains) for name, job in probes.items()}
    res = run_all(list(jobs.values()), args.jobs)
    print("\nfrontier probes, slow trajectory: M_e [deg] / chattering [V]")
    for name, job in jobs.items():
        m_e, chatter = res[job]
        print(f"  {name:<20} {m_e:.4f} / {chatter:.4f}  ({job.stop:g} s, c_f = {job.c_f:g})")


SECTIONS = {
    "analysis": analysis,
    "nominal": nominal,
    "delay": delay,
    "draws": delay_draws,
    "noise": noise,
    "gain": gain,
    "frontier": frontier,
}


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=10.0, jobs=2)
    parser.add_argument(
        "--only",
        nargs="+",
        choices=list(SECTIONS),
        default=[name for name in SECTIONS if name not in ("frontier", "draws")],
    )
    parser.add_argument("--stop-nominal", type=float, default=20.0, help="nominal [s] (20)")
    parser.add_argument("--factors", type=float, nargs="+", default=list(FACTORS))
    parser.add_argument(
        "--draw-parameters",
        nargs="+",
        choices=("k_t", "beta_e", "J", "V_t", "friction"),
        default=["k_t"],
        help="the ensembles of --only draws (k_t)",
    )
    parser.add_argument(
        "--readback",
        action="store_true",
        help="--only draws, gain: the Jacobi runs through the readback, as the FMUs run them "
        "(in place of --jacobi-compensation; --only delay, noise, nominal are unaffected)",
    )
    parser.add_argument(
        "--jacobi-compensation",
        type=int,
        choices=(0, 1, 2),
        default=1,
        help="the ARC's delay_compensation in the gain criterion's Jacobi runs (1)",
    )
    parser.add_argument(
        "--l-theta", type=float, metavar="L", help="(27)'s gains from one Lipschitz L [rad/s4]"
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help="an ARC parameter"
    )
    args = parser.parse_args(argv)
    zeta = levant_gains(3, args.l_theta) if args.l_theta else ()
    extra = {f"zeta{i + 1}": g for i, g in enumerate(zeta)}
    checked = assignments(parser, "--set", args.set, lambda g: ArcController(**g), extra)
    gains = tuple(checked.items())
    for name in args.only:
        SECTIONS[name](args, gains)


if __name__ == "__main__":
    main()
