"""The NN disturbance observers (37): with f1, f2, g2 known, they converge to a constant
disturbance (Remark 2), also when fed by the Levant differentiators at 1 kHz."""

from __future__ import annotations

import math

import pytest

from controller_fmu.arc_parameters import L_THETA, L_X3
from controller_fmu.dob import DisturbanceObserver
from controller_fmu.levant import LevantDifferentiator, levant_gains

T = 1e-3


def test_observer_converges_exponentially_with_time_constant_kappa():
    dob = DisturbanceObserver(0.005)
    for _ in range(5):  # 5 ms = one time constant
        dob.update(100.0, T)
    assert dob.d_hat == pytest.approx(100.0 * (1.0 - math.exp(-1.0)), rel=1e-12)
    for _ in range(100):
        dob.update(100.0, T)
    assert dob.d_hat == pytest.approx(100.0, abs=1e-6)
    assert dob.rate == pytest.approx(0.0, abs=1e-3)


def test_exact_discretisation_is_stable_for_dt_larger_than_kappa():
    dob = DisturbanceObserver(1e-4)
    for _ in range(3):
        dob.update(-7.0, T)
    assert dob.d_hat == pytest.approx(-7.0)


def test_d1_observer_fed_by_the_differentiator_finds_a_constant_disturbance():
    """theta = 0.3 sin(2 t); x3 chosen so that x2' = x3 + f1(x2) + d1 with f1 known, d1 = 800."""
    d1, kappa1 = 800.0, 0.005
    diff = LevantDifferentiator(levant_gains(3, L_THETA), substeps=10)
    dob = DisturbanceObserver(kappa1)

    def f1(omega):
        return -450.0 * omega - 375.0 * math.tanh(100.0 * omega)

    errors = []
    for k in range(3001):
        t = k * T
        omega, acc = 0.6 * math.cos(2 * t), -1.2 * math.sin(2 * t)
        x3 = acc - f1(omega) - d1
        z = diff.update(0.3 * math.sin(2 * t), T)
        dob.update(z[2] - x3 - f1(z[1]), T)
        if t > 1.0:
            errors.append(abs(dob.d_hat - d1))
    assert max(errors) < 0.01 * d1


def test_d2_observer_fed_by_the_differentiator_finds_a_constant_disturbance():
    """x3 = 500 sin(3 t), x3' = f2 + g2 u + d2 with f2, g2 known and d2 = 4e5."""
    d2, kappa2, g2 = 4e5, 0.005, 2.65e5
    diff = LevantDifferentiator(levant_gains(2, L_X3), substeps=10)
    dob = DisturbanceObserver(kappa2)
    errors = []
    for k in range(3001):
        t = k * T
        x3, rate = 500.0 * math.sin(3 * t), 1500.0 * math.cos(3 * t)
        f2 = -4.06e5 * 0.1 * math.cos(3 * t)
        u = (rate - f2 - d2) / g2
        v = diff.update(x3, T)
        dob.update(v[1] - f2 - g2 * u, T)
        if t > 1.0:
            errors.append(abs(dob.d_hat - d2))
    assert max(errors) < 0.01 * d2
