"""RBF networks (30)-(31) and their adaptation laws."""

from __future__ import annotations

import math

import numpy as np

from controller_fmu.rbf import RbfLayer, RbfLayers, RbfNetworks, halton_centres


def test_halton_centres_fill_the_cube_deterministically():
    c = halton_centres(51, 4)
    assert c.shape == (51, 4)
    assert np.all(np.abs(c) < 1.0)
    assert np.array_equal(c, halton_centres(51, 4))
    # every coordinate is spread over the whole range, unlike centres on the diagonal
    assert np.all(c.max(axis=0) > 0.8) and np.all(c.min(axis=0) < -0.8)


def test_activation_is_the_gaussian_of_eq_30_on_normalised_inputs():
    centres = halton_centres(51, 3)
    layer = RbfLayer(centres, 0.5, [1.0, 0.0, 0.0], [2.0, 10.0, 1e3])
    x = (2.0, -3.0, 400.0)
    xn = np.array([(2.0 - 1.0) / 2.0, -0.3, 0.4])
    expected = np.exp(-np.sum((xn - centres) ** 2, axis=1) / (2 * 0.5**2))
    np.testing.assert_allclose(layer.activate(x), expected, rtol=1e-12)


def test_networks_on_one_layer_share_its_activation_vector():
    layer = RbfLayer(halton_centres(51, 3), 0.5, [0.0] * 3, [1.0] * 3)
    h = layer.activate((0.1, 0.2, 0.3))
    assert layer.activate((0.4, 0.5, 0.6)) is h


def test_adaptation_law_reduces_the_error_on_a_smooth_function():
    """W' = gamma e h - Gamma W (the form of (36)) driven by the approximation error e."""
    layer = RbfLayer(halton_centres(51, 2), 0.4, [0.0, 0.0], [1.0, 1.0])
    net = RbfNetworks((1, 1), 51, [5.0], [1e-3])
    dt, squared = 1e-3, []
    for k in range(40000):
        t = k * dt
        x, y = 0.8 * math.sin(1.3 * t), 0.8 * math.sin(2.9 * t + 0.5)
        h = layer.activate((x, y))
        err = math.sin(2.0 * x) * math.cos(y) - net.outputs(h[None, :])[0]
        squared.append(err * err)
        net.adapt(h[None, :], (net.gammas[0] * err,), dt)
    first, last = math.sqrt(np.mean(squared[:5000])), math.sqrt(np.mean(squared[-5000:]))
    assert last < 0.3 * first  # measured: 0.065 -> 0.016


def test_leakage_is_integrated_exactly_and_stays_stable_for_large_gamma_dt():
    net = RbfNetworks((1, 1), 3, [0.0], [1e4], w0=1.0)
    net.adapt(np.zeros((1, 3)), (0.0,), 1e-3)  # Gamma dt = 10: explicit Euler would give -9
    np.testing.assert_allclose(net.weights, math.exp(-10.0))


def test_layers_activated_together_equal_each_layer_alone_bit_for_bit():
    centres = (halton_centres(51, 3), halton_centres(51, 4))
    singles = [RbfLayer(c, 0.6, [0.3] * c.shape[1], [2.0] * c.shape[1]) for c in centres]
    both = RbfLayers([RbfLayer(c, 0.6, [0.3] * c.shape[1], [2.0] * c.shape[1]) for c in centres])
    rng = np.random.default_rng(3)
    for _ in range(200):
        x = tuple(rng.normal(size=4))
        h = both.activate((x[:3], x))
        assert h[0].tobytes() == singles[0].activate(x[:3]).tobytes()
        assert h[1].tobytes() == singles[1].activate(x).tobytes()


def test_batched_outputs_and_norms_are_each_network_s_own_dot_bit_for_bit():
    """The stacked networks' W^T h and ||W|| equal numpy's vector dot per network (W @ h, a
    matrix-vector product, differs in the last bit for most draws)."""
    rng = np.random.default_rng(4)
    net = RbfNetworks((2, 3), 51, [1.0] * 6, [0.0] * 6)
    for _ in range(200):
        net.weights[:] = rng.normal(size=net.weights.shape) * 10.0 ** rng.uniform(-3, 3)
        h = np.exp(-rng.uniform(0.0, 5.0, size=(2, 51)))
        expected = [float(np.dot(w, h[i])) for i in range(2) for w in net.weights[i, :, 0]]
        assert net.outputs(h) == expected
        norms = [math.sqrt(np.dot(w, w)) for row in net.weights for w in row[:, 0]]
        assert net.weight_norms() == norms
