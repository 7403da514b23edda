"""Convergence of the plant integrator (issue: < 1e-6 rad over 2 s against a tight reference)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fmu_support.timegrid import snapped_interval
from plant_fmu.model import EhssPlant

H = 1e-3
SECONDS = 2.0


def u_test(t: float) -> float:
    return 2.0 * math.sin(2.0 * math.pi * t)


def trajectory(**params: float) -> np.ndarray:
    plant = EhssPlant(**params)
    theta = []
    for k in range(round(SECONDS / H)):
        t, h = snapped_interval(k * H, H)
        plant.step(t, h, u_test(k * H))
        theta.append(plant.theta)
    return np.array(theta)


@pytest.mark.parametrize("c_f", [0.0, 100.0])
def test_default_tolerance_is_within_1e_6_rad_of_a_tight_reference(c_f: float) -> None:
    default = trajectory(c_f=c_f)
    reference = trajectory(c_f=c_f, rel_tol=1e-12)
    assert np.max(np.abs(default - reference)) < 1e-6


@pytest.mark.parametrize("c_f", [0.0, 100.0])
def test_tightening_the_tolerance_converges(c_f: float) -> None:
    reference = trajectory(c_f=c_f, rel_tol=1e-12)
    errors = [np.max(np.abs(trajectory(c_f=c_f, rel_tol=tol) - reference)) for tol in (1e-5, 1e-7)]
    assert errors[1] < errors[0] / 10


def test_smooth_friction_agrees_with_an_independent_integrator() -> None:
    """c_f = 100 has a smooth right-hand side: scipy's DOP853 at rtol 1e-12 is a reference
    that shares nothing with our integrator but the physics."""
    plant = EhssPlant(c_f=100.0)
    y = [0.0, 0.0, 0.0]
    ours = trajectory(c_f=100.0)
    theirs = []
    for k in range(round(SECONDS / H)):
        t, h = snapped_interval(k * H, H)
        u = plant.saturate(u_test(k * H))
        sol = solve_ivp(
            lambda tt, yy, u=u: plant.derivative(tt, yy[1], yy[2], u, 1),
            (t, t + h),
            y,
            method="DOP853",
            rtol=1e-12,
            atol=[1e-14, 1e-12, 1e-5],
        )
        y = list(sol.y[:, -1])
        theirs.append(y[0])
    assert np.max(np.abs(ours - np.array(theirs))) < 1e-6
