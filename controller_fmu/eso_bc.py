"""Comparison controller 3 of section 5.1: ESO-based backstepping (ESO-BC), eqs. (59)-(60), with
Table 2's nominal parameters. The printed equations are repaired as listed in docs/deviations.md
("ESO-BC"); what is implemented is:

Nominal functions, x = (x1, x2, x3) = (theta, omega, D_m p_L / J) as in eq. (11):

    f10(x2)     = -(B0/J) x2 - (1/J)(tau_c0 + tau_s0 exp(-|x2|/omega_s)) tanh(c_f x2)
    f20(x2, x3) = -(4 beta_e0 D_m^2 / (J V_t0)) x2 - (D_m/J)(4 beta_e0/V_t0) q0(J x3 / D_m)
    g20(x3, u)  = (D_m/J)(4 beta_e0 k_t0 / V_t0) sqrt(P_s - sgn(u) J x3 / D_m)

with q0(p) = C00 p^2 + C10 p + C20 the nominal leakage (7).

ESOs (60), a third-order one on (x1, x2, d1) and a second-order one on (x3, d2):

    x1h' = x2h + 3 w1 (x1 - x1h)
    x2h' = x3 + f10(x2h) + d1h + 3 w1^2 (x1 - x1h)
    d1h' = w1^3 (x1 - x1h)
    x3h' = f20(x2h, x3) + g20(x3, u) u + d2h + 2 w2 (x3 - x3h)
    d2h' = w2^2 (x3 - x3h)

Backstepping law (59), z1 = x1 - x1d, z2 = x2h - alpha1, z3 = x3 - alpha2:

    alpha1 = x1d' - k1 z1
    alpha2 = -f10(x2h) + alpha1' - k2 z2 - d1h
    u      = (-f20 - d2h + alpha2' - k3 z3) / g20

The alpha-dots are the time derivatives of alpha1, alpha2 along the ESOs (60) themselves
(``alpha_dot`` = 1): with the innovation i = x1 - x1h taken after the update through the
current sample, x1' ~ x1h' = x2h + 3 w1 i, x2' ~ a2 = x2h' = x3 + f10(x2h) + d1h + 3 w1^2 i and
d1' ~ d1h' = w1^3 i:

    alpha1'  = x1d'' - k1 (x1h' - x1d')
    alpha2'  = -f10'(x2h) a2 + x1d''' - k1 (a2 - x1d'') - k2 (a2 - alpha1') - d1h'

``alpha_dot`` = 0 drops the injection terms (i = 0: the nominal-model derivative). The injection
terms are what destabilises the loop when the innovation is the a-priori one of a predictor
ESO (one sample old); with the current estimator here it is small and the derivative is exact,
which halves mu_e (docs/deviations.md).

sgn(u) in g20 is the sign of the numerator, g20 being positive for either sign.

Discretisation: the ESOs are one linear system in (x1h, x2h, d1h, x3h, d2h) with inputs x1, x3
and the forcing terms F1 = f10(x2h) + (B0/J) x2h (the Coulomb/Stribeck part, nonlinear) and
F2 = g20 u - (D_m/J)(4 beta_e0/V_t0) q0. Between two samples the linear part is propagated
exactly (matrix exponential): the measured x1, x3 are taken linear between their samples
(first-order hold), u is the value the plant held, F1 and F2 are held over each of ``n_sub``
sub-steps. The observer state at t therefore uses the sample at t (a current estimator), and
u(t) is computed from it. Holding F1 is explicit in the friction, whose largest slope is
(tau_c0 + tau_s0) c_f / J: the defaults c_f = 30 s/rad, n_sub = 16 keep that slope times the
sub-step at 0.70 (< 1); a larger c_f needs proportionally more sub-steps.

Sampled-data timing: ``step(t, theta, p_L)`` samples at t, works out the elapsed time from the
previous call (rounded to whole nanoseconds; the discretisation is recomputed when it changes),
advances the ESOs over it, and returns u(t). The first call initialises the observers from the
sample (x1h = theta, x3h = x3, x2h = d1h = d2h = 0). The controller never reads the plant's omega.
"""

from __future__ import annotations

import math

import numpy as np

from controller_fmu.look_ahead import step_restored
from controller_fmu.sampled import NS_PER_S, discretise, elapsed_ns
from controller_fmu.trajectories import REFERENCE_PARAMETERS, Reference
from fmu_support.params import (
    BULK_MODULUS,
    DISPLACEMENT,
    FLOW_GAIN,
    INERTIA,
    LEAKAGE_CONSTANT,
    LEAKAGE_LINEAR,
    LEAKAGE_QUADRATIC,
    OBSERVER_BANDWIDTH,
    SUPPLY_PRESSURE,
    VOLUME,
    Param,
    non_negative,
    positive,
    resolve,
)

ESO_BC_PARAMETERS: tuple[Param, ...] = (
    # gains, section 5.1 item 3
    positive("k1", "k_1", "1/s", 450.0, "backstepping gain on z1, eq. (59)"),
    positive("k2", "k_2", "1/s", 350.0, "backstepping gain on z2, eq. (59)"),
    positive("k3", "k_3", "1/s", 350.0, "backstepping gain on z3, eq. (59)"),
    positive(
        "omega1",
        "omega_1",
        "rad/s",
        1000.0,
        "bandwidth of the (x1, x2, d1) ESO, eq. (60)",
        **OBSERVER_BANDWIDTH,
    ),
    positive(
        "omega2",
        "omega_2",
        "rad/s",
        1000.0,
        "bandwidth of the (x3, d2) ESO, eq. (60)",
        **OBSERVER_BANDWIDTH,
    ),
    # Table 2: nominal hydraulics and viscous friction
    non_negative("B0", "B_0", "N.m.s/rad", 80.0, "nominal viscous friction, Table 2"),
    positive("beta_e0", "beta_e0", "Pa", 7e8, "nominal bulk modulus, Table 2", **BULK_MODULUS),
    positive(
        "k_t0",
        "k_t0",
        "m3/(s.V.Pa0.5)",
        1e-8,
        "nominal load flow coefficient, Table 2",
        **FLOW_GAIN,
    ),
    positive("V_t0", "V_t0", "m3", 1e-4, "nominal control volume, Table 2", **VOLUME),
    non_negative(
        "C00",
        "C_00",
        "m3/(s.Pa2)",
        0.0,
        "nominal quadratic leakage, Table 2 (blank)",
        **LEAKAGE_QUADRATIC,
    ),
    non_negative(
        "C10", "C_10", "m3/(s.Pa)", 1e-12, "nominal linear leakage, Table 2", **LEAKAGE_LINEAR
    ),
    Param(
        "C20", "C_20", "m3/s", 0.0, "nominal constant leakage, Table 2 (blank)", **LEAKAGE_CONSTANT
    ),
    # not in Table 2: taken from Table 1 (docs/deviations.md)
    non_negative("tau_c0", "tau_c0", "N.m", 35.0, "nominal Coulomb friction (Table 1 value)"),
    non_negative("tau_s0", "tau_s0", "N.m", 40.0, "nominal Stribeck friction (Table 1 value)"),
    positive("omega_s", "omega_s", "rad/s", 0.01, "nominal Stribeck velocity (Table 1 value)"),
    positive("P_s", "P_s", "Pa", 1e7, "nominal supply pressure (Table 1 value)", **SUPPLY_PRESSURE),
    non_negative(
        "c_f",
        "c_f",
        "s/rad",
        30.0,
        "friction smoothing tanh(c_f x2h) of the controller's own f10 (not the plant's c_f)",
    ),
    # interface: known plant constants, valve limit, reference
    positive(
        "D_m",
        "D_m",
        "m3/rad",
        5.8e-5,
        "radian displacement, known; x3 = D_m p_L / J",
        **DISPLACEMENT,
    ),
    positive("J", "J", "kg.m2", 0.2, "load inertia, known; x3 = D_m p_L / J", **INERTIA),
    positive("u_max", "u_max", "V", 10.0, "servo-valve input limit: u is clipped to +-u_max"),
    *REFERENCE_PARAMETERS,
    Param(
        "n_sub",
        "-",
        "1",
        16.0,
        "ESO sub-steps per sample (nonlinear terms held over each; linear part exact)",
        lower=1.0,
        upper=1000.0,
        integer=True,
    ),
    Param(
        "alpha_dot",
        "-",
        "1",
        1.0,
        "how alpha1', alpha2' are formed: 1 along the ESOs (60) with their injection terms, "
        "0 along the nominal model only (x2' = x3 + f10 + d1h, d1h' = 0)",
        lower=0.0,
        upper=1.0,
        integer=True,
    ),
)

MIN_HEAD = 1e-3  # floor of (P_s - sgn(u) p_L) / P_s under the valve's square root in g20


class EsoBcController:
    """Section 5.1, controller 3: ESO-based backstepping, eqs. (59)-(60), repaired."""

    def __init__(self, **overrides: float) -> None:
        self.params = resolve(ESO_BC_PARAMETERS, overrides, "ESO-BC")
        p = self.params
        self._ref = Reference(p["ref_amplitude"], p["ref_frequency"])
        self._n_sub = int(p["n_sub"])
        self._inv_J = 1.0 / p["J"]
        self._x3_per_pa = p["D_m"] / p["J"]  # x3 = D_m p_L / J
        hyd = 4.0 * p["beta_e0"] / p["V_t0"]
        self._a_x2 = hyd * p["D_m"] ** 2 / p["J"]  # 4 beta_e0 D_m^2 / (J V_t0)
        self._leak_gain = self._x3_per_pa * hyd  # (D_m/J)(4 beta_e0/V_t0)
        self._g_gain = self._leak_gain * p["k_t0"]  # (D_m/J)(4 beta_e0 k_t0/V_t0)
        self._viscous = p["B0"] / p["J"]
        self._alpha_dot_observer = p["alpha_dot"] == 1.0
        self.reset()

    def reset(self) -> None:
        """Forget every sample: the next ``step`` initialises the observers from its inputs."""
        self.started = False
        self.t_prev = 0.0
        self.x1_prev = 0.0
        self.x3_prev = 0.0
        self.x1_hat = 0.0
        self.x2_hat = 0.0
        self.d1_hat = 0.0
        self.x3_hat = 0.0
        self.d2_hat = 0.0
        self.u = 0.0
        self.theta_ref = 0.0
        self.e1 = 0.0
        self._coef_dt_ns = -1
        self._coef: tuple[tuple[float, ...], ...] = ()

    # -- nominal model --------------------------------------------------------------------

    def coulomb(self, x2: float) -> float:
        """Coulomb/Stribeck part of f10: -(1/J)(tau_c0 + tau_s0 e^(-|x2|/omega_s)) tanh(c_f x2)."""
        p = self.params
        level = p["tau_c0"] + p["tau_s0"] * math.exp(-abs(x2) / p["omega_s"])
        return -level * math.tanh(p["c_f"] * x2) * self._inv_J

    def f10(self, x2: float) -> float:
        """Nominal f1 of eq. (12) with Table 2's B0 (1/J on the friction restored)."""
        return -self._viscous * x2 + self.coulomb(x2)

    def df10(self, x2: float) -> float:
        """d f10 / d x2, for alpha2'."""
        p = self.params
        stribeck = p["tau_s0"] * math.exp(-abs(x2) / p["omega_s"])
        th = math.tanh(p["c_f"] * x2)
        sgn = 1.0 if x2 > 0.0 else -1.0 if x2 < 0.0 else 0.0
        d_level = -stribeck * sgn / p["omega_s"]
        d_coulomb = d_level * th + (p["tau_c0"] + stribeck) * p["c_f"] * (1.0 - th * th)
        return -self._viscous - d_coulomb * self._inv_J

    def leakage_rate(self, x3: float) -> float:
        """The leakage part of f20 in x3 units: (D_m/J)(4 beta_e0/V_t0) q0(J x3/D_m), eq. (7)."""
        p = self.params
        p_l = x3 / self._x3_per_pa
        return self._leak_gain * ((p["C00"] * p_l + p["C10"]) * p_l + p["C20"])

    def f20(self, x2: float, x3: float) -> float:
        """Nominal f2 of eq. (12): -(4 beta_e0 D_m^2/(J V_t0)) x2 - (D_m/J)(4 beta_e0/V_t0) q0."""
        return -self._a_x2 * x2 - self.leakage_rate(x3)

    def g20(self, x3: float, sign_u: float) -> float:
        """Nominal g2 of eq. (12) with the D_m/J factor of x3 = D_m p_L / J restored."""
        ps = self.params["P_s"]
        head = ps - sign_u * x3 / self._x3_per_pa
        return self._g_gain * math.sqrt(max(head, MIN_HEAD * ps))

    # -- ESO discretisation ---------------------------------------------------------------

    def _coefficients(self, dt_ns: int) -> None:
        """Exact discretisation of the linear part of (60) over one sub-step."""
        p = self.params
        w1, w2 = p["omega1"], p["omega2"]
        a = np.zeros((5, 5))
        a[0, 0], a[0, 1] = -3.0 * w1, 1.0
        a[1, 0], a[1, 1], a[1, 2] = -3.0 * w1**2, -self._viscous, 1.0
        a[2, 0] = -(w1**3)
        a[3, 1], a[3, 3], a[3, 4] = -self._a_x2, -2.0 * w2, 1.0
        a[4, 3] = -(w2**2)
        b_foh = np.array(  # inputs x1, x3 (measured, linear between samples)
            [[3.0 * w1, 0.0], [3.0 * w1**2, 1.0], [w1**3, 0.0], [0.0, 2.0 * w2], [0.0, w2**2]]
        )
        b_zoh = np.zeros((5, 2))  # forcing F1 (into x2h'), F2 (into x3h'), held
        b_zoh[1, 0] = b_zoh[3, 1] = 1.0
        s3 = w1**2
        state_scale = np.array([1.0, w1, s3, s3, s3 * w2])
        h = dt_ns / NS_PER_S / self._n_sub
        phi, g0, g1, gz = discretise(
            a, b_foh, b_zoh, h, state_scale, np.array([1.0, s3]), np.array([s3, s3 * w2])
        )
        rows = np.hstack([phi, g0, g1, gz])
        self._coef = tuple(tuple(float(v) for v in row) for row in rows)
        self._coef_dt_ns = dt_ns

    def _advance(self, dt_ns: int, x1: float, x3: float) -> None:
        """Eq. (60) from the previous sample to this one, with u held at its previous value."""
        if dt_ns != self._coef_dt_ns:
            self._coefficients(dt_ns)
        coef = self._coef
        n = self._n_sub
        u = self.u
        sign_u = 1.0 if u > 0.0 else -1.0 if u < 0.0 else 0.0
        z = (self.x1_hat, self.x2_hat, self.d1_hat, self.x3_hat, self.d2_hat)
        y0, x30 = self.x1_prev, self.x3_prev
        dy, dx3 = (x1 - y0) / n, (x3 - x30) / n
        for j in range(n):
            ya, yb = y0 + j * dy, y0 + (j + 1) * dy
            xa, xb = x30 + j * dx3, x30 + (j + 1) * dx3
            x3_mid = 0.5 * (xa + xb)
            f1 = self.coulomb(z[1])
            f2 = self.g20(x3_mid, sign_u) * u - self.leakage_rate(x3_mid)
            z0, z1, z2, z3, z4 = z
            z = tuple(
                c[0] * z0
                + c[1] * z1
                + c[2] * z2
                + c[3] * z3
                + c[4] * z4
                + c[5] * ya
                + c[6] * xa
                + c[7] * yb
                + c[8] * xb
                + c[9] * f1
                + c[10] * f2
                for c in coef
            )
        self.x1_hat, self.x2_hat, self.d1_hat, self.x3_hat, self.d2_hat = z

    # -- the sampled-data step ------------------------------------------------------------

    def step(self, t: float, theta: float, p_L: float) -> float:
        """Sample at t, advance the ESOs (60) over the elapsed time, return u(t) of eq. (59)."""
        x1, x3 = theta, self._x3_per_pa * p_L
        if not self.started:
            self.started = True
            self.x1_hat, self.x2_hat, self.d1_hat = x1, 0.0, 0.0
            self.x3_hat, self.d2_hat = x3, 0.0
        else:
            dt_ns = elapsed_ns(self.t_prev, t)
            if dt_ns > 0:
                self._advance(dt_ns, x1, x3)
        self.t_prev, self.x1_prev, self.x3_prev = t, x1, x3
        self.u = self.control(t, x1, x3)
        return self.u

    def control(self, t: float, x1: float, x3: float) -> float:
        """Eq. (59) from the current estimates, clipped to the valve limit."""
        p = self.params
        k1, k2, k3 = p["k1"], p["k2"], p["k3"]
        x1d, dx1d, ddx1d, dddx1d = self._ref.derivatives(t)
        x2h = self.x2_hat
        f10 = self.f10(x2h)
        # innovation after the update through this sample (a-posteriori): zero for alpha_dot = 0
        inn = (x1 - self.x1_hat) if self._alpha_dot_observer else 0.0
        w1 = p["omega1"]
        dx1 = x2h + 3.0 * w1 * inn  # x1h' of (60): the velocity alpha1 is differentiated with
        a2 = x3 + f10 + self.d1_hat + 3.0 * w1 * w1 * inn  # x2h' of (60)
        dd1 = w1 * w1 * w1 * inn  # d1h' of (60)
        z1 = x1 - x1d
        alpha1 = dx1d - k1 * z1
        z2 = x2h - alpha1
        dalpha1 = ddx1d - k1 * (dx1 - dx1d)
        alpha2 = -f10 + dalpha1 - k2 * z2 - self.d1_hat
        dalpha2 = -self.df10(x2h) * a2 + dddx1d - k1 * (a2 - ddx1d) - k2 * (a2 - dalpha1) - dd1
        z3 = x3 - alpha2
        numerator = -self.f20(x2h, x3) - self.d2_hat + dalpha2 - k3 * z3
        sign_u = 1.0 if numerator > 0.0 else -1.0 if numerator < 0.0 else 0.0
        u = numerator / self.g20(x3, sign_u)
        u_max = p["u_max"]
        self.theta_ref, self.e1 = x1d, z1
        return u_max if u > u_max else -u_max if u < -u_max else u

    def step_ahead(self, t: float, theta: float, p_L: float) -> float:
        """The u of a step at t on the given (predicted) samples, the state left as it was (the
        delay compensation's look-ahead, controller_fmu/delay.py): a step only rebinds this
        core's attributes (floats, ints, tuples; controller_fmu/look_ahead.py)."""
        return step_restored(self.step, (self,), t, theta, p_L)

    def diagnostics(self) -> dict[str, float]:
        """theta_ref = x1d, e1 = theta - x1d, omega_est = x2h, and the ESOs' d1h, d2h."""
        return {
            "theta_ref": self.theta_ref,
            "e1": self.e1,
            "omega_est": self.x2_hat,
            "d1_hat": self.d1_hat,
            "d2_hat": self.d2_hat,
        }
