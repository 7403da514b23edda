"""Shared piece of the sampled-data baseline cores (ESO-BC, PID): the
exact discretisation of a linear system whose inputs are linear (first-order hold) or constant
(zero-order hold) over a step.

numpy is used only when coefficients are (re)computed, never per step.
"""

from __future__ import annotations

import math

import numpy as np

NS_PER_S = 1_000_000_000


def elapsed_ns(t_prev: float, t: float) -> int:
    """The step from t_prev to t as the 1 ns grid defines it (an integer: the differences of
    snapped times as doubles take a dozen values for one step length, their count does not);
    ValueError if time went back."""
    dt_ns = round((t - t_prev) * NS_PER_S)
    if dt_ns < 0:
        raise ValueError(f"time went back from {t_prev!r} s to {t!r} s")
    return dt_ns


def expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a 30-term Taylor series.

    Meant for matrices made dimensionless by ``discretise``'s scaling (norm of order 10), where
    it agrees with scipy.linalg.expm to about 1e-14 (tests/test_eso_bc.py).
    """
    norm = float(np.linalg.norm(m, 1))
    squarings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    x = m / 2.0**squarings
    term = np.eye(m.shape[0])
    result = term.copy()
    for k in range(1, 31):
        term = term @ x / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def discretise(
    a: np.ndarray,
    b_foh: np.ndarray,
    b_zoh: np.ndarray,
    h: float,
    state_scale: np.ndarray,
    foh_scale: np.ndarray,
    zoh_scale: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation of x' = A x + B_f v(t) + B_z w over one step of length h.

    v is linear from v0 to v1 over the step (first-order hold), w is constant (zero-order hold):

        x(h) = Phi x(0) + G0 v0 + G1 v1 + Gz w

    from the exponential of the augmented generator [[A, B_f, 0, B_z], [0, 0, I/h, 0], 0, 0]
    (v' = (v1 - v0)/h). The ``*_scale`` vectors are each variable's typical size; the system is
    made dimensionless with them (and time with h) before the exponential, so that states of
    very different magnitudes (x1 ~ 1 rad, d1_hat ~ 1e3 rad/s2) keep their relative accuracy.
    """
    n, nf, nz = a.shape[0], b_foh.shape[1], b_zoh.shape[1]
    size = n + 2 * nf + nz
    m = np.zeros((size, size))
    m[:n, :n] = a
    m[:n, n : n + nf] = b_foh
    m[:n, n + 2 * nf :] = b_zoh
    m[n : n + nf, n + nf : n + 2 * nf] = np.eye(nf)  # v' = r, r = (v1 - v0) / h constant
    scale = np.concatenate([state_scale, foh_scale, foh_scale / h, zoh_scale])
    e = expm(m * h / scale[:, None] * scale[None, :]) * scale[:, None] / scale[None, :]
    phi = e[:n, :n]
    g_v = e[:n, n : n + nf]  # response to v0 held
    g_r = e[:n, n + nf : n + 2 * nf] / h  # response to the ramp (v1 - v0) t / h
    g_z = e[:n, n + 2 * nf :]
    return phi, g_v - g_r, g_r, g_z
