"""Where the ARC's slow true-friction maximum comes from on each member of the numerical-noise
ensemble (ssp/sweeps/sensitivity.toml): M_e, the time of the max, and the largest |e1| of each
half period of the reference (the other candidate events), GS and Jacobi, 0-20 s.
Run: .venv/bin/python scripts/arc_slow_max_event.py [--ssp fmus/arc_slow.ssp] [--stop 20]"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from study_runner import study_parser

from ehss.cosim.master import simulate_ssp

MEMBERS = [(10.0**-k, 0.0) for k in range(6, 13)] + [(1e-6, 1e-12)]
HALF = 2.0  # s: half a period of the slow reference, x1d = (pi/8) sin(pi t / 2)


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__, stop=20.0)
    parser.add_argument("--ssp", default="fmus/arc_slow.ssp", help="the ARC's slow package")
    args = parser.parse_args(argv)
    for order in ("gs", "jacobi"):
        print(f"ARC slow, c_f = 0, {order}: M_e [deg] at t [s]; the top three half-period peaks")
        for rel_tol, theta0 in MEMBERS:
            run = simulate_ssp(
                Path(args.ssp),
                overrides={"plant": {"c_f": 0.0, "rel_tol": rel_tol, "theta0": theta0}},
                order=order,
                record=["plant.theta_true", "ctrl.theta_ref"],
                stop=args.stop,
                quiet=True,
            )
            e = np.abs(run["plant.theta_true"] - run["ctrl.theta_ref"]) * 180.0 / math.pi
            t = run.time
            k = int(np.argmax(e))
            peaks = []
            for i in range(int(math.ceil(t[-1] / HALF))):
                sel = (t >= i * HALF) & (t < (i + 1) * HALF)
                if sel.any():
                    j = int(np.argmax(np.where(sel, e, -1.0)))
                    peaks.append((e[j], t[j]))
            top = sorted(peaks, reverse=True)[:3]
            print(
                f"  rel_tol {rel_tol:g} theta0 {theta0:g}: {e[k]:.5f} at {t[k]:.3f}; "
                + ", ".join(f"{v:.5f} at {s:.3f}" for v, s in top)
            )


if __name__ == "__main__":
    main()
