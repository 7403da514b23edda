"""Gaussian RBF networks, eqs. (29)-(31), for the approximators (32)-(36), (38)-(40), (45)-(47).

A ``RbfLayer`` holds the centres and width of one input set and computes the activation vector
h(x) of eq. (30) once per step into a preallocated buffer; every ``RbfNetwork`` on that input set
(f1, f1', f2 on x = [x1, x2_bar, x3]; g2, G1, G2 on O = [x1, x2_bar, x3, u]) reads the same h.

The paper gives no centres or widths. The inputs span very different scales (x3 ~ 1e3 rad/s2,
u ~ 10 V), so each input is normalised, x_n = (x - offset) / scale, onto [-1, 1] over its stated
range, and the centres fill the cube [-span, span]^d as a Halton point set (deterministic, evenly
spread in every dimension: a grid of 51 nodes does not exist in 3 or 4 dimensions, and the
textbook layout with every centre on the diagonal c_j = (c, ..., c) leaves most of the cube
uncovered). See docs/arc-model.md.
"""

from __future__ import annotations

import math

import numpy as np

_PRIMES = (2, 3, 5, 7, 11, 13)


def _radical_inverse(index: int, base: int) -> float:
    """The van der Corput radical inverse of ``index`` in ``base``, in [0, 1)."""
    inv, scale = 0.0, 1.0 / base
    while index > 0:
        index, digit = divmod(index, base)
        inv += digit * scale
        scale /= base
    return inv


def halton_centres(n_nodes: int, dim: int, span: float = 1.0) -> np.ndarray:
    """n_nodes Halton points (bases 2, 3, 5, 7, ...) mapped onto [-span, span]^dim, shape (n, dim).

    Point j is the radical inverse of j + 1 in each base (index 0, the corner, is skipped).
    """
    if dim > len(_PRIMES):
        raise ValueError(f"at most {len(_PRIMES)} inputs are supported, not {dim}")
    pts = np.array(
        [[_radical_inverse(j + 1, _PRIMES[d]) for d in range(dim)] for j in range(n_nodes)]
    )
    return span * (2.0 * pts - 1.0)


class RbfLayer:
    """The hidden layer of eq. (30): h_j = exp(-||x_n - c_j||^2 / (2 b^2)) on normalised inputs.

    ``||x_n - c_j||^2 = ||x_n||^2 - 2 c_j . x_n + ||c_j||^2`` is formed with one matrix-vector
    product, in place, so one call costs a handful of numpy operations on 51-vectors.
    """

    def __init__(
        self, centres: np.ndarray, width: float, offsets: list[float], scales: list[float]
    ) -> None:
        self.centres = np.ascontiguousarray(centres, dtype=float)
        n, dim = self.centres.shape
        if len(offsets) != dim or len(scales) != dim:
            raise ValueError("offsets and scales need one entry per input")
        if not width > 0.0 or any(not s > 0.0 for s in scales):
            raise ValueError("the RBF width and every input scale must be positive")
        self.width = float(width)
        self.offsets = [float(o) for o in offsets]
        self.inv_scales = [1.0 / float(s) for s in scales]
        self._centres_t2 = np.ascontiguousarray(2.0 * self.centres.T)  # (dim, n)
        self._c2 = np.einsum("ij,ij->i", self.centres, self.centres)
        self._neg_inv_2b2 = -1.0 / (2.0 * self.width**2)
        self._xn = np.zeros(dim)
        self.h = np.zeros(n)

    def activate(self, x: tuple[float, ...] | list[float]) -> np.ndarray:
        """Eq. (30) at raw input x: fills and returns the shared activation vector h."""
        xn = self._xn
        norm2 = 0.0
        for i, (xi, off, inv) in enumerate(zip(x, self.offsets, self.inv_scales, strict=True)):
            v = (xi - off) * inv
            xn[i] = v
            norm2 += v * v
        h = self.h
        np.dot(xn, self._centres_t2, out=h)  # 2 c_j . x_n
        np.subtract(self._c2, h, out=h)
        h += norm2  # ||x_n - c_j||^2
        h *= self._neg_inv_2b2
        np.exp(h, out=h)
        return h


class RbfNetwork:
    """Output (31) f_hat = W_hat^T h and a weight law of the form of (36), (40), (47):

        W_hat' = drive * h - Gamma * W_hat,

    with the scalar ``drive`` (gamma sigma times the law's factor) held over a step of length
    dt. The law is linear in W_hat, so it is integrated exactly:
    W_hat <- exp(-Gamma dt) W_hat + (1 - exp(-Gamma dt)) / Gamma * drive * h, stable for any
    Gamma dt (explicit Euler diverges for Gamma dt > 2, and the printed Gamma_f1 dt = 1).
    """

    def __init__(self, n_nodes: int, gamma: float, leakage: float, w0: float = 0.0) -> None:
        self.gamma = float(gamma)
        self.leakage = float(leakage)
        self.w0 = float(w0)
        self.weights = np.full(n_nodes, self.w0)
        self._tmp = np.zeros(n_nodes)
        self._dt = -1.0
        self._decay = 1.0
        self._gain = 0.0

    def reset(self) -> None:
        """Weights back to their initial value."""
        self.weights.fill(self.w0)

    def output(self, h: np.ndarray) -> float:
        """Eq. (31): W_hat^T h."""
        return float(np.dot(self.weights, h))

    def adapt(self, h: np.ndarray, drive: float, dt: float) -> None:
        """Advance W_hat' = drive h - Gamma W_hat over dt (drive and h held), exactly."""
        if dt <= 0.0:
            return
        if dt != self._dt:  # the step length is constant in a run: cache the coefficients
            g = self.leakage * dt
            self._decay = math.exp(-g)
            self._gain = dt if g < 1e-12 else -math.expm1(-g) / self.leakage
            self._dt = dt
        w = self.weights
        if self._decay != 1.0:
            w *= self._decay
        np.multiply(h, drive * self._gain, out=self._tmp)
        w += self._tmp

    def weight_norm(self) -> float:
        """||W_hat||, the quantity plotted in the paper's Fig. 6."""
        return float(math.sqrt(np.dot(self.weights, self.weights)))
