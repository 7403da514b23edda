"""The NN disturbance observers (37): with f1, f2, g2 known, they converge to a constant
disturbance (Remark 2), also when fed by the Levant differentiators at 1 kHz; the type-2 reading
of (37) (the default) also tracks a ramp without lag and the sinusoid of (61) with the predicted
(omega kappa)^2 error."""

from __future__ import annotations

import math

import pytest

from controller_fmu.arc_parameters import L_THETA_PLAIN as L_THETA
from controller_fmu.arc_parameters import L_X3
from controller_fmu.dob import DisturbanceObserver, Type2DisturbanceObserver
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


# --- the type-2 reading of (37) (docs/deviations.md, "Eq. (37): type-2 observers") ---


def test_type2_transition_is_the_matrix_exponential():
    """exp(A dt) in closed form equals the series of A = [[-2w, -1], [w^2, 0]]."""
    import numpy as np

    dob = Type2DisturbanceObserver(0.01)
    w, dt = dob.w, 3e-3
    a = np.array([[-2.0 * w, -1.0], [w * w, 0.0]])
    series, term = np.eye(2), np.eye(2)
    for n in range(1, 40):
        term = term @ a * dt / n
        series = series + term
    assert np.allclose(np.array(dob.transition(dt)).reshape(2, 2), series, rtol=1e-12, atol=1e-12)


def test_type2_observer_converges_to_a_constant_disturbance():
    """Remark 2 for the type-2 observer: e(t) = e0 (1 - w t) e^{-w t}, exact at the samples."""
    kappa = 0.0137
    dob = Type2DisturbanceObserver(kappa)
    for k in range(1, 301):
        dob.update(800.0, T)
        t = k * T
        expected = 800.0 * (1.0 - (1.0 - t / kappa) * math.exp(-t / kappa))
        assert dob.d_hat == pytest.approx(expected, rel=1e-12)
    assert dob.d_hat == pytest.approx(800.0, abs=1e-4)  # 22 kappa: 800 * 21 e^-22 = 5e-6
    assert dob.q == pytest.approx(0.0, abs=1e-3) and dob.rate == pytest.approx(0.0, abs=1e-3)


def test_type2_observer_tracks_a_ramp_without_lag_where_37_lags_by_kappa_times_the_slope():
    kappa, slope = 0.0137, 5e3
    first, second = DisturbanceObserver(kappa), Type2DisturbanceObserver(kappa)
    for k in range(1, 1001):
        r = slope * k * T
        first.update(r, T)
        second.update(r, T)
    a = math.exp(-T / kappa)  # (37) with the newest sample held: lag slope T a/(1-a) ~ kappa - T/2
    assert r - first.d_hat == pytest.approx(slope * T * a / (1.0 - a), rel=1e-9)
    # no lag: only the half sample by which the held newest sample leads the ramp
    assert 0.0 < second.d_hat - r < 0.5 * slope * T
    assert second.q == pytest.approx(slope, rel=1e-3)  # the rate state is d'
    assert abs(second.rate - slope) < (2.0 / kappa) * 0.5 * slope * T


def test_type2_observer_on_the_sinusoid_of_61_has_the_predicted_small_error():
    """d = 1.5e3 sin(pi t): (37) lags by about omega kappa d, the type-2 by (omega kappa)^2 d.

    At 0.1 ms both meet |s/(s + w)| and |s^2/(s + w)^2| at s = j omega to 1 %; at 1 ms holding
    the newest sample adds to the type-2 error (3.4 against 2.8 rad/s2), still 18 times less.
    """
    kappa, amp, w_d = 0.0137, 1.5e3, math.pi
    x = w_d * kappa
    predicted1, predicted2 = amp * x / math.sqrt(1.0 + x * x), amp * x * x / (1.0 + x * x)
    for step in (1e-4, T):
        first, second = DisturbanceObserver(kappa), Type2DisturbanceObserver(kappa)
        err1, err2 = 0.0, 0.0
        for k in range(1, round(4.0 / step) + 1):
            t = k * step
            r = amp * math.sin(w_d * t)
            first.update(r, step)
            second.update(r, step)
            if t > 2.0:
                err1 = max(err1, abs(r - first.d_hat))
                err2 = max(err2, abs(r - second.d_hat))
        if step < T:
            assert err1 == pytest.approx(predicted1, rel=0.01)
            assert err2 == pytest.approx(predicted2, rel=0.01)
        else:
            assert predicted2 < err2 < 1.3 * predicted2
        assert err2 < 0.06 * err1


def test_observers_refuse_a_non_positive_time_constant():
    with pytest.raises(ValueError):
        Type2DisturbanceObserver(0.0)
    with pytest.raises(ValueError):
        DisturbanceObserver(-1.0)


def test_type2_d1_observer_fed_by_the_differentiator_finds_a_constant_disturbance():
    """As the first-order test above, with the type-2 observer and kappa1 of the defaults."""
    d1 = 800.0
    diff = LevantDifferentiator(levant_gains(3, L_THETA), substeps=10)
    dob = Type2DisturbanceObserver(0.0137)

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


@pytest.mark.parametrize("kind", [DisturbanceObserver, Type2DisturbanceObserver])
def test_a_retuned_observer_carries_its_state_into_the_new_time_constant(kind: type) -> None:
    """retune (the ARC's kappa2 x c at one step of delay): the state carries on and the steps
    after it are those of an observer built with the new kappa from that state."""
    observer = kind(0.01)
    for k in range(50):
        observer.update(math.sin(0.1 * k), T)
    state = dict(vars(observer))
    observer.retune(0.0115)
    fresh = kind(0.0115)
    for name in ("d_hat", "rate", "q"):
        if name in state:
            assert getattr(observer, name) == state[name]
            setattr(fresh, name, state[name])
    for k in range(50, 80):
        assert observer.update(math.sin(0.1 * k), T) == fresh.update(math.sin(0.1 * k), T)
        assert observer.rate == fresh.rate
    with pytest.raises(ValueError, match="kappa"):
        observer.retune(0.0)
