"""Where sensor noise enters the ARC's command: the law (43) term by term, in open loop.

The plant runs in closed loop with a noise-free ARC core (A); a second core (B) reads the same
samples plus the seeded theta and p_L noise of the plant model, and its command is not applied.
For each additive term of u = (numerator of (43) + switching term) / g2_hat, the script prints
the chattering index mean |second difference| [V] of B's term minus A's (after 0.5 s, or over
the second half of a shorter horizon), so the
noise each term carries into u without the loop's own response to it:

- x3: -(lambda + k) x3 / g2_hat, the measured x3 = D_m p_L / J (11);
- d1_hat: -(lambda + k) d1_hat / g2_hat and d1_rate: -d1_hat' / g2_hat, the d1 observer (37) fed by
  the differentiator (27);
- d2: -d2_hat / g2_hat, the d2 observer (37) fed by (28);
- e2: -k lambda e2 / g2_hat, the velocity estimate of (27);
- sw: the switching term -(eta1 sat(sigma/phi) + eta2 sigma) / g2_hat;
- nets: the network outputs f2_hat, (lambda + k) f1_hat, G1_hat, G2_hat, df1_hat over g2_hat.

    .venv/bin/python scripts/arc_noise_paths.py
    .venv/bin/python scripts/arc_noise_paths.py --l-theta 8e7 --set diff_substeps=30
"""

from __future__ import annotations

import numpy as np
from study_runner import study_parser

from controller_fmu.arc import ArcController
from controller_fmu.levant import levant_gains
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import snapped_interval
from plant_fmu.model import EhssPlant
from plant_fmu.noise import gaussian

H = 1e-3
SETTLE_S = 0.5
CASES = (("slow", 0.0), ("slow", 100.0), ("fast", 0.0), ("fast", 100.0))
TERMS = ("u", "x3", "d1_hat", "d1_rate", "d2", "e2", "sw", "nets")


def law_terms(core: ArcController, p_L: float, t: float) -> dict[str, float]:
    """The additive terms of the latest command of ``core`` (43), each over g2_hat [V]."""
    p, d = core.params, core.diag
    lam_k, g2 = p["lam"] + p["k"], d["g2_hat"]
    nets = d["f2_hat"] + lam_k * d["f1_hat"] + 0.5 * (d["G1_hat"] + d["G2_hat"]) + d["df1_hat"]
    d1_rate = core.dob1.rate if core.use_dob else 0.0
    return {
        "u": core.u,
        "x3": -lam_k * core._x3_per_pa * p_L / g2,
        "d1_hat": -lam_k * d["d1_hat"] / g2,
        "d1_rate": -d1_rate / g2,
        "d2": -d["d2_hat"] / g2,
        "e2": -p["k"] * p["lam"] * (d["omega_est"] - core.reference.derivatives(t)[1]) / g2,
        "sw": d["u_sw"],
        "nets": -nets / g2,
    }


def noise_paths(
    scenario: str, c_f: float, gains: dict[str, float], stop: float, noise: tuple[float, float]
) -> dict[str, float]:
    """Chattering index [V] of the noise part of each term of (43), ``noise`` = (theta [rad],
    p_L [Pa]) standard deviations, seed 0 as the plant's."""
    plant = EhssPlant(c_f=c_f)
    clean = ArcController(**(SCENARIOS[scenario] | gains))
    noisy = ArcController(**(SCENARIOS[scenario] | gains))
    rows: dict[str, list[float]] = {name: [] for name in TERMS}
    for k in range(round(stop / H)):
        t, h = snapped_interval(k * H, H)
        theta, p_L = plant.measurement(t)
        u = clean.step(t, theta, p_L)
        p_L_noisy = p_L + noise[1] * gaussian(0, 1, t)
        noisy.step(t, theta + noise[0] * gaussian(0, 0, t), p_L_noisy)
        a, b = law_terms(clean, p_L, t), law_terms(noisy, p_L_noisy, t)
        for name in TERMS:
            rows[name].append(b[name] - a[name])
        plant.step(t, h, u)
    first = min(round(SETTLE_S / H), len(rows["u"]) // 2)  # a short horizon keeps its end half
    return {name: float(np.mean(np.abs(np.diff(v[first:], 2)))) for name, v in rows.items()}


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=2.0)
    parser.add_argument("--theta-noise", type=float, default=1e-6, help="[rad] (1e-6)")
    parser.add_argument("--p-L-noise", type=float, default=1e4, help="[Pa] (1e4)")
    parser.add_argument(
        "--l-theta", type=float, metavar="L", help="(27)'s gains from one Lipschitz L [rad/s4]"
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help="an ARC parameter"
    )
    args = parser.parse_args(argv)
    try:
        gains = {k: float(v) for k, v in (item.split("=", 1) for item in args.set)}
        if args.l_theta:
            gains |= {f"zeta{i + 1}": g for i, g in enumerate(levant_gains(3, args.l_theta))}
        ArcController(**gains)
    except ValueError as exc:
        parser.error(f"--set: {exc}")
    noise = (args.theta_noise, args.p_L_noise)
    print(
        f"noise in each term of (43), open loop, theta {noise[0]:g} rad, p_L {noise[1]:g} Pa, "
        f"{SETTLE_S:g}-{args.stop:g} s: chattering index [V]"
    )
    print(f"  {'case':<14}" + "".join(f"{name:>9}" for name in TERMS))
    for scenario, c_f in CASES:
        res = noise_paths(scenario, c_f, gains, args.stop, noise)
        label = f"{scenario} c_f={c_f:g}"
        print(f"  {label:<14}" + "".join(f"{res[name]:9.4f}" for name in TERMS))


if __name__ == "__main__":
    main()
