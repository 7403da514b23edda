"""The PID core (section 5.1, controller 4) alone and in closed loop with the plant core."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from controller_fmu.pid import PID_PARAMETERS, PidController
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import run_closed_loop
from ehss.studies.metrics import tracking_metrics
from plant_fmu.model import EhssPlant

PAPER_SLOW = {"max_deg": 0.4684, "mean_deg": 0.2169, "std_deg": 0.1326}  # section 5.2.1


def closed_loop(scenario: str, c_f: float, stop_time: float = 10.0) -> dict[str, float]:
    run = run_closed_loop(EhssPlant(c_f=c_f), PidController(**SCENARIOS[scenario]), stop_time)
    assert np.all(np.isfinite(run["theta"])) and np.all(np.isfinite(run["u"]))
    return tracking_metrics(run["e1"], run["u"])


@pytest.mark.parametrize("c_f", [0.0, 100.0])
def test_slow_trajectory_is_tracked_without_chattering(c_f: float) -> None:
    m = closed_loop("slow", c_f)
    assert m["max_abs_u"] <= 10.0
    assert m["chattering_v"] <= 0.02
    assert m["max_deg"] < 1.0


def test_slow_pid_on_true_friction_is_within_30_percent_of_the_paper() -> None:
    """Checks plant and PID together: M_e, mu_e, sigma_e of Table 3 within 30 %."""
    m = closed_loop("slow", 0.0, stop_time=20.0)
    for key, paper in PAPER_SLOW.items():
        assert abs(m[key] - paper) <= 0.3 * paper, (key, m[key], paper)


@pytest.mark.parametrize("c_f", [0.0, 100.0])
def test_fast_trajectory_is_tracked_and_bounded(c_f: float) -> None:
    m = closed_loop("fast", c_f)
    assert m["max_abs_u"] <= 10.0
    assert m["max_deg"] < 1.0
    assert m["chattering_v"] < 0.05


@pytest.mark.xfail(
    strict=True,
    reason="K_p = 750 puts the position loop's gain at the hydraulic resonance above 1 near "
    "p_L = 0 (K_p k_t sqrt(P_s) / D_m = 490 rad/s > B/J = 450 rad/s): bursts of the 100 Hz "
    "mode at each velocity reversal of the fast trajectory (docs/deviations.md, PID)",
)
def test_fast_trajectory_has_no_chattering() -> None:
    assert closed_loop("fast", 0.0)["chattering_v"] <= 0.02


@pytest.mark.parametrize("c_f", [0.0, 100.0])
def test_fast_trajectory_chattering_goes_at_a_tenth_of_the_step(c_f: float) -> None:
    """The same law at 0.1 ms, measured on the 1 ms grid: the bursts fall under 0.02 V (0-5 s:
    0.015 / 0.006 V against 0.033 / 0.028 V at 1 ms), so the sampling delay is part of it."""

    def chattering(step: float) -> float:
        controller = PidController(**SCENARIOS["fast"])
        every = round(1e-3 / step)
        run = run_closed_loop(EhssPlant(c_f=c_f), controller, 5.0, step, record_every=every)
        return tracking_metrics(run["e1"], run["u"])["chattering_v"]

    assert chattering(1e-3) > 0.02
    assert chattering(1e-4) <= 0.02


def test_derivative_filter_does_not_amplify_the_sampling() -> None:
    """A measured theta alternating by +-eps every sample gives |omega_f| <= 2 eps / T_f, not
    the 2 eps / h of a raw difference; a ramp gives its slope exactly in steady state."""
    pid = PidController(Kp=0.0, Ki=0.0, ref_amplitude=0.0)
    eps, h = 1e-4, 1e-3
    peaks = []
    for k in range(200):
        pid.step(k * h, eps * (-1) ** k, 0.0)
        peaks.append(abs(pid.omega_f))
    assert max(peaks) <= 2 * eps / pid.params["T_f"]
    assert max(peaks) < 0.5 * 2 * eps / h
    ramp = PidController(ref_amplitude=0.0)
    for k in range(200):
        ramp.step(k * h, 0.3 * k * h, 0.0)
    assert ramp.omega_f == pytest.approx(0.3, rel=1e-9)


def test_integral_is_clamped_at_the_valve_limit_and_recovers_at_once() -> None:
    """Conditional integration: held while saturated with the error driving outwards."""
    pid = PidController(ref_amplitude=0.5)  # x1d rises to 0.86 rad at 2 s; theta is held at 0
    h = 1e-3
    for k in range(1000):
        u = pid.step(k * h, 0.0, 0.0)
    assert u == 10.0
    frozen = pid.integral
    assert frozen < 0.01  # integrated only while K_p e < u_max; unclamped it would be ~0.4 rad.s
    for k in range(1000, 2000):
        pid.step(k * h, 0.0, 0.0)
    assert pid.integral == frozen
    # theta steps just past the reference: the output leaves the upper limit in the next sample
    x1d = pid.theta_ref
    assert pid.step(2.0, x1d + 0.02, 0.0) < 10.0


def test_state_is_captured_by_deepcopy() -> None:
    a = PidController(**SCENARIOS["fast"])
    for k in range(500):
        a.step(k * 1e-3, 0.01 * math.sin(k * 1e-2), 0.0)
    b = copy.deepcopy(a)
    for k in range(500, 800):
        t, th = k * 1e-3, 0.01 * math.sin(k * 1e-2)
        assert a.step(t, th, 0.0) == b.step(t, th, 0.0)


def test_reset_restarts_from_the_next_sample() -> None:
    pid = PidController()
    first = [pid.step(k * 1e-3, 1e-3 * k, 0.0) for k in range(50)]
    pid.reset()
    assert [pid.step(k * 1e-3, 1e-3 * k, 0.0) for k in range(50)] == first


def test_time_going_back_is_refused() -> None:
    pid = PidController()
    pid.step(0.002, 0.0, 0.0)
    with pytest.raises(ValueError, match="time went back"):
        pid.step(0.001, 0.0, 0.0)


@pytest.mark.parametrize(
    ("overrides", "name"),
    [({"Kq": 1.0}, "Kq"), ({"Kp": -1.0}, "Kp"), ({"T_f": 0.0}, "T_f"), ({"u_max": "x"}, "u_max")],
)
def test_bad_parameters_are_rejected_by_name(overrides: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        PidController(**overrides)


def test_parameter_table_has_the_interface_parameters() -> None:
    names = {p.name for p in PID_PARAMETERS}
    assert {"D_m", "J", "u_max", "ref_amplitude", "ref_frequency", "Kp", "Ki", "Kd"} <= names
    assert all(p.unit and p.description for p in PID_PARAMETERS)
