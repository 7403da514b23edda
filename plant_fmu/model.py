"""The electro-hydraulic rotary actuator, eqs. (1)-(10) of the paper, with its true nonlinearities.

State: angular position theta [rad], velocity omega [rad/s] and load pressure p_L [Pa]. The load
pressure is the physical state; x3 = D_m p_L / J of eq. (11) is only formed by the controllers
(docs/deviations.md, "Plant").

    theta' = omega                                                               (1)
    J omega' = D_m p_L - tau_f(omega) + J d1(t)                           (1), (2), (3), (11)
    (V_t / 4 beta_e) p_L' = -D_m omega - q_L(p_L) + Q_L(u, p_L) + (V_t / 4 beta_e)(J/D_m) d2(t)
                                                                          (6), (7), (8)-(9), (11)

with tau_f = B omega + (tau_c0 + tau_s0 exp(-|omega|/omega_s)) sgn(omega) (3) (or tanh(c_f omega),
eq. (4), when c_f > 0), q_L = c_1 p_L^2 + c_2 p_L + c_3 (7), Q_L = k_t u sqrt(P_s - sgn(u) p_L)
(8)-(10) with u saturated at +-u_max, and the injected d1(t) = d1_amplitude sin(d_frequency t),
d2(t) = d2_amplitude sin(d_frequency t) (61) added to the omega' and x3' equations of (11).

The sgn friction is a set-valued law at omega = 0: the plant switches between slip (omega != 0,
friction sign fixed) and stick (omega = 0 held while the driving torque D_m p_L + J d1 stays within
the static friction tau_c0 + tau_s0). Each mode has a smooth right-hand side; the switching times
are located by root finding, so an embedded Runge-Kutta method keeps its order (plant_fmu/
integrator.py). Pressure bounds: |p_L| <= P_s, the physical limit of two chambers each between 0
and P_s; the valve's square root is taken of max(0, P_s - sgn(u) p_L) and p_L' is cut to zero
when p_L sits on a bound and would leave it (the relief/cavitation limit), see docs/model.md.
"""

from __future__ import annotations

import math

from fmu_support.params import resolve
from plant_fmu.integrator import DormandPrince
from plant_fmu.noise import gaussian
from plant_fmu.parameters import PLANT_PARAMETERS
from plant_fmu.stiffness import too_stiff

STATE = ("theta", "omega", "p_L")
STICK = 0  # friction mode: omega = 0 held by static friction; +1 / -1: slipping with that sign


class EhssPlant:
    """The plant core: ``step(t, h, u)`` advances theta, omega, p_L over [t, t + h] with u held."""

    def __init__(self, **overrides: float) -> None:
        self.params = resolve(PLANT_PARAMETERS, overrides, "plant")
        p = self.params
        if abs(p["p_L0"]) > p["P_s"]:
            raise ValueError(
                f"parameter p_L0 = {p['p_L0']!r} Pa is outside [-P_s, P_s] with P_s = "
                f"{p['P_s']!r} Pa"
            )
        stiff = too_stiff(p)
        if stiff:
            raise ValueError(stiff)
        self._coefficients()
        rtol = p["rel_tol"]
        # absolute tolerances: rtol times a nominal size of each state (1 rad, 1 rad/s, P_s)
        self._solver = DormandPrince(rtol, (rtol, rtol, rtol * p["P_s"]))
        self.reset()

    def _coefficients(self) -> None:
        """Plain float attributes for the right-hand side, computed once from the parameters."""
        p = self.params
        for name in ("B", "D_m", "tau_c0", "tau_s0", "k_t", "c_1", "c_2", "c_3", "P_s", "c_f"):
            setattr(self, f"_{name}", p[name])
        self._inv_J = 1.0 / p["J"]
        self._inv_omega_s = 1.0 / p["omega_s"]
        self._hyd = 4.0 * p["beta_e"] / p["V_t"]  # 4 beta_e / V_t, eq. (6)
        self._w_d = p["d_frequency"]
        self._d1 = p["d1_amplitude"]
        self._d2_pressure = p["J"] / p["D_m"] * p["d2_amplitude"]  # x3' = (D_m/J) p_L'
        self._static_friction = p["tau_c0"] + p["tau_s0"]
        self._smooth = p["c_f"] > 0.0
        self._u_max = p["u_max"]
        self.noisy = p["theta_noise"] > 0.0 or p["p_L_noise"] > 0.0  # else measurement is exact
        # what ``derivative`` reads, in one tuple: one attribute lookup and an unpacking per
        # call instead of 17 lookups (the same values, so the same arithmetic)
        self._rhs_coef = (
            self._w_d, self._c_1, self._c_2, self._c_3, self._P_s, self._k_t, self._hyd,
            self._D_m, self._d2_pressure, self._smooth, self._tau_c0, self._tau_s0,
            self._inv_omega_s, self._B, self._c_f, self._inv_J, self._d1,
        )  # fmt: skip

    def reset(self) -> None:
        """Return to the initial state given by theta0, omega0, p_L0."""
        p = self.params
        self.theta = p["theta0"]
        self.omega = p["omega0"]
        self.p_L = p["p_L0"]
        self.mode = 1 if self.omega > 0.0 else -1 if self.omega < 0.0 else None
        self.h_internal = 1e-4  # last accepted internal step [s]; the solver's memory
        self.u_applied = 0.0  # the valve input held over the last step, saturated [V]

    # -- physics -----------------------------------------------------------------------------

    def disturbances(self, t: float) -> tuple[float, float]:
        """Eq. (61): d1(t) [rad/s2] and d2(t) [rad/s3]."""
        s = math.sin(self.params["d_frequency"] * t)
        return self.params["d1_amplitude"] * s, self.params["d2_amplitude"] * s

    def measurement(self, t: float) -> tuple[float, float]:
        """What the sensors read at time t: theta and p_L with their Gaussian noise (seeded by
        ``noise_seed``, a function of t only); the true values when the noise is zero."""
        p = self.params
        theta, p_L = self.theta, self.p_L
        if p["theta_noise"] > 0.0:
            theta += p["theta_noise"] * gaussian(int(p["noise_seed"]), 0, t)
        if p["p_L_noise"] > 0.0:
            p_L += p["p_L_noise"] * gaussian(int(p["noise_seed"]), 1, t)
        return theta, p_L

    def saturate(self, u: float) -> float:
        """The servo valve's input limit |u| <= u_max; out-of-range inputs are clipped."""
        u_max = self._u_max
        return u_max if u > u_max else -u_max if u < -u_max else u

    def driving_torque(self, t: float, p_L: float) -> float:
        """Torque on the load at omega = 0 other than friction: D_m p_L + J d1(t), eqs. (1)-(2)."""
        return self.params["D_m"] * p_L + self.params["J"] * self.disturbances(t)[0]

    def derivative(
        self, t: float, omega: float, p_L: float, u: float, mode: int | None
    ) -> tuple[float, float, float]:
        """The state derivative (theta', omega', p_L') of the module docstring in friction mode
        ``mode``; theta enters none of eqs. (1)-(10), so it is not an argument.

        Pressure, eqs. (6)-(9) with d2 of (61): p_L' = (4 beta_e/V_t)(k_t u sqrt(P_s - sgn(u)
        p_L) - q_L - D_m omega) + (J/D_m) d2, held inside |p_L| <= P_s. Friction: eq. (3) in
        slip mode ``mode`` = +-1, its sign the mode's and exp(-mode omega/omega_s) extending
        the branch smoothly a little past omega = 0 (where the integrator locates the switch);
        or eq. (4) with tanh(c_f omega) when c_f > 0. Coefficients are precomputed in
        ``_coefficients`` and read as one tuple (this runs seven times per integrator step).
        """
        (w_d, c_1, c_2, c_3, P_s, k_t, hyd, D_m, d2_pressure, smooth, tau_c0, tau_s0,
         inv_omega_s, B, c_f, inv_J, d1) = self._rhs_coef  # fmt: skip
        s = math.sin(w_d * t)
        leak = (c_1 * p_L + c_2) * p_L + c_3  # eq. (7)
        if u > 0.0:
            head = P_s - p_L
            flow = k_t * u * math.sqrt(head) if head > 0.0 else 0.0
        elif u < 0.0:
            head = P_s + p_L
            flow = k_t * u * math.sqrt(head) if head > 0.0 else 0.0
        else:
            flow = 0.0
        dp = hyd * (flow - leak - D_m * omega) + d2_pressure * s
        if (p_L >= P_s and dp > 0.0) or (p_L <= -P_s and dp < 0.0):
            dp = 0.0
        if mode == STICK:
            return 0.0, 0.0, dp
        if smooth:
            level = tau_c0 + tau_s0 * math.exp(-abs(omega) * inv_omega_s)
            friction = B * omega + level * math.tanh(c_f * omega)
        else:
            exponent = -mode * omega * inv_omega_s
            level = tau_c0 + tau_s0 * math.exp(exponent if exponent < 50.0 else 50.0)
            friction = B * omega + mode * level
        return omega, (D_m * p_L - friction) * inv_J + d1 * s, dp

    def mode_at_rest(self, t: float, p_L: float) -> int:
        """At omega = 0: stick while |D_m p_L + J d1| <= tau_c0 + tau_s0, else slip its way."""
        torque = self.driving_torque(t, p_L)
        if abs(torque) <= self._static_friction:
            return STICK
        return 1 if torque > 0.0 else -1

    # -- time stepping ------------------------------------------------------------------------

    def step(self, t: float, h: float, u: float) -> None:
        """Advance the state over [t, t + h] with the valve input u held (saturated)."""
        u = self.u_applied = self.saturate(u)
        if self._smooth:
            self.mode = 1  # unused by eq. (4)
        elif self.mode is None or (self.mode != STICK and self.omega == 0.0):
            self.mode = self.mode_at_rest(t, self.p_L)
        state = (self.theta, self.omega, self.p_L)
        state, self.mode, self.h_internal = self._solver.integrate(
            self, t, t + h, state, u, self.mode, self.h_internal
        )
        theta, omega, p_L = state
        if not math.isfinite(theta + omega + p_L):  # never clamp a NaN into a bound
            for name, value in zip(STATE, state, strict=True):
                if not math.isfinite(value):
                    raise FloatingPointError(
                        f"plant state {name} = {value!r} is not finite at t = {t + h!r} s"
                    )
        ps = self._P_s
        self.theta, self.omega = theta, omega
        # min(ps, max(-ps, p_L)) written out (the same value: p_L is finite here)
        self.p_L = ps if p_L >= ps else -ps if p_L <= -ps else p_L

    def switching_function(self, t: float, state: tuple[float, float, float], mode: int) -> float:
        """Positive while mode ``mode`` is valid, crossing zero at its end.

        Slip with sign s ends when s omega reaches 0; stick ends when the driving torque
        leaves the static friction band. Not used for the smooth friction of eq. (4).
        """
        if self._smooth:
            return 1.0
        if mode == STICK:
            return self._static_friction - abs(self.driving_torque(t, state[2]))
        return mode * state[1]

    def next_mode(
        self, t: float, state: tuple[float, float, float], mode: int, held: bool
    ) -> tuple[tuple[float, float, float], int]:
        """The state and mode just after a switch found by the integrator.

        ``held`` is False when mode ``mode`` did not hold for any time at all from ``state``:
        then a slip that cannot start (the torque balance tips back within the step) sticks.
        """
        if mode == STICK:
            torque = self.driving_torque(t, state[2])
            return state, 1 if torque > 0.0 else -1
        at_rest = (state[0], 0.0, state[2])  # slip ended: velocity reached zero
        new_mode = self.mode_at_rest(t, state[2])
        if new_mode == mode and not held:
            return at_rest, STICK
        return at_rest, new_mode
