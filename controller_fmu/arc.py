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

import copy
import math

from controller_fmu.arc_parameters import ARC_PARAMETERS, RBF_SMC
from controller_fmu.dob import DisturbanceObserver, Type2DisturbanceObserver
from controller_fmu.levant import LevantDifferentiator
from controller_fmu.rbf import RbfLayer, RbfNetwork, halton_centres
from controller_fmu.trajectories import Reference
from fmu_support.params import resolve


class ArcController:
    """The ARC core (Section 3); ``use_dob = 0`` is the RBF-SMC of Section 5.1 item 2."""

    _base: dict[str, float] = {}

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
        self._g2_min = p["g2_floor"] * self._g2_coef * math.sqrt(p["P_s"])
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
        self.net_f1 = RbfNetwork(n, p["gamma_f1"], p["Gamma_f1"])
        self.net_df1 = RbfNetwork(n, p["gamma_df1"], p["Gamma_df1"])
        self.net_f2 = RbfNetwork(n, p["gamma_f2"], p["Gamma_f2"])
        self.net_g2 = RbfNetwork(n, p["gamma_g2"], p["Gamma_g2"])
        self.net_G1 = RbfNetwork(n, p["gamma_G1"], p["Gamma_G1"])
        self.net_G2 = RbfNetwork(n, p["gamma_G2"], p["Gamma_G2"])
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
        for net in self.networks():
            net.reset()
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
        self.diag: dict[str, float] = dict.fromkeys(self.diagnostic_names(), 0.0)

    def networks(self) -> tuple[RbfNetwork, ...]:
        """The six networks f1, f1', f2, g2, G1, G2."""
        return (self.net_f1, self.net_df1, self.net_f2, self.net_g2, self.net_G1, self.net_G2)

    @staticmethod
    def diagnostic_names() -> tuple[str, ...]:
        """Names of the ``diagnostics`` entries."""
        return (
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
            "W_f1_norm",
            "W_df1_norm",
            "W_f2_norm",
            "W_g2_norm",
            "W_G1_norm",
            "W_G2_norm",
        )

    def g2_nominal(self, p_L: float, u: float) -> float:
        """The datasheet g2 of (12): (D_m/J)(4 beta_e0 k_t0 / V_t0) sqrt(P_s - tanh(c_v u) p_L)."""
        p = self.params
        return self._g2_coef * math.sqrt(max(p["P_s"] - math.tanh(p["c_v"] * u) * p_L, 0.0))

    def step(self, t: float, theta: float, p_L: float) -> float:
        """One sampled-data step at time t with the measured theta [rad] and p_L [Pa]; returns u."""
        p = self.params
        lam, k = p["lam"], p["k"]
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
        self._x3_prev_sample = x3
        # the velocity form of (37): the interval's change of the estimate in place of its rate
        vel_form = p["dob1_rate"] >= 0.5 and dt > 0.0
        acc_dob = (omega_est - omega_prev) / dt if vel_form else acc_est
        # 2. errors and surface (14), (44): e2 from the velocity estimate
        xd, vd, ad, jd = self.reference.derivatives(t)
        e1 = theta - xd
        e2 = omega_est - vd
        s = e2 + lam * e1
        # 2. shared activation vectors of the two input sets (32)
        u_prev = self.u
        hx = self.layer_x.activate((theta, omega_est, x3))
        ho = self.layer_o.activate((theta, omega_est, x3, u_prev))
        # 3. outputs (33), (39), (46) and observers (37)
        nf1 = self.net_f1
        f1_hat = nf1.output(hx)
        df1_hat = self.net_df1.output(hx)
        f2_hat = self.net_f2.output(hx)
        g2_nom = self.g2_nominal(p_L, u_prev)
        # floor of Assumption 2 at the nominal g2 of p_L = 0 (g2_nom itself is 0 at p_L = P_s)
        g2_net = self.net_g2.output(ho)
        g2_hat = max(g2_nom + g2_net, self._g2_min)
        G1_hat = self.net_G1.output(ho) if self.use_dob else 0.0
        G2_hat = self.net_G2.output(ho)
        if self.observe_for_prediction:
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
        # the observer's gain on f1_hat in d1_hat' (37): 1/kappa1, or l1 = 2/kappa1 (type 2)
        kappa1_term = self.dob1_order / p["kappa1"] if self.use_dob else 0.0
        nf1.adapt(hx, nf1.gamma * (lam + k - kappa1_term) * sigma, dt)
        self.net_df1.adapt(hx, self.net_df1.gamma * sigma, dt)
        self.net_f2.adapt(hx, self.net_f2.gamma * sigma, dt)
        self.net_g2.adapt(ho, 0.5 * self.net_g2.gamma * sigma * u_prev, dt)
        if self.use_dob:
            self.net_G1.adapt(ho, 0.5 * self.net_G1.gamma * sigma, dt)
        self.net_G2.adapt(ho, 0.5 * self.net_G2.gamma * sigma, dt)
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
        phi = p["phi"]
        if phi > 0.0:
            switch = max(-1.0, min(1.0, sigma / phi))
        else:
            switch = 1.0 if sigma > 0.0 else -1.0 if sigma < 0.0 else 0.0
        u_sw = -(p["eta1"] * switch + p["eta2"] * sigma) / g2_hat
        u = u_eq + u_sw
        u_max = p["u_max"]
        self.u_unsat = u
        self.u = u_max if u > u_max else -u_max if u < -u_max else u
        d = self.diag
        d["theta_ref"] = xd
        d["e1"] = e1
        d["omega_est"] = omega_est
        d["acc_est"] = acc_est
        d["x3_rate_est"] = x3_rate
        d["s"] = s
        d["sigma"] = sigma
        d["d1_hat"] = d1_hat
        d["d2_hat"] = d2_hat
        d["f1_hat"] = f1_hat
        d["df1_hat"] = df1_hat
        d["f2_hat"] = f2_hat
        d["g2_hat"] = g2_hat
        d["G1_hat"] = G1_hat
        d["G2_hat"] = G2_hat
        d["u_eq"] = u_eq
        d["u_sw"] = u_sw
        d["u_unsat"] = u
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
        d = self.diag
        d1_hat, d2_hat = self._observed
        acc = self._x3_per_pa * p_L + d["f1_hat"] + d1_hat
        x3_rate = d["f2_hat"] + d["g2_hat"] * u_held + d["G1_hat"] + d2_hat
        theta_ahead = theta + h * d["omega_est"] + h * h / 2.0 * acc + h**3 / 6.0 * x3_rate
        return theta_ahead, p_L + h * x3_rate / self._x3_per_pa

    def copy_for_prediction(self) -> ArcController:
        """A deep copy that shares what a step never changes or overwrites before reading: the
        parameters, the reference and the RBF layers (centres, widths; their activation buffers
        are refilled at the start of every step). For the delay compensation's look-ahead step
        (controller_fmu/delay.py): 40 % cheaper than ``copy.deepcopy``, the same arithmetic."""
        shared = (self.params, self.reference, self.layer_x, self.layer_o)
        return copy.deepcopy(self, {id(obj): obj for obj in shared})

    def diagnostics(self) -> dict[str, float]:
        """The latest step's diagnostic values (theta_ref, e1, omega_est, sigma, d1_hat, ...)."""
        d = self.diag
        for name, net in zip(
            ("W_f1_norm", "W_df1_norm", "W_f2_norm", "W_g2_norm", "W_G1_norm", "W_G2_norm"),
            self.networks(),
            strict=True,
        ):
            d[name] = net.weight_norm()
        return dict(d)


class RbfSmcController(ArcController):
    """Section 5.1 item 2: the ARC core without the observers (37) and G1, eta_1 = 1500."""

    _base = RBF_SMC


def rbf_smc_controller(**overrides: float) -> ArcController:
    """The RBF-SMC configuration of the ARC core (``use_dob = 0``, eta_1 = 1500)."""
    return RbfSmcController(**overrides)
