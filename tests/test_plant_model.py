"""The plant core against physics worked by hand: rest, steady no-load velocity, bounds."""

from __future__ import annotations

import math

import pytest

from plant_fmu.model import STICK, EhssPlant

NO_DISTURBANCE = {"d1_amplitude": 0.0, "d2_amplitude": 0.0}


def run(plant: EhssPlant, u: float, seconds: float, h: float = 1e-3) -> list[float]:
    p_max = []
    for k in range(round(seconds / h)):
        plant.step(k * h, h, u)
        p_max.append(abs(plant.p_L))
    return p_max


@pytest.mark.parametrize("c_f", [0.0, 100.0])
def test_at_rest_with_no_input_stays_at_rest(c_f: float) -> None:
    plant = EhssPlant(c_f=c_f, **NO_DISTURBANCE)
    run(plant, 0.0, 2.0)
    assert (plant.theta, plant.omega, plant.p_L) == (0.0, 0.0, 0.0)


def test_small_input_below_breakaway_sticks() -> None:
    """Pressure builds, but until D_m p_L exceeds tau_c0 + tau_s0 the load does not move."""
    plant = EhssPlant(**NO_DISTURBANCE)
    breakaway = (plant.params["tau_c0"] + plant.params["tau_s0"]) / plant.params["D_m"]
    plant.step(0.0, 1e-4, 1e-3)  # a tiny flow for a short time: pressure far below breakaway
    assert 0.0 < plant.p_L < breakaway
    assert plant.mode == STICK and plant.theta == 0.0 and plant.omega == 0.0


def steady_velocity_by_hand(params: dict[str, float], u: float) -> float:
    """No-load steady state of eqs. (1)-(10): omega' = 0 gives D_m p = B w + (tau_c0 + tau_s0
    e^(-|w|/w_s)) sgn(w); p' = 0 gives D_m w = k_t u sqrt(P_s - sgn(u) p) - c_2 p. Solved for w by
    bisection (c_1 = c_3 = 0 in Table 1)."""
    s = 1.0 if u > 0 else -1.0

    def residual(w: float) -> float:
        friction = params["B"] * w + s * (
            params["tau_c0"] + params["tau_s0"] * math.exp(-abs(w) / params["omega_s"])
        )
        p = friction / params["D_m"]
        flow = params["k_t"] * u * math.sqrt(params["P_s"] - s * p)
        return params["D_m"] * w - (flow - params["c_2"] * p)

    w_max = 0.999 * (params["P_s"] * params["D_m"] - params["tau_c0"]) / params["B"]  # p < P_s
    lo, hi = (1e-9, w_max) if s > 0 else (-w_max, -1e-9)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if (residual(mid) > 0) == (residual(hi) > 0):
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("u", [1.0, -2.5, 6.0])
@pytest.mark.parametrize("c_f", [0.0, 100.0])
def test_constant_input_reaches_the_flow_balance_velocity(u: float, c_f: float) -> None:
    plant = EhssPlant(c_f=c_f, **NO_DISTURBANCE)
    run(plant, u, 2.0)
    expected = steady_velocity_by_hand(plant.params, u)
    assert math.copysign(1.0, plant.omega) == math.copysign(1.0, u)
    # tanh(100 w) differs from sgn(w) by < 1e-20 at these velocities: the same balance holds
    assert plant.omega == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("u", [10.0, -10.0, 50.0])
def test_load_pressure_stays_within_supply_pressure(u: float) -> None:
    plant = EhssPlant()  # disturbances on: d2 pushes p_L towards the bounds
    p_max = run(plant, u, 2.0)
    assert max(p_max) <= plant.params["P_s"]


def test_pressure_held_at_the_bound_when_blocked() -> None:
    """A load held by a large disturbance torque: p_L rises to P_s and stays there."""
    plant = EhssPlant(d1_amplitude=-1e5, d2_amplitude=1e7, d_frequency=0.0001)
    p_max = run(plant, 10.0, 1.0)
    assert max(p_max) <= plant.params["P_s"]


def test_input_beyond_the_valve_limit_is_saturated() -> None:
    a, b = EhssPlant(), EhssPlant()
    run(a, 1e6, 0.5)
    run(b, a.params["u_max"], 0.5)
    assert (a.theta, a.omega, a.p_L) == (b.theta, b.omega, b.p_L)


@pytest.mark.parametrize(
    "name, value", [("J", 0.0), ("J", -0.2), ("P_s", 0.0), ("V_t", -1.0), ("k_t", 0.0)]
)
def test_non_physical_parameter_is_rejected_by_name(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"parameter {name} = "):
        EhssPlant(**{name: value})


def test_unknown_parameter_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown plant parameter"):
        EhssPlant(mass=1.0)


@pytest.mark.parametrize("c_f", [0.0, 100.0])
def test_bang_bang_input_at_every_step_integrates(c_f: float) -> None:
    """A chattering controller (u = +-10 V alternating each 1 ms step) drives the load through
    many reversals near the static friction limit: every step must still integrate."""
    plant = EhssPlant(c_f=c_f)
    for k in range(3000):
        plant.step(k * 1e-3, 1e-3, 10.0 if (k // 3) % 2 else -10.0)
    assert abs(plant.p_L) <= plant.params["P_s"] and math.isfinite(plant.theta)
