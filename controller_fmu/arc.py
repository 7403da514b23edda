"""The adaptive robust controller of Section 3: surfaces (14)-(15)/(44), differentiators (27)-(28),
RBF approximators (33) with adaptation (36), (40), (47), NN-DOBs (37) and the control law (43).

Sampled-data semantics (docs/master.md): ``step(t, theta, p_L)`` samples the measurements at t,
advances every internal state over the interval since the previous call, and returns u(t), held
by the plant over [t, t + h]. The elapsed time is worked out from successive t (the first call, or
the first after ``reset``, initialises from the sample and advances nothing), so the core needs
no step-size parameter; internal sub-steps of the differentiators are the parameter
``diff_substeps``. The true velocity is never read: omega comes from the differentiator (27).

Order of one step at t_k with dt = t_k - t_{k-1}:
 1. x3 = D_m p_L / J (11); differentiators (27), (28) over dt -> x2_bar, x2_bar', x3_bar'; by
    default (``diff_known_input`` = 1) (27) takes the part of theta'' that is measured or
    modelled, x3 + f1_hat (f1_hat of step k-1), as a known input (docs/deviations.md, "Eq. (27)
    with its known input");
 2. e1, e2 (44), s (14); activations h(x), h(O) with x = [x1, x2_bar, x3] and
    O = [x1, x2_bar, x3, u_{k-1}] (32), one vector per input set shared by its networks;
 3. network outputs (33), (39), (46) with the current weights; DOBs (37) over dt with the
    residual sampled at t_k and u_{k-1}, the input held over that interval (by default the
    type-2 reading of (37), ``dob1_order`` = ``dob2_order`` = 2; 1 = the printed first-order;
    the d1 line in the velocity form, ``dob1_rate`` = 1: x2_bar' is the interval's change of
    x2_bar over dt, not the acceleration estimate);
 4. sigma = s' + k s (15)/(44), s' from (17) with the estimates (or from the differentiator);
 5. weights (36), (40), (47) advanced over dt with sigma_k, h_k (exact for the linear
    leakage); they are used from the next step on;
 6. control law (43), clipped to +-u_max (the valve limit; the DOB and the g2 law use the
    applied u).

Every piece of state is an instance attribute (floats, lists, numpy arrays): ``copy.deepcopy``
or pickle of the object captures it all.
"""

from __future__ import annotations

import math
import operator

from controller_fmu.arc_parameters import (
    ARC_PARAMETERS,
    GAIN_MAX,
    GAIN_MIN,
    GAIN_PRIOR,
    RBF_SMC,
)
from controller_fmu.dob import DisturbanceObserver, Type2DisturbanceObserver
from controller_fmu.levant import LevantDifferentiator
from controller_fmu.look_ahead import step_restored
from controller_fmu.rbf import RbfLayer, RbfLayers, RbfNetworks, halton_centres
from controller_fmu.trajectories import Reference
from fmu_support.params import resolve

NETWORKS = ("f1", "df1", "f2", "g2", "G1", "G2")  # on h(x): f1, f1', f2; on h(O): g2, G1, G2
STEP_DIAGNOSTICS = (
    "theta_ref",
    "e1",
    "omega_est",
    "acc_est",
    "x3_rate_est",
    "s",
    "sigma",
    "d1_hat",
    "d2_hat",
    "f1_hat",
    "df1_hat",
    "f2_hat",
    "g2_hat",
    "G1_hat",
    "G2_hat",
    "u_eq",
    "u_sw",
    "u_unsat",
)
WEIGHT_NORMS = tuple(f"W_{name}_norm" for name in NETWORKS)
# the step values predict_measurements reads
_PREDICTION_FIELDS = operator.itemgetter(
    *(STEP_DIAGNOSTICS.index(n) for n in ("omega_est", "f1_hat", "f2_hat", "g2_hat", "G1_hat"))
)


class ArcController:
    """The ARC core (Section 3); ``use_dob = 0`` is the RBF-SMC of Section 5.1 item 2."""

    _base: dict[str, float] = {}
    # At one step of loop delay (the compensation of controller_fmu/delay.py runs) the law takes
    # the plant's nominal gain g2 of (12) as this factor times Table 2's. Where the one-step
    # prediction misses (the first samples of a break-away from stiction), the loop runs as the
    # delayed loop without compensation, whose per-sample loop gain g = g2 / g2_hat is stable
    # only below 0.89 (`scripts/arc_margins.py --only analysis`); 1.15 keeps g = 0.87 there on
    # the nominal plant (docs/deviations.md, "The ARC in Jacobi hosts"). The gain estimate's
    # regressor keeps Table 2's g2, so that rho_hat learns the plant and not the margin, and the
    # d2 observer, which closes on the law's g2_hat, is slowed by the same factor.
    DELAY_GAIN_MARGIN = 1.15

    def __init__(self, **overrides: float) -> None:
        self.params = resolve(ARC_PARAMETERS, self._base | overrides, "ARC controller")
        p = self.params
        self.reference = Reference(p["ref_amplitude"], p["ref_frequency"])
        self.use_dob = p["use_dob"] >= 0.5
        self.sigma_model = p["sigma_from_model"] >= 0.5
        self._x3_per_pa = p["D_m"] / p["J"]
        # nominal g2 of (12) with the D_m / J factor of x3 = D_m p_L / J (docs/deviations.md)
        self._g2_coef = (
            self._x3_per_pa * 4.0 * p["beta_e_nom"] * p["k_t_nom"] / p["V_t_nom"]
        )  # times sqrt(P_s - tanh(c_v u) p_L)
        self._motion_flow = self._g2_coef / p["k_t_nom"] * p["D_m"]
        self._g2_min = p["g2_floor"] * self._g2_coef * math.sqrt(p["P_s"])
        self._g2_coef_nominal, self._g2_min_nominal = self._g2_coef, self._g2_min
        n = int(p["n_nodes"])
        amp, w = p["ref_amplitude"], p["ref_frequency"]
        x3_range = self._x3_per_pa * p["P_s"]  # |x3| <= D_m P_s / J, Assumption 2
        offsets = [amp, 0.0, 0.0, 0.0]  # x1d in [0, 2A]
        scales = [amp, amp * w, x3_range, p["u_max"]]  # |x1d'| <= about A w
        self.layer_x = RbfLayer(
            halton_centres(n, 3, p["rbf_span"]), p["rbf_width"], offsets[:3], scales[:3]
        )
        self.layer_o = RbfLayer(
            halton_centres(n, 4, p["rbf_span"]), p["rbf_width"], offsets, scales
        )
        self.layers = RbfLayers([self.layer_x, self.layer_o])
        # the six networks f1, f1', f2 (on h(x)) and g2, G1, G2 (on h(O)), one weight array
        self.networks = RbfNetworks(
            (2, 3),
            n,
            [p[f"gamma_{name}"] for name in NETWORKS],
            [p[f"Gamma_{name}"] for name in NETWORKS],
        )
        self._gamma_f1, self._gamma_df1, self._gamma_f2 = self.networks.gammas[:3]
        self._gamma_g2, self._gamma_G1, self._gamma_G2 = self.networks.gammas[3:]
        # the parameters a step reads, as float attributes
        self._lam, self._k, self._phi = p["lam"], p["k"], p["phi"]
        self._eta1, self._eta2, self._u_max = p["eta1"], p["eta2"], p["u_max"]
        self._P_s, self._c_v, self._kappa1 = p["P_s"], p["c_v"], p["kappa1"]
        self._delay_margin = 1.0  # the factor use_delay_margin puts on the law's nominal g2
        self._dob1_rate = p["dob1_rate"] >= 0.5
        # the plant-gain ratio estimate (docs/deviations.md, "The ARC's plant-gain estimate")
        self._gain_memory = p["gain_memory"]
        self._gain_prior = p["gain_excitation"] ** 2  # the prior's weight, phi0^2
        substeps = int(p["diff_substeps"])
        # diff_known_input = 1: theta'' = x3 + f1_hat + (the d1 residual), the known part on
        # line 1 of (27)
        self.known_theta = p["diff_known_input"] >= 0.5
        self.diff_theta = LevantDifferentiator(
            (p["zeta1"], p["zeta2"], p["zeta3"], p["zeta4"]),
            substeps,
            1 if self.known_theta else None,
        )
        self.diff_x3 = LevantDifferentiator((p["xi1"], p["xi2"], p["xi3"]), substeps)
        self.dob1_order = int(p["dob1_order"])
        self.dob1 = (
            Type2DisturbanceObserver(p["kappa1"])
            if self.dob1_order == 2
            else DisturbanceObserver(p["kappa1"])
        )
        self.dob2 = (
            Type2DisturbanceObserver(p["kappa2"])
            if int(p["dob2_order"]) == 2
            else DisturbanceObserver(p["kappa2"])
        )
        # RBF-SMC (use_dob = 0) with delay compensation: the observers (37) run beside the law,
        # which never reads them, so that predict_measurements has d1 and d2 (enable_prediction)
        self.observe_for_prediction = self.use_dob
        self.reset()

    def reset(self) -> None:
        """Back to the initial state: the next ``step`` initialises from its sample."""
        self.networks.reset()
        self.diff_theta.initialised = False
        self.diff_x3.initialised = False
        self.dob1.reset()
        self.dob2.reset()
        self.t_prev: float | None = None
        self.u = 0.0  # the output held over the last interval (used by O and (37))
        # diff_known_input: the previous step's f1 output and x3 (the known input is f1_hat of
        # step k-1 with x3 on the straight line from x3_{k-1} to x3_k)
        self._f1_prev = 0.0
        self._x3_prev_sample = 0.0
        self.u_unsat = 0.0
        self._sample = (0.0, 0.0)  # the latest (theta, p_L)
        self._observed = (0.0, 0.0)  # the observers' d1_hat, d2_hat at the latest sample
        # the latest step's diagnostics but the weight norms, in STEP_DIAGNOSTICS' order
        self._diag: tuple[float, ...] = (0.0,) * len(STEP_DIAGNOSTICS)
        self._reset_gain_estimate()
        # the command the plant held over the interval that ends at the next sample, where a
        # delay compensation knows it and it differs from ``u`` (controller_fmu/delay.py); read
        # by the gain estimate once, then cleared
        self.u_interval: float | None = None

    def _reset_gain_estimate(self) -> None:
        """The gain ratio back to its prior: no interval seen yet."""
        self.rho_hat = GAIN_PRIOR
        self._gain_S = 0.0  # forgetting means of phi^2 and phi y
        self._gain_C = 0.0
        self._p_prev = 0.0  # p_L at the previous sample
        self._theta_prev = 0.0
        self._dx_prev = 0.0  # x3_{k-1} - x3_{k-2}
        self._b_prev = 0.0  # dt g2_nom u over the previous interval
        self._gain_primed = False  # an interval seen: the next one forms a second difference

    def _estimate_gain(self, x3_step: float, p_prev: float, u_prev: float, dt: float) -> float:
        """The ratio rho = g2 / g2_nominal from the interval [t_k-1, t_k] that ends at this
        sample (docs/deviations.md, "The ARC's plant-gain estimate").

        Over one interval x3_k - x3_k-1 = int (f2 + g2 u_k-1 + d2) dt of (11)-(12), with
        g2 = rho g2_nominal(p_L, u) and u_k-1 the command held over it. ``x3_step`` is that
        change less f2's motion-flow part, whose integral is known from theta:
        -(D_m/J)(4 beta_e0/V_t0) D_m (theta_k - theta_k-1) of (6), (11). The second difference
        y_k = x3_step,k - x3_step,k-1 removes the slowly varying rest of f2 + d2, so that
        y_k = rho phi_k with phi_k = b_k - b_k-1, b_k = dt g2_nominal(p_L,k-1, u_k-1) u_k-1.
        Least squares with the forgetting of ``gain_memory`` and a prior rho0 = 1 of the weight
        of a regressor of rms ``gain_excitation`` that never decays:
        rho_hat = clip((C + phi0^2) / (S + phi0^2)), S, C the forgetting means of phi^2, phi y.
        """
        # Table 2's g2, also under the delay margin: rho_hat estimates the plant, not the margin
        b = dt * self._g2_table(p_prev, u_prev) * u_prev
        if self._gain_primed:
            y = x3_step - self._dx_prev
            phi = b - self._b_prev
            a = math.exp(-dt / self._gain_memory)  # the forgetting over dt
            self._gain_S = a * self._gain_S + (1.0 - a) * phi * phi
            self._gain_C = a * self._gain_C + (1.0 - a) * phi * y
            prior = self._gain_prior
            rho = (self._gain_C + prior * GAIN_PRIOR) / (self._gain_S + prior)
            self.rho_hat = GAIN_MIN if rho < GAIN_MIN else GAIN_MAX if rho > GAIN_MAX else rho
        self._gain_primed = True
        self._dx_prev, self._b_prev = x3_step, b
        return self.rho_hat

    @staticmethod
    def diagnostic_names() -> tuple[str, ...]:
        """Names of the ``diagnostics`` entries."""
        return (*STEP_DIAGNOSTICS, *WEIGHT_NORMS)

    def g2_nominal(self, p_L: float, u: float) -> float:
        """The datasheet g2 of (12): (D_m/J)(4 beta_e0 k_t0 / V_t0) sqrt(P_s - tanh(c_v u) p_L)."""
        return self._g2_coef * math.sqrt(max(self._P_s - math.tanh(self._c_v * u) * p_L, 0.0))

    def _g2_table(self, p_L: float, u: float) -> float:
        """``g2_nominal`` without the delay margin: Table 2's coefficient."""
        return self._g2_coef_nominal * math.sqrt(
            max(self._P_s - math.tanh(self._c_v * u) * p_L, 0.0)
        )

    def step(self, t: float, theta: float, p_L: float, *, look_ahead: bool = False) -> float:
        """One sampled-data step at time t with the measured theta [rad] and p_L [Pa]; returns u.

        ``look_ahead`` (by keyword only: a fourth positional argument, as the readback loop's
        u_applied, must not turn it on): the step of ``step_ahead``, whose state is put back
        after it; it leaves out what cannot change its u: the weight laws (36), (40), (47) (their
        weights are read from the next step on), the RBF-SMC's observers (its law never reads
        them) and the diagnostics."""
        lam, k = self._lam, self._k
        dt = 0.0 if self.t_prev is None else t - self.t_prev
        self.t_prev = t
        x3 = self._x3_per_pa * p_L
        self._sample = (theta, p_L)
        # 1. differentiators (27), (28)
        omega_prev = self.diff_theta.z[1]
        # their next states estimate the unknown parts: the known parts are added back
        if self.known_theta:
            f1_prev = self._f1_prev
            known_acc_prev, known_acc = self._x3_prev_sample + f1_prev, x3 + f1_prev
            z = self.diff_theta.update(theta, dt, known_acc_prev, known_acc)
            omega_est, acc_est = z[1], z[2] + known_acc
        else:
            z = self.diff_theta.update(theta, dt)
            omega_est, acc_est = z[1], z[2]
        v = self.diff_x3.update(x3, dt)
        x3_rate = v[1]
        # over [t_k-1, t_k]: the change of x3 less the motion flow's, (D_m/J)(4 beta_e0/V_t0)
        # D_m (theta_k - theta_k-1) of (6), (11)
        x3_step = x3 - self._x3_prev_sample + self._motion_flow * (theta - self._theta_prev)
        self._theta_prev = theta
        self._x3_prev_sample = x3
        # the velocity form of (37): the interval's change of the estimate in place of its rate
        vel_form = self._dob1_rate and dt > 0.0
        acc_dob = (omega_est - omega_prev) / dt if vel_form else acc_est
        # 2. errors and surface (14), (44): e2 from the velocity estimate
        xd, vd, ad, jd = self.reference.derivatives(t)
        e1 = theta - xd
        e2 = omega_est - vd
        s = e2 + lam * e1
        # 2. shared activation vectors of the two input sets (32)
        u_prev = self.u
        # the plant-gain ratio from the interval that ends here (u_prev held over it)
        u_held = u_prev if self.u_interval is None else self.u_interval
        self.u_interval = None
        if dt > 0.0 and self._gain_memory > 0.0:
            rho_hat = self._estimate_gain(x3_step, self._p_prev, u_held, dt)
        else:
            rho_hat = self.rho_hat
        self._p_prev = p_L
        h = self.layers.activate(((theta, omega_est, x3), (theta, omega_est, x3, u_prev)))
        # 3. outputs (33), (39), (46) and observers (37)
        f1_hat, df1_hat, f2_hat, g2_net, G1_net, G2_hat = self.networks.outputs(h)
        g2_nom = self.g2_nominal(p_L, u_prev)
        # floor of Assumption 2 at the nominal g2 of p_L = 0 (g2_nom itself is 0 at p_L = P_s)
        g2_hat = max(rho_hat * g2_nom + g2_net, self._g2_min)
        G1_hat = G1_net if self.use_dob else 0.0
        if self.observe_for_prediction and (self.use_dob or not look_ahead):
            r1 = acc_dob - x3 - f1_hat
            d1_obs = self.dob1.update(r1, dt)
            d2_obs = self.dob2.update(x3_rate - f2_hat - g2_hat * u_prev - G1_hat, dt)
            self._observed = (d1_obs, d2_obs)
        if self.use_dob:
            d1_hat, d2_hat = self._observed
            d1_rate = self.dob1.rate
        else:
            d1_hat = d2_hat = d1_rate = 0.0
        # 4. sigma = s' + k s, (15)/(44)
        if self.sigma_model:
            s_dot = (x3 + f1_hat + d1_hat - ad) + lam * e2
        else:
            s_dot = (acc_est - ad) + lam * e2
        sigma = s_dot + k * s
        # 5. adaptation laws (36), (40), (47), used from the next step on
        if not look_ahead:
            # the observer's gain on f1_hat in d1_hat' (37): 1/kappa1, or l1 = 2/kappa1 (type 2)
            # (without the observers G1 is not adapted: a zero drive keeps its zero weights)
            kappa1_term = self.dob1_order / self._kappa1 if self.use_dob else 0.0
            drives = (
                self._gamma_f1 * (lam + k - kappa1_term) * sigma,
                self._gamma_df1 * sigma,
                self._gamma_f2 * sigma,
                0.5 * self._gamma_g2 * sigma * u_prev,
                0.5 * self._gamma_G1 * sigma if self.use_dob else 0.0,
                0.5 * self._gamma_G2 * sigma,
            )
            self.networks.adapt(h, drives, dt)
        # 6. control law (43), read as in docs/deviations.md
        numerator = (
            -f2_hat
            - 0.5 * G1_hat
            - 0.5 * G2_hat
            - d2_hat
            - df1_hat
            - d1_rate
            + jd
            - (lam + k) * (x3 + f1_hat + d1_hat - ad)
            - k * lam * e2
        )
        self._f1_prev = f1_hat
        u_eq = numerator / g2_hat
        phi = self._phi
        if phi > 0.0:
            switch = max(-1.0, min(1.0, sigma / phi))
        else:
            switch = 1.0 if sigma > 0.0 else -1.0 if sigma < 0.0 else 0.0
        u_sw = -(self._eta1 * switch + self._eta2 * sigma) / g2_hat
        u = u_eq + u_sw
        u_max = self._u_max
        self.u_unsat = u
        self.u = u_max if u > u_max else -u_max if u < -u_max else u
        if look_ahead:
            return self.u
        self._diag = (
            xd,
            e1,
            omega_est,
            acc_est,
            x3_rate,
            s,
            sigma,
            d1_hat,
            d2_hat,
            f1_hat,
            df1_hat,
            f2_hat,
            g2_hat,
            G1_hat,
            G2_hat,
            u_eq,
            u_sw,
            u,
        )
        return self.u

    def enable_prediction(self) -> None:
        """Make ``predict_measurements`` available from the next step on: the RBF-SMC's
        observers (37) start to run beside its law, which still does not read them."""
        self.observe_for_prediction = True

    def predict_measurements(self, h: float, u_held: float) -> tuple[float, float]:
        """theta and p_L at t + h from this step's estimates, with u_held over [t, t + h].

        Taylor to third order in the controller's own model: theta'' = x3 + f1_hat + d1_hat (11),
        x3' = f2_hat + g2_hat u + G1_hat + d2_hat, the model the d2 observer (37) closes on; d1_hat
        and d2_hat are the observers' (for the RBF-SMC, run for this alone: ``enable_prediction``;
        without them its model lacks d1 and d2, 1.5e3 rad/s2 and 1e6 rad/s3 in (61)).
        Used by the delay compensation (controller_fmu/delay.py).
        """
        if not self.observe_for_prediction:
            raise RuntimeError("predict_measurements needs enable_prediction() before the steps")
        theta, p_L = self._sample
        omega_est, f1_hat, f2_hat, g2_hat, G1_hat = _PREDICTION_FIELDS(self._diag)
        d1_hat, d2_hat = self._observed
        acc = self._x3_per_pa * p_L + f1_hat + d1_hat
        x3_rate = f2_hat + g2_hat * u_held + G1_hat + d2_hat
        theta_ahead = theta + h * omega_est + h * h / 2.0 * acc + h**3 / 6.0 * x3_rate
        return theta_ahead, p_L + h * x3_rate / self._x3_per_pa

    def use_delay_margin(self, on: bool) -> None:
        """The nominal g2 of the law and of the d2 observer times ``DELAY_GAIN_MARGIN`` c, and
        the d2 observer's kappa2 times c (on: one step of loop delay is compensated), or both as
        Table 2 gives them (off). The gain estimate's regressor keeps Table 2's g2: rho_hat
        learns g2 / g2_nominal of the plant, so that g = g2 / g2_hat stays near 1 / c instead
        of returning to 1 as rho_hat learns the margin away. The d2 observer closes on the law's
        c-times model and gives the gain back below its crossover 2.06 / kappa2; kappa2 times c
        keeps that crossover at the surface loop's slowest pole at the reduced loop gain
        (docs/deviations.md, "The ARC in Jacobi hosts", *The margin kept*)."""
        c = self.DELAY_GAIN_MARGIN if on else 1.0
        if c != self._delay_margin:
            self.dob2.retune(self.params["kappa2"] * c)
        self._delay_margin = c
        self._g2_coef = self._g2_coef_nominal * c
        self._g2_min = self._g2_min_nominal * c

    def step_ahead(self, t: float, theta: float, p_L: float) -> float:
        """The u of a step at t on the given (predicted) samples, the core's state left as it
        was: the delay compensation's look-ahead (controller_fmu/delay.py), the same doubles as a
        step of a deep copy. A step rebinds attributes of the core, its differentiators and its
        observers (saved and put back, controller_fmu/look_ahead.py) and changes in place only
        the weights, which the look-ahead step leaves alone, and work buffers (the activations,
        the networks' outputs) that every step fills before it reads them."""
        parts = (self, self.diff_theta, self.diff_x3, self.dob1, self.dob2)
        return step_restored(self.step, parts, t, theta, p_L, look_ahead=True)

    @property
    def step_values(self) -> tuple[float, ...]:
        """The latest step's diagnostics but the weight norms, in STEP_DIAGNOSTICS' order."""
        return self._diag

    @property
    def diag(self) -> dict[str, float]:
        """The latest step's diagnostics but the weight norms (theta_ref, e1, ..., u_unsat)."""
        return dict(zip(STEP_DIAGNOSTICS, self._diag, strict=True))

    def weight_norms(self) -> list[float]:
        """||W_hat|| of f1, f1', f2, g2, G1, G2 (Fig. 6), computed when asked."""
        return self.networks.weight_norms()

    def diagnostics(self) -> dict[str, float]:
        """The latest step's diagnostic values (theta_ref, e1, omega_est, sigma, d1_hat, ...)."""
        d = self.diag
        d.update(zip(WEIGHT_NORMS, self.weight_norms(), strict=True))
        return d


class RbfSmcController(ArcController):
    """Section 5.1 item 2: the ARC core without the observers (37) and G1, eta_1 = 1500."""

    _base = RBF_SMC
    DELAY_GAIN_MARGIN = 1.0  # its Jacobi figures are those of Table 2's g2 (docs/hosts.md)


def rbf_smc_controller(**overrides: float) -> ArcController:
    """The RBF-SMC configuration of the ARC core (``use_dob = 0``, eta_1 = 1500)."""
    return RbfSmcController(**overrides)
