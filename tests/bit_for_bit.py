"""Bit-for-bit fingerprints of the closed loops, for exact rewrites of the cores.

Each loop (``fmus/<loop>_slow.ssp``: plant + controller FMUs under the master, Gauss-Seidel,
1 kHz, ``STOP`` s; each also in Jacobi order, ``<loop>_jacobi``, where its readback finds one
step of loop delay and the one-step-ahead compensation runs: the learned predictor for the ARC,
ESO-BC and PID, the core's own model for the RBF-SMC) is run and every
recorded output (u, the controller's diagnostics, the plant's
outputs) is reduced to the SHA-256 of its float64 bytes; the plant core is also run on its own
under a valve input that sweeps through saturation and stick-slip. ``tests/test_bit_for_bit.py``
compares a run with the stored fingerprints (``tests/bit_for_bit.json``): a rewrite that is meant
to keep the arithmetic must match them exactly.

When the control law or the plant changes on purpose, regenerate the fingerprints from the new
code and commit them with the change:

    .venv/bin/python -m tests.bit_for_bit --write     # builds the FMUs in a temporary folder
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import tempfile
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).with_name("bit_for_bit.json")
LOOPS = ("arc", "rbf_smc", "eso_bc", "pid")
JACOBI_LOOPS = LOOPS  # stored as "<loop>_jacobi"
STOP = 2.0  # [s]
STEP = 1e-3  # [s]


def digest(values: np.ndarray) -> str:
    """SHA-256 of the values as little-endian float64 bytes."""
    return hashlib.sha256(np.ascontiguousarray(values, dtype="<f8").tobytes()).hexdigest()


def loop_fingerprint(fmus_dir: Path, loop: str, order: str = "gs") -> dict[str, str]:
    """Every recorded column of one closed loop (and its time axis), hashed."""
    from ehss.cosim.master import simulate_ssp

    ssp = Path(fmus_dir) / f"{loop}_slow.ssp"
    result = simulate_ssp(ssp, stop=STOP, step=STEP, order=order, quiet=True)
    if not result.complete:
        raise RuntimeError(f"{loop}: the run stopped early: {result.error}")
    return {name: digest(column) for name, column in result.columns().items()}


def plant_fingerprint() -> dict[str, str]:
    """The plant core alone, 2 s under u(t) = 12 sin(2 pi 3 t) sin(2 pi 0.7 t) V (saturating at
    +-10 V, reversing, resting near zero): theta, omega, p_L and the solver's step memory."""
    from plant_fmu.model import EhssPlant

    plant = EhssPlant()
    n = round(STOP / STEP)
    rows = np.empty((n, 5))
    for k in range(n):
        t = k * STEP
        u = 12.0 * math.sin(2 * math.pi * 3.0 * t) * math.sin(2 * math.pi * 0.7 * t)
        plant.step(t, STEP, u)
        rows[k] = (plant.theta, plant.omega, plant.p_L, plant.h_internal, plant.u_applied)
    names = ("theta", "omega", "p_L", "h_internal", "u_applied")
    return {name: digest(rows[:, j]) for j, name in enumerate(names)}


def fingerprints(fmus_dir: Path) -> dict[str, dict[str, str]]:
    """The fingerprint of every loop and of the plant core on its own."""
    out = {loop: loop_fingerprint(fmus_dir, loop) for loop in LOOPS}
    for loop in JACOBI_LOOPS:
        out[f"{loop}_jacobi"] = loop_fingerprint(fmus_dir, loop, "jacobi")
    out["plant"] = plant_fingerprint()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"store them in {GOLDEN.name}")
    parser.add_argument("--fmus", type=Path, help="built FMUs and packages (default: build anew)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="ehss_bits_") as tmp:
        fmus = args.fmus
        if fmus is None:
            from ehss.components.build import build_all
            from ehss.components.packages import build_packages

            fmus = Path(tmp)
            build_all(fmus)
            build_packages(fmus)
        found = fingerprints(fmus)
    text = json.dumps(found, indent=1, sort_keys=True) + "\n"
    if args.write:
        GOLDEN.write_text(text)
        print(f"wrote {GOLDEN}")
    else:
        print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
