"""Comparison controller 4 of section 5.1: PID, K_p = 750, K_I = 500, K_D = 0.02 on e = x1d - theta.

    u = K_p e + K_I integral(e) + K_D (x1d' - omega_f),       clipped to |u| <= u_max

The paper gives only the three gains. What it leaves open is filled in as follows
(docs/deviations.md, "PID"):

- Derivative: derivative on measurement. The reference's derivative x1d' is analytic (eqs.
  (65)-(66)); the measured velocity omega_f is theta through a first-order derivative filter
  s / (T_f s + 1), discretised exactly for theta linear between samples (first-order hold).
  Its gain at the Nyquist frequency is below 1 / T_f, so the sampling never reaches the valve
  amplified by more than K_D / T_f = 10 V/rad (beside K_p = 750 V/rad).
- Integral: trapezoidal over the elapsed time between samples.
- Anti-windup at the valve limit: conditional integration (clamping). The integral is frozen
  while the unsaturated output is beyond +-u_max and the error would drive it further out.

Sampled-data timing: ``step(t, theta, p_L)`` samples at t, advances the filter and the integral
over the elapsed time since the previous call (the first call initialises from the sample), and
returns u(t), held by the plant over [t, t + h]. The controller never reads the plant's omega.
"""

from __future__ import annotations

import math

from controller_fmu.look_ahead import step_restored
from controller_fmu.sampled import NS_PER_S, elapsed_ns
from controller_fmu.trajectories import REFERENCE_PARAMETERS, Reference
from fmu_support.params import (
    DISPLACEMENT,
    INERTIA,
    Param,
    non_negative,
    positive,
    resolve,
)

PID_PARAMETERS: tuple[Param, ...] = (
    non_negative("Kp", "K_p", "V/rad", 750.0, "proportional gain on e = x1d - theta, section 5.1"),
    non_negative("Ki", "K_I", "V/(rad.s)", 500.0, "integral gain, section 5.1"),
    non_negative("Kd", "K_D", "V.s/rad", 0.02, "derivative gain, section 5.1"),
    positive(
        "T_f",
        "T_f",
        "s",
        2e-3,
        "time constant of the derivative filter s/(T_f s + 1) on the measured theta",
        lower=1e-6,
        upper=1e3,
        bounds="from 1 us, below any sampling step, to 1e3 s, where no derivative action is left",
    ),
    positive("u_max", "u_max", "V", 10.0, "servo-valve input limit; the integral clamps there"),
    positive(
        "D_m",
        "D_m",
        "m3/rad",
        5.8e-5,
        "radian displacement (interface; unused by PID)",
        **DISPLACEMENT,
    ),
    positive("J", "J", "kg.m2", 0.2, "load inertia (interface; unused by PID)", **INERTIA),
    *REFERENCE_PARAMETERS,
)


class PidController:
    """Section 5.1, controller 4: the PID law of the module docstring."""

    def __init__(self, **overrides: float) -> None:
        self.params = resolve(PID_PARAMETERS, overrides, "PID")
        p = self.params
        self._ref = Reference(p["ref_amplitude"], p["ref_frequency"])
        self.reset()

    def reset(self) -> None:
        """Forget every sample: the next ``step`` initialises from its inputs."""
        self.started = False
        self.t_prev = 0.0
        self.theta_prev = 0.0
        self.e_prev = 0.0
        self.integral = 0.0  # integral of e [rad.s]
        self.theta_filt = 0.0  # state of the derivative filter [rad]
        self.omega_f = 0.0  # filtered measured velocity [rad/s]
        self.u = 0.0
        self.theta_ref = 0.0
        self.e1 = 0.0
        self.saturated = False
        self._coef_dt_ns = -1
        self._a = self._b0 = self._b1 = 0.0

    def _filter_coefficients(self, dt_ns: int) -> None:
        """Exact discretisation of T_f x' = theta - x with theta linear over the step (FOH)."""
        dt = dt_ns / NS_PER_S
        tf = self.params["T_f"]
        a = math.exp(-dt / tf)
        ramp = 1.0 - tf / dt * (1.0 - a)  # response to a unit ramp of theta over the step
        self._a, self._b0, self._b1 = a, (1.0 - a) - ramp, ramp
        self._coef_dt_ns = dt_ns

    def step(self, t: float, theta: float, p_L: float) -> float:
        """Sample theta at t, advance filter and integral over the elapsed time, return u(t)."""
        p = self.params
        x1d, dx1d, _, _ = self._ref.derivatives(t)
        e = x1d - theta
        if not self.started:
            self.started = True
            self.theta_filt = theta
        else:
            dt_ns = elapsed_ns(self.t_prev, t)
            if dt_ns > 0:
                self._advance(dt_ns, theta, e)
        self.t_prev, self.theta_prev, self.e_prev = t, theta, e
        u_raw = p["Kp"] * e + p["Ki"] * self.integral + p["Kd"] * (dx1d - self.omega_f)
        u_max = p["u_max"]
        self.saturated = abs(u_raw) > u_max
        self.u = u_max if u_raw > u_max else -u_max if u_raw < -u_max else u_raw
        self.theta_ref, self.e1 = x1d, theta - x1d
        return self.u

    def _advance(self, dt_ns: int, theta: float, e: float) -> None:
        if dt_ns != self._coef_dt_ns:
            self._filter_coefficients(dt_ns)
        tf = self.params["T_f"]
        self.theta_filt = self._a * self.theta_filt + self._b0 * self.theta_prev + self._b1 * theta
        self.omega_f = (theta - self.theta_filt) / tf
        # conditional integration: hold the integral while the last output sat on the limit and
        # this error would push it further into saturation
        winding = self.saturated and (e > 0.0) == (self.u > 0.0)
        if not winding:
            self.integral += 0.5 * (self.e_prev + e) * dt_ns / NS_PER_S

    def step_ahead(self, t: float, theta: float, p_L: float) -> float:
        """The u of a step at t on the given (predicted) samples, the state left as it was (the
        delay compensation's look-ahead, controller_fmu/delay.py): a step only rebinds this
        core's attributes (floats, ints, tuples; controller_fmu/look_ahead.py)."""
        return step_restored(self.step, (self,), t, theta, p_L)

    def diagnostics(self) -> dict[str, float]:
        """theta_ref = x1d(t), e1 = theta - x1d, omega_est = the filtered measured velocity."""
        return {"theta_ref": self.theta_ref, "e1": self.e1, "omega_est": self.omega_f}
