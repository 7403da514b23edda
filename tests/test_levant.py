"""The Levant differentiators (27), (28) on signals whose derivatives are known."""

from __future__ import annotations

import math

import pytest

from controller_fmu.arc_parameters import KAPPA_TYPE2, L_X3
from controller_fmu.arc_parameters import L_THETA as L_THETA_KNOWN
from controller_fmu.arc_parameters import L_THETA_PLAIN as L_THETA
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


# The known-input form (known_line): f^(m+1) = k + phi with k given, z_{m+1} estimates phi


def _known_input_errors(diff, signal, known, t_end, settle, quantum=0.0):
    """Worst |z_i - target_i| after ``settle``; ``signal`` gives (f, f', ..., phi, phi', ...)."""
    worst = [0.0] * (diff.order + 1)
    k_prev = known(0.0)
    for step in range(round(t_end / T) + 1):
        t = step * T
        values = signal(t)
        f = round(values[0] / quantum) * quantum if quantum else values[0]
        k_now = known(t)
        z = diff.update(f, T, k_prev, k_now)
        k_prev = k_now
        if t >= settle:
            for i in range(1, diff.order + 1):
                worst[i] = max(worst[i], abs(z[i] - values[i]))
    return worst


@pytest.mark.parametrize("quantum", [0.0, 1e-6])
def test_known_input_theta_differentiator_estimates_the_unknown_part(quantum):
    """theta = the fast reference + a 5 Hz motion driven by a known acceleration k: (27) with k
    on line 1 returns the velocity in z1 and the reference's acceleration (the unknown part) in
    z2, within its sampling accuracy (the scale L T^3, L T^2 of a 1 kHz input); the plain (27)
    must follow the 5 Hz acceleration and is an order of magnitude less accurate."""
    ref = Reference(**{k.split("_")[1]: v for k, v in SCENARIOS["fast"].items()})
    a, w = 300.0, 2 * math.pi * 5

    def known(t):
        return a * math.sin(w * t)

    def signal(t):
        x, v, acc, jerk = ref.derivatives(t)
        return x - a / w**2 * math.sin(w * t), v - a / w * math.cos(w * t), acc, jerk

    diff = LevantDifferentiator(levant_gains(3, L_THETA_KNOWN), 10, known_line=1)
    worst = _known_input_errors(diff, signal, known, 3.0, 1.0, quantum)
    # measured: 0.0067 / 0.0092 rad/s and 20 / 27 rad/s2 (exact / 1e-6 rad steps), that is
    # 0.11-0.15 L T^3 and 0.33-0.44 L T^2
    assert worst[1] < 0.25 * L_THETA_KNOWN * T**3
    assert worst[2] < 0.6 * L_THETA_KNOWN * T**2

    def total(t):  # the same theta for the plain (27): z2 must be the whole acceleration
        x, v, acc, jerk = signal(t)
        return x, v, acc + known(t), jerk + a * w * math.cos(w * t)

    plain = _errors(LevantDifferentiator(levant_gains(3, L_THETA), 10), total, 3.0, 1.0, quantum)
    assert plain[2] > 10.0 * worst[2]  # measured 485 rad/s2


def test_known_input_x3_differentiator_estimates_the_unknown_rate():
    """x3' = k + phi with a known 40 Hz k (as g2 u in (28)): z1 estimates phi, a 5 Hz sinusoid,
    within its sampling accuracy, where the plain (28) follows the whole rate less well."""
    a, w, b, wk = 1e3, 2 * math.pi * 5, 5e4, 2 * math.pi * 40

    def known(t):
        return b * math.cos(wk * t)

    def signal(t):  # x3 = a sin(w t) + (b / wk) sin(wk t); phi = a w cos(w t)
        s, c = math.sin(w * t), math.cos(w * t)
        return a * s + b / wk * math.sin(wk * t), a * w * c, -a * w * w * s

    L_known = 1e6 / KAPPA_TYPE2**2  # d2's bound (61) over kappa2^2: 5.3e9 rad/s5
    diff = LevantDifferentiator(levant_gains(2, L_known), 10, known_line=0)
    worst = _known_input_errors(diff, signal, known, 1.0, 0.3)
    assert worst[1] < 0.4 * L_known * T**2  # measured 0.21 L T^2 (1.1e3 rad/s3)

    def total(t):
        x, rate, acc = signal(t)
        return x, rate + known(t), acc - b * wk * math.sin(wk * t)

    plain = _errors(LevantDifferentiator(levant_gains(2, L_X3), 10), total, 1.0, 0.3)
    assert plain[1] > 10.0 * worst[1]  # measured 7.1e4 rad/s3


@pytest.mark.parametrize(("order", "line"), [(3, 1), (2, 0), (3, 0), (3, 2), (3, None), (2, None)])
def test_unrolled_known_input_steps_match_the_generic_form(order, line):
    """The unrolled (27)/(28) steps, with a known input or without (k ignored), do the generic
    Livne-Levant arithmetic."""
    import random

    rng = random.Random(order * 10 + (line or 0))
    fast = LevantDifferentiator(levant_gains(order, 1e5), 5, known_line=line)
    generic = LevantDifferentiator(levant_gains(order, 1e5), 5, known_line=line)
    fast.update(0.1, T)
    generic.update(0.1, T)
    k_prev = 0.0
    for step in range(1, 300):
        f, k_now = 0.1 + 1e-5 * step**1.5, rng.uniform(-50.0, 50.0)
        fast.update(f, T, k_prev, k_now)
        m = generic.substeps
        generic._run(
            generic._f_prev, (f - generic._f_prev) / m, T / m, m, k_prev, (k_now - k_prev) / m
        )
        generic._f_prev = f
        k_prev = k_now
    scale = max(1.0, max(abs(x) for x in generic.z))
    assert max(abs(x - y) for x, y in zip(fast.z, generic.z, strict=True)) < 1e-9 * scale


def test_known_line_outside_the_order_is_refused():
    with pytest.raises(ValueError, match="known_line"):
        LevantDifferentiator(levant_gains(2, 1e6), known_line=2)
