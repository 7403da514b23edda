"""Gaussian RBF networks, eqs. (29)-(31), for the approximators (32)-(36), (38)-(40), (45)-(47).

A ``RbfLayer`` holds the centres and width of one input set and computes the activation vector
h(x) of eq. (30) once per step into a preallocated buffer; every network on that input set
(f1, f1', f2 on x = [x1, x2_bar, x3]; g2, G1, G2 on O = [x1, x2_bar, x3, u]) reads the same h.
``RbfLayers`` activates both input sets in one call and ``RbfNetworks`` holds the six networks'
weights as one array.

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


class RbfLayers:
    """Several layers of eq. (30) with the same number of centres, activated in one call.

    Each layer's 2 c_j . x_n is its own matrix-vector product into one row of the shared buffer
    ``h`` (layers, n); the rest of eq. (30) (subtract from ||c_j||^2, add ||x_n||^2, scale, exp)
    is one numpy operation per step on the whole buffer: element for element the same
    arithmetic as ``RbfLayer.activate`` on each layer.
    """

    def __init__(self, layers: list[RbfLayer]) -> None:
        n = layers[0].h.shape[0]
        if any(layer.h.shape[0] != n for layer in layers):
            raise ValueError("layers activated together need the same number of centres")
        self.layers = tuple(layers)
        self.h = np.zeros((len(layers), n))
        self._c2 = np.stack([layer._c2 for layer in layers])
        self._neg_inv_2b2 = np.array([[layer._neg_inv_2b2] for layer in layers])
        self._norm2 = np.zeros((len(layers), 1))
        # no views of h kept: a deep copy (an FMU state) must not keep writing into the original
        self._rows = tuple(
            (layer._xn, layer._centres_t2, layer.offsets, layer.inv_scales) for layer in layers
        )

    def activate(self, inputs: tuple[tuple[float, ...], ...]) -> np.ndarray:
        """Eq. (30) of every layer at its raw input: fills and returns h, one row per layer."""
        norm2, h = self._norm2, self.h
        for i, (x, (xn, centres_t2, offsets, inv_scales)) in enumerate(
            zip(inputs, self._rows, strict=True)
        ):
            total = 0.0
            for j, (xi, off, inv) in enumerate(zip(x, offsets, inv_scales, strict=True)):
                v = (xi - off) * inv
                xn[j] = v
                total += v * v
            norm2[i, 0] = total
            np.dot(xn, centres_t2, out=h[i])  # 2 c_j . x_n
        np.subtract(self._c2, h, out=h)
        h += norm2  # ||x_n - c_j||^2
        h *= self._neg_inv_2b2
        np.exp(h, out=h)
        return h


class RbfNetworks:
    """Outputs (31) f_hat = W_hat^T h of ``shape`` = (layers, per layer) networks, and their
    weight laws of the form of (36), (40), (47):

        W_hat' = drive * h - Gamma * W_hat,

    with the scalar ``drive`` (gamma sigma times the law's factor) held over a step of length
    dt; the networks of row i read activation row h[i] (``RbfLayers``). The law is linear in
    W_hat, so it is integrated exactly:
    W_hat <- exp(-Gamma dt) W_hat + (1 - exp(-Gamma dt)) / Gamma * drive * h, stable for any
    Gamma dt (explicit Euler diverges for Gamma dt > 2, and the printed Gamma_f1 dt = 1).

    The weights are one array (layers, per layer, n): every network's output is one batched
    product in which each network's W^T h is numpy's vector dot (a matrix-vector product sums
    in another order and differs in the last bit, which the closed loop amplifies), and every
    weight update is one multiply and one add over the array.
    """

    def __init__(
        self,
        shape: tuple[int, int],
        n_nodes: int,
        gammas: list[float],
        leakages: list[float],
        w0: float = 0.0,
    ) -> None:
        rows, cols = shape
        if len(gammas) != rows * cols or len(leakages) != rows * cols:
            raise ValueError("one gamma and one leakage per network")
        self.gammas = tuple(float(g) for g in gammas)
        self.leakages = tuple(float(g) for g in leakages)
        self.w0 = float(w0)
        # W_hat of network (i, j) is weights[i, j, 0]: each a row vector for the batched product
        self.weights = np.full((rows, cols, 1, n_nodes), self.w0)
        self._h_cols = np.zeros((rows, 1, n_nodes, 1))  # h[i] as a column, for the outputs
        self._out = np.zeros((rows, cols, 1, 1))
        self._norms = np.zeros((rows, cols, 1, 1))
        self._tmp = np.zeros((rows, cols, 1, n_nodes))
        self._gain_h = np.zeros((rows, cols, 1, 1))
        self._coefficients: dict[float, tuple[np.ndarray, tuple[float, ...]]] = {}

    def reset(self) -> None:
        """Weights back to their initial value."""
        self.weights.fill(self.w0)

    def outputs(self, h: np.ndarray) -> list[float]:
        """Eq. (31) of every network, row by row: W_hat^T h[i] (floats)."""
        self._h_cols[:, 0, :, 0] = h
        np.matmul(self.weights, self._h_cols, out=self._out)
        return self._out.ravel().tolist()

    def _decay_and_gain(self, dt: float) -> tuple[np.ndarray, tuple[float, ...]]:
        """exp(-Gamma dt) per network (an array shaped for the weights) and the input gain
        (1 - exp(-Gamma dt)) / Gamma (dt where Gamma dt < 1e-12), cached for each dt seen (the
        differences of snapped times take a handful of values in a run)."""
        cached = self._coefficients.get(dt)
        if cached is None:
            decay, gain = [], []
            for leakage in self.leakages:
                g = leakage * dt
                decay.append(math.exp(-g))
                gain.append(dt if g < 1e-12 else -math.expm1(-g) / leakage)
            if len(self._coefficients) >= 64:  # a host with irregular steps: bounded memory
                self._coefficients.clear()
            cached = (np.array(decay).reshape(self._gain_h.shape), tuple(gain))
            self._coefficients[dt] = cached
        return cached

    def adapt(self, h: np.ndarray, drives: tuple[float, ...], dt: float) -> None:
        """Advance every W_hat' = drive h - Gamma W_hat over dt (drives and h held), exactly."""
        if dt <= 0.0:
            return
        decay, gain = self._decay_and_gain(dt)
        gain_h = self._gain_h
        gain_h.ravel()[:] = [d * g for d, g in zip(drives, gain, strict=True)]
        w = self.weights
        w *= decay
        np.multiply(h[:, None, None, :], gain_h, out=self._tmp)
        w += self._tmp

    def squared_weights(self) -> float:
        """The sum of every weight squared: finite exactly when every weight norm is (each
        norm squared is a part of it), at the cost of one dot product."""
        w = self.weights.ravel()
        return float(np.dot(w, w))

    def weight_norms(self) -> list[float]:
        """||W_hat|| of every network, the quantity plotted in the paper's Fig. 6."""
        w = self.weights
        np.matmul(w, w.transpose(0, 1, 3, 2), out=self._norms)
        return [math.sqrt(v) for v in self._norms.ravel().tolist()]
