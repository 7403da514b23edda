"""Performance indexes (62)-(64) of the tracking error and the control-input smoothness figures."""

from __future__ import annotations

import math

import numpy as np


def tracking_metrics(e1_rad: np.ndarray, u: np.ndarray) -> dict[str, float]:
    """M_e (62), mu_e (63), sigma_e (64) of |e1| in degrees, and the control-input figures.

    ``max_abs_u`` is max |u| [V]; ``mean_abs_du`` is mean |u[k+1] - u[k]| [V per step];
    ``chattering_v`` is the chattering index mean |u[k+1] - 2 u[k] + u[k-1]| [V], the mean
    second difference (a smooth input of the fast trajectory scores about 4e-4 V).
    """
    err = np.abs(np.asarray(e1_rad, dtype=float)) * (180.0 / math.pi)
    u = np.asarray(u, dtype=float)
    mean = float(np.mean(err))
    return {
        "max_deg": float(np.max(err)),
        "mean_deg": mean,
        "std_deg": float(np.sqrt(np.mean((err - mean) ** 2))),
        "max_abs_u": float(np.max(np.abs(u))),
        "mean_abs_du": float(np.mean(np.abs(np.diff(u)))) if u.size > 1 else 0.0,
        "chattering_v": float(np.mean(np.abs(np.diff(u, 2)))) if u.size > 2 else 0.0,
    }


START_S = 0.5  # the start transient's span [s]: the disturbances' onset and the first break-away


def start_and_after_max_deg(
    time: np.ndarray, e1_rad: np.ndarray, start: float = START_S
) -> tuple[float, float]:
    """max |e1| [deg] over [0, start) and over [start, end] (0 where a span has no sample): the
    start transient apart from the reversals (docs/studies.md, "ARC: where the remaining
    maximum comes from")."""
    err = np.abs(np.asarray(e1_rad, dtype=float)) * (180.0 / math.pi)
    early = np.asarray(time, dtype=float) < start
    return (
        float(err[early].max()) if early.any() else 0.0,
        float(err[~early].max()) if (~early).any() else 0.0,
    )
