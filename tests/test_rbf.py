"""RBF networks (30)-(31) and their adaptation laws."""

from __future__ import annotations

import math

import numpy as np

from controller_fmu.rbf import RbfLayer, RbfLayer1D, RbfNetwork, graded_centres, halton_centres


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
    net = RbfNetwork(51, gamma=5.0, leakage=1e-3)
    dt, squared = 1e-3, []
    for k in range(40000):
        t = k * dt
        x, y = 0.8 * math.sin(1.3 * t), 0.8 * math.sin(2.9 * t + 0.5)
        h = layer.activate((x, y))
        err = math.sin(2.0 * x) * math.cos(y) - net.output(h)
        squared.append(err * err)
        net.adapt(h, net.gamma * err, dt)
    first, last = math.sqrt(np.mean(squared[:5000])), math.sqrt(np.mean(squared[-5000:]))
    assert last < 0.3 * first  # measured: 0.065 -> 0.016


def test_leakage_is_integrated_exactly_and_stays_stable_for_large_gamma_dt():
    net = RbfNetwork(3, gamma=0.0, leakage=1e4, w0=1.0)
    net.adapt(np.zeros(3), 0.0, 1e-3)  # Gamma dt = 10: explicit Euler would give -9
    np.testing.assert_allclose(net.weights, math.exp(-10.0))


def test_graded_layout_is_symmetric_dense_near_zero_and_spans_the_range():
    centres, widths = graded_centres(51, 0.005, 2.0)
    assert centres.shape == widths.shape == (51,)
    np.testing.assert_allclose(centres, -centres[::-1])
    assert centres[25] == 0.0 and math.isclose(centres[26], 0.005)
    assert math.isclose(centres[-1], 2.0)
    assert np.all(np.diff(centres) > 0.0) and np.all(widths > 0.0)
    # each width is the spacing to the inner neighbour, so the overlap is the same at every scale
    np.testing.assert_allclose(widths[27:], np.diff(centres[26:]))


def test_one_dimensional_layer_is_eq_30_with_a_width_per_node():
    centres, widths = graded_centres(11, 0.01, 1.0)
    layer = RbfLayer1D(centres, widths)
    expected = np.exp(-((0.03 - centres) ** 2) / (2.0 * widths**2))
    np.testing.assert_allclose(layer.activate(0.03), expected, rtol=1e-12)


def test_projection_keeps_every_weight_in_its_box():
    net = RbfNetwork(3, gamma=1.0, leakage=0.0, bound=2.0)
    for _ in range(100):
        net.adapt(np.array([1.0, 0.5, 0.0]), 100.0, 1e-3)
    np.testing.assert_allclose(net.weights, [2.0, 2.0, 0.0])
    net.adapt(np.array([1.0, 0.0, 0.0]), -1000.0, 1e-3)
    assert net.weights[0] == 1.0  # inside the box the law runs unchanged
