"""The Levant differentiators (27), (28) on signals whose derivatives are known."""

from __future__ import annotations

import math

import pytest

from controller_fmu.arc_parameters import L_THETA, L_X3
from controller_fmu.levant import LevantDifferentiator, levant_gains
from controller_fmu.trajectories import SCENARIOS, Reference

T = 1e-3


def test_levant_gains_follow_one_lipschitz_constant():
    assert levant_gains(3, 1e4) == pytest.approx((30.0, 2 * 1e4 ** (1 / 3), 150.0, 1.1e4))
    assert levant_gains(2, 1e6) == pytest.approx((200.0, 1500.0, 1.1e6))


def test_printed_theta_gains_fit_no_single_lipschitz_constant():
    printed = (100.0, 50.0, 100.0, 100.0)
    implied = [
        (g / lam) ** p
        for g, lam, p in zip(printed, (3.0, 2.0, 1.5, 1.1), (4, 3, 2, 1), strict=True)
    ]
    assert max(implied) / min(implied) > 1e3


def _errors(diff, signal, t_end, settle, quantum=0.0):
    worst = [0.0] * (diff.order + 1)
    for k in range(round(t_end / T) + 1):
        t = k * T
        values = signal(t)
        f = values[0]
        if quantum:
            f = round(f / quantum) * quantum
        z = diff.update(f, T)
        if t >= settle:
            for i in range(1, diff.order + 1):
                worst[i] = max(worst[i], abs(z[i] - values[i]))
    return worst


def test_third_order_differentiator_is_exact_on_a_cubic_after_convergence():
    def cubic(t):
        return 0.3 * t**3 - t, 0.9 * t**2 - 1.0, 1.8 * t, 1.8

    diff = LevantDifferentiator(levant_gains(3, L_THETA), substeps=10)
    worst = _errors(diff, cubic, 2.0, 1.0)
    assert worst[1] < 1e-4 and worst[2] < 5e-2


@pytest.mark.parametrize("scenario", ["slow", "fast"])
@pytest.mark.parametrize("quantum", [0.0, 1e-6])
def test_theta_differentiator_tracks_reference_velocity_and_acceleration(scenario, quantum):
    ref = Reference(**{k.split("_")[1]: v for k, v in SCENARIOS[scenario].items()})
    diff = LevantDifferentiator(levant_gains(3, L_THETA), substeps=10)
    worst = _errors(diff, ref.derivatives, 4.0, 1.0, quantum)
    # measured at 1 kHz: <= 2.5e-4 rad/s and 0.21 rad/s2 exact, 1.2e-3 and 0.86 with 1e-6 rad steps
    assert worst[1] < (1e-3 if not quantum else 3e-3)
    assert worst[2] < (0.5 if not quantum else 2.0)


def test_x3_differentiator_tracks_a_sinusoid_rate():
    a, w = 1e3, 2 * math.pi * 5

    def sine(t):
        return a * math.sin(w * t), a * w * math.cos(w * t), -a * w * w * math.sin(w * t)

    diff = LevantDifferentiator(levant_gains(2, L_X3), substeps=10)
    worst = _errors(diff, sine, 1.0, 0.3)
    assert worst[1] < 5e-3 * a * w  # measured 0.15 % of the peak rate


def test_explicit_single_step_is_less_accurate_than_substeps():
    ref = Reference(**{k.split("_")[1]: v for k, v in SCENARIOS["fast"].items()})
    one = _errors(LevantDifferentiator(levant_gains(3, L_THETA), 1), ref.derivatives, 3.0, 1.0)
    ten = _errors(LevantDifferentiator(levant_gains(3, L_THETA), 10), ref.derivatives, 3.0, 1.0)
    assert ten[2] < one[2]


def test_first_update_initialises_from_the_sample():
    diff = LevantDifferentiator(levant_gains(2, 1e6))
    assert diff.update(3.0, T) == [3.0, 0.0, 0.0]
