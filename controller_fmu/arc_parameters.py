"""The ARC controller's parameter table (Section 3, Section 5.1 item 1), and the RBF-SMC
configuration of it (Section 5.1 item 2). The single source for the core's defaults, the FMU's
start values and docs/arc-model.md. Every deviation from the printed values is argued in
docs/deviations.md ("ARC").
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from controller_fmu.levant import LEVANT_LAMBDAS, levant_gains
from fmu_support.params import (
    ANGLE,
    BULK_MODULUS,
    DISPLACEMENT,
    FLOW_GAIN,
    FREQUENCY,
    INERTIA,
    RATE_1_PER_S,
    SUPPLY_PRESSURE,
    VOLUME,
    Param,
    non_negative,
    positive,
)

# Lipschitz constants of the plain differentiators (docs/deviations.md, "Differentiator gains"):
# the sampling-error scale L T^2 of the estimated derivative at T = 1 ms is 1e-4 of the amplitude
# of the disturbance (61) acting on it: theta'' (d1 = 1.5e3 rad/s2) and x3' (d2 = 1e6 rad/s3).
# (28) is always plain; the plain (27) is the plain estimator's and the RBF-SMC's.
L_THETA_PLAIN = 1.5e5  # [rad/s4], bound on |theta^(4)| for the plain (27)
L_X3 = 1e8  # [rad/s5], bound on |x3^(3)| for (28)
_XI = levant_gains(2, L_X3)

# The surface poles lambda, k and the reaching gain (docs/deviations.md, "The ARC's stability
# margins"). With exact states the sampled law (43) feeds x3 back with the per-sample gain
# (lambda + k + eta2 + eta1/phi) T, and a plant whose g2 is g times g2_hat multiplies it by g: the
# loop is stable up to about g = 2 / ((lambda + k + eta2 + eta1/phi) T) (scripts/arc_margins.py
# --only analysis). The printed lambda = 1000, k = 150 with phi = eta1/eta2 give 1.65, stable to
# g = 1.22 only. lambda and k are the measured frontier point that holds twice the plant gain and
# the noise limits with the nominal floor kept: 0.625 + 0.275 = 0.90 per sample, stable to
# g = 2.2. Larger lambda or k chatter on the plants of higher gain or in Jacobi order, smaller
# ones miss the nominal floor (slow c_f = 100, the start: e1 ~ d2_tilde / (eta2 lambda k)).
LAMBDA = 450.0
K_SURFACE = 175.0
PRINTED_LAMBDA, PRINTED_K = 1000.0, 150.0
# The boundary layer sat(sigma/phi) of the switching term: inside it the term adds eta1/phi to the
# reaching gain; at phi = eta1/eta2 that doubled eta2. phi = 10 eta1/eta2 keeps the slope a tenth
# of eta2, and outside the layer the term is the bounded eta1 of (43).
ETA1, ETA2 = 1000.0, 250.0
PHI = 10.0 * ETA1 / ETA2  # 40 rad/s2

# Type-2 observers (docs/deviations.md, "Eq. (37): type-2 observers"): the open loop of the
# critically damped observer, (2 w s + w^2)/s^2 with w = 1/kappa, crosses 1 at
# sqrt(2 + sqrt 5) w = 2.06 / kappa. That crossover is kept at the slowest pole k of the surface
# loop (15), so the observers stay slower than the loop they feed: kappa = 2.06 / k.
CROSSOVER = math.sqrt(2.0 + math.sqrt(5.0))
KAPPA_TYPE2 = CROSSOVER / K_SURFACE  # 11.8 ms
# The d1 observer in the velocity form of (37) behind the plain (27) (the plain estimator):
# the type-2 observer with the printed first-order observer's high-frequency gain,
# l1 = 2 / kappa1 = 1 / kappa_printed (kappa_printed = 5 ms); docs/deviations.md
KAPPA_PRINTED = 0.005
KAPPA1_VELOCITY = 2.0 * KAPPA_PRINTED  # 10 ms

# The default (docs/deviations.md, "Eq. (27) with its known input"): (27) takes the measured x3
# plus f1_hat as the known part of theta'', so that its acceleration state estimates the d1
# residual of (37). L then bounds the second derivative of that residual. The settling rule
# (delta1 / L)^(1/2) = kappa1 (a change of the residual of the size of d1's bound (61) followed
# within the observer's time constant) gives L = delta1 / kappa1^2 = 6e7 at kappa1 = 5 ms; the
# default is the measured frontier above it (docs/deviations.md, "The ARC under sensor noise").
# Below about 8e7 the fast trajectory's residual outruns L: (27) leaves its exact regime and its
# command carries 1.6 times the slow one's theta and p_L noise, past the 0.03 V of the noise
# criterion; from 8e7 both carry the same. 1e8 (a settling time of 3.9 ms) with DIFF_SUBSTEPS
# keeps the noise index at 0.019-0.026 V with the nominal M_e unchanged.
D1_BOUND = 1.5e3  # [rad/s2], amplitude of d1 in (61) (Assumption 3)
L_THETA_SETTLING = D1_BOUND / KAPPA_PRINTED**2  # 6e7 rad/s4, kappa1 = 5 ms as printed
L_THETA = 1e8  # [rad/s4]
_ZETA = levant_gains(3, L_THETA)
# Livne-Levant sub-steps per sample of (27) and (28): the discrete differentiator's own sampling
# error scales as L tau^2 (tau = T / substeps). At L_THETA = 1e8, 20 sub-steps bring L tau^2 to
# 0.25 rad/s2, below the 0.4 of L = 4e7 with 10, and the noise-free chattering index of slow
# c_f = 0 (0-10 s) from 0.0115 V (10 sub-steps) to 0.0054 V (0.0053 at 30); every margin
# criterion holds at 20 as at 30, where 10 and 15 fail the delay criterion on near-nominal
# plants (docs/deviations.md, "The ARC under sensor noise", *The sub-steps*).
DIFF_SUBSTEPS = 20

# The plant-gain ratio estimate (docs/deviations.md, "The ARC's plant-gain estimate"): the law
# and the d2 observer (37) use g2_hat = rho_hat g2_nominal + g2_net, rho_hat the least-squares
# ratio of the sampled x3's second difference to that of dt g2_nominal u. The prior rho0 = 1 is
# the datasheet; the bounds keep rho_hat within the plant-parameter domain's gain range.
GAIN_PRIOR = 1.0
GAIN_MIN, GAIN_MAX = 0.25, 4.0
GAIN_MEMORY = 5.0  # [s]
GAIN_EXCITATION = 5.0  # [rad/s2]

ARC_PARAMETERS: tuple[Param, ...] = (
    # sliding surfaces (14)-(15) and switching law (43)
    positive(
        "lam",
        "lambda",
        "1/s",
        LAMBDA,
        "sliding-surface gain lambda, s = e2 + lambda e1 (14)",
        **RATE_1_PER_S,
    ),
    positive(
        "k",
        "k",
        "1/s",
        K_SURFACE,
        "auxiliary-surface gain k, sigma = s' + k s (15)",
        **RATE_1_PER_S,
    ),
    non_negative("eta1", "eta_1", "rad/s3", ETA1, "switching gain eta_1 on sgn(sigma), (43)"),
    non_negative("eta2", "eta_2", "1/s", ETA2, "proportional reaching gain eta_2 on sigma, (43)"),
    non_negative(
        "phi",
        "phi",
        "rad/s2",
        PHI,
        "boundary layer of the switching term, sgn(sigma) -> sat(sigma/phi); 0 is the printed sgn",
    ),
    Param(
        "sigma_from_model",
        "-",
        "1",
        1,
        "s' in sigma = s' + k s from (17) with estimates, x3 + f1_hat + d1_hat - x1d'' + lambda e2 "
        "(1), or from the differentiator's acceleration z2 - x1d'' + lambda e2 (0)",
        lower=0,
        upper=1,
        integer=True,
    ),
    # Levant differentiators (27), (28)
    positive("zeta1", "varsigma_1", "rad^(1/4)/s", _ZETA[0], "gain of line 1 of (27), 3 L^(1/4)"),
    positive("zeta2", "varsigma_2", "rad^(1/3)/s", _ZETA[1], "gain of line 2 of (27), 2 L^(1/3)"),
    positive("zeta3", "varsigma_3", "rad^(1/2)/s", _ZETA[2], "gain of line 3 of (27), 1.5 L^(1/2)"),
    positive("zeta4", "varsigma_4", "rad/s4", _ZETA[3], "gain of line 4 of (27), 1.1 L"),
    positive("xi1", "xi_1", "(rad/s2)^(1/3)/s", _XI[0], "gain of line 1 of (28), 2 L^(1/3)"),
    positive("xi2", "xi_2", "(rad/s2)^(1/2)/s", _XI[1], "gain of line 2 of (28), 1.5 L^(1/2)"),
    positive("xi3", "xi_3", "rad/s5", _XI[2], "gain of line 3 of (28), 1.1 L"),
    Param(
        "diff_known_input",
        "-",
        "1",
        1,
        "known input of the differentiator (27) (Levant's differentiator with a known input): "
        "1 = (27) takes x3 + f1_hat as the known part of theta'', so its acceleration state "
        "estimates the d1 residual of (37); 0 = (27) as printed, on theta alone (the plain "
        "estimator)",
        lower=0,
        upper=1,
        integer=True,
    ),
    Param(
        "diff_substeps",
        "-",
        "1",
        DIFF_SUBSTEPS,
        "internal Livne-Levant sub-steps of both differentiators per sampling interval",
        lower=1,
        upper=1000,
        integer=True,
    ),
    # RBF networks (30)-(31)
    Param(
        "n_nodes",
        "-",
        "1",
        51,
        "hidden nodes of every RBF network",
        lower=1,
        upper=1000,
        integer=True,
    ),
    positive("rbf_width", "b", "1", 0.5, "Gaussian width b of (30), in normalised input units"),
    positive("rbf_span", "-", "1", 1.0, "centres fill [-span, span] of every normalised input"),
    Param(
        "dob1_rate",
        "-",
        "1",
        1,
        "x2_bar' in the d1 observer (37): 0 = the acceleration estimate z2 of (27); 1 = the "
        "derivative of the velocity estimate over the sampling interval (the velocity form of "
        "(37), exact for x2_bar linear over the interval)",
        lower=0,
        upper=1,
        integer=True,
    ),
    non_negative("gamma_f1", "gamma_f1", "-", 0.15, "learning rate of the f1 network, (36)"),
    non_negative("gamma_df1", "gamma_df1", "-", 0.2, "learning rate of the f1' network, (36)"),
    non_negative("gamma_f2", "gamma_f2", "-", 0.02, "learning rate of the f2 network, (36)"),
    non_negative("gamma_g2", "gamma_g2", "-", 0.1, "learning rate of the g2 network, (36)"),
    non_negative("gamma_G1", "gamma_G1", "-", 0.01, "learning rate of the G1 network, (40)"),
    non_negative("gamma_G2", "gamma_G2", "-", 0.1, "learning rate of the G2 network, (47)"),
    non_negative("Gamma_f1", "Gamma_f1", "1/s", 1e4, "leakage of the f1 weights, (36)"),
    non_negative("Gamma_df1", "Gamma_df1", "1/s", 1e-7, "leakage of the f1' weights, (36)"),
    non_negative("Gamma_f2", "Gamma_f2", "1/s", 1e3, "leakage of the f2 weights, (36)"),
    non_negative("Gamma_g2", "Gamma_g2", "1/s", 1e-7, "leakage of the g2 weights, (36)"),
    non_negative("Gamma_G1", "Gamma_G1", "1/s", 2e3, "leakage of the G1 weights, (40)"),
    non_negative("Gamma_G2", "Gamma_G2", "1/s", 1e-7, "leakage of the G2 weights, (47)"),
    # NN disturbance observers (37)
    positive(
        "kappa1",
        "kappa_1",
        "s",
        KAPPA_PRINTED,
        "time constant of the d1 observer (37), as printed (behind the plain (27), "
        "diff_known_input = 0, the velocity form is stable from about 7 ms: use 10 ms there)",
    ),
    positive(
        "kappa2",
        "kappa_2",
        "s",
        KAPPA_TYPE2,
        "time constant of the d2 observer (37); the type-2 default is sqrt(2 + sqrt 5) / k",
    ),
    Param(
        "dob1_order",
        "-",
        "1",
        2,
        "observer of the d1 residual of (37): 1 = the first-order lag (37) as printed; 2 = a "
        "type-2 (critically damped, rate-state) observer of the same residual, d_hat' = q + "
        "(2/kappa1)(r - d_hat), q' = (r - d_hat)/kappa1^2",
        lower=1,
        upper=2,
        integer=True,
    ),
    Param(
        "dob2_order",
        "-",
        "1",
        2,
        "observer of the d2 residual of (37): 1 = the first-order lag (37) as printed; 2 = a "
        "type-2 (critically damped, rate-state) observer of the same residual, d_hat' = q + "
        "(2/kappa2)(r - d_hat), q' = (r - d_hat)/kappa2^2",
        lower=1,
        upper=2,
        integer=True,
    ),
    Param(
        "use_dob",
        "-",
        "1",
        1,
        "1: ARC with the observers (37) and G1; 0: RBF-SMC, d1_hat = d2_hat = 0, no G1",
        lower=0,
        upper=1,
        integer=True,
    ),
    # known plant data (Section 2: D_m and J known) and the datasheet nominal of g2
    positive(
        "D_m",
        "D_m",
        "m3/rad",
        5.8e-5,
        "radian displacement, x3 = D_m p_L / J (11)",
        **DISPLACEMENT,
    ),
    positive("J", "J", "kg.m2", 0.2, "moment of inertia of the load (11)", **INERTIA),
    positive("u_max", "u_max", "V", 10.0, "servo-valve input limit; the output is clipped to it"),
    positive(
        "P_s",
        "P_s",
        "Pa",
        1e7,
        "supply pressure, for the nominal g2 and the x3 range",
        **SUPPLY_PRESSURE,
    ),
    positive(
        "beta_e_nom",
        "beta_e0",
        "Pa",
        7e8,
        "nominal bulk modulus (Table 2), nominal g2",
        **BULK_MODULUS,
    ),
    positive(
        "k_t_nom",
        "k_t0",
        "m3/(s.V.Pa0.5)",
        1e-8,
        "nominal flow gain (Table 2), nominal g2",
        **FLOW_GAIN,
    ),
    positive(
        "V_t_nom",
        "V_t0",
        "m3",
        1e-4,
        "nominal control volume (Table 2), nominal g2",
        **VOLUME,
    ),
    positive("c_v", "c_v", "1/V", 10.0, "valve-flow smoothing tanh(c_v u) of (10)-(12)"),
    Param(
        "g2_floor",
        "-",
        "1",
        0.2,
        "g2_hat is kept above this fraction of the nominal g2 at p_L = 0 (Assumption 2)",
        lower=0.0,
        upper=1.0,
        lower_open=True,
    ),
    non_negative(
        "gain_memory",
        "T_rho",
        "s",
        GAIN_MEMORY,
        "memory (forgetting time constant) of the plant-gain ratio estimate rho_hat, g2_hat = "
        "rho_hat g2_nominal + g2_net; 0 = no estimate (rho_hat = 1)",
    ),
    positive(
        "gain_excitation",
        "phi_0",
        "rad/s2",
        GAIN_EXCITATION,
        "the prior rho_hat = 1 weighs as much as a regressor of this rms over the memory",
    ),
    # reference (65)/(66)
    positive(
        "ref_amplitude",
        "A",
        "rad",
        math.pi / 8,
        "reference amplitude, (65)-(66)",
        upper=1e3,
        bounds=ANGLE["bounds"],
    ),
    positive(
        "ref_frequency",
        "w",
        "rad/s",
        math.pi / 2,
        "reference angular frequency, (65)-(66)",
        upper=FREQUENCY["upper"],
        bounds=FREQUENCY["bounds"],
    ),
)

# The Section 5.1 item-1 values as printed (with the typo fixes of docs/deviations.md only)
PRINTED_ARC: dict[str, float] = {
    "lam": PRINTED_LAMBDA,
    "k": PRINTED_K,
    "diff_known_input": 0,
    "dob1_rate": 0,
    "dob1_order": 1,
    "dob2_order": 1,
    "kappa1": 0.005,
    "kappa2": 0.005,
    "eta2": 4.1e4,
    "phi": 0.0,
    "zeta1": 100.0,
    "zeta2": 50.0,
    "zeta3": 100.0,
    "zeta4": 100.0,
    "xi1": 350.0,
    "xi2": 1.5e4,
    "xi3": 1.5e4,
    "Gamma_f1": 1e3,
}

# (27) without its known input, with its own Lipschitz constant (the plain differentiator)
PLAIN_DIFFERENTIATOR: dict[str, float] = {"diff_known_input": 0} | {
    f"zeta{i + 1}": g for i, g in enumerate(levant_gains(3, L_THETA_PLAIN))
}

# The plain estimator: the plain (27), the d1 line in the velocity form at kappa1 = 10 ms
# (scripts/arc_study.py --plain)
PLAIN_VELOCITY_FORM: dict[str, float] = PLAIN_DIFFERENTIATOR | {"kappa1": KAPPA1_VELOCITY}

# The printed surface gains lambda = 1000, k = 150 with the boundary layer phi = eta1/eta2 and
# kappa2 by the crossover rule at k = 150: the surface of the plain estimator's and the RBF-SMC's
# figures (the default's stability margins, docs/deviations.md, are for the default estimator).
PRINTED_SURFACE: dict[str, float] = {
    "lam": PRINTED_LAMBDA,
    "k": PRINTED_K,
    "phi": ETA1 / ETA2,
    "kappa2": CROSSOVER / PRINTED_K,
}

# Section 5.1 item 2: RBF-SMC = the same networks and parameters without the observers, the
# printed surface (lambda = 1000, k = 150) and eta1 = 1500 (docs/deviations.md, "RBF-SMC: the
# configuration" and after). It keeps the plain (27): the known input x3 + f1_hat is the d1
# observer's model, and the RBF-SMC has no observers (kappa1, kappa2 matter only to the observers
# its delay compensation runs beside it). Its (27) has its own Lipschitz constant: L bounds
# theta^(4) of the motion the loop tracks, the fast reference's |x1d^(4)| <= 552 rad/s4 rounded
# up, with one Livne-Levant step per sample. eta2 is half the reaching gain at which the
# compensated Jacobi loop starts to chatter; phi = 0 is the printed sgn. It keeps the datasheet
# g2 (gain_memory = 0): the plant-gain estimate is the ARC's, not the paper's.
L_THETA_RBF_SMC = 1e3  # [rad/s4]
ETA2_RBF_SMC = 2000.0  # [1/s]
RBF_SMC: dict[str, float] = (
    PRINTED_SURFACE
    | {
        "diff_known_input": 0,
        "kappa1": KAPPA1_VELOCITY,
        "use_dob": 0,
        "eta1": 1500.0,
        "eta2": ETA2_RBF_SMC,
        "phi": 0.0,
        "sigma_from_model": 0,
        "diff_substeps": 1,
        "gain_memory": 0.0,
    }
    | {f"zeta{i + 1}": g for i, g in enumerate(levant_gains(3, L_THETA_RBF_SMC))}
)


def step_scaled_gains(step: float, params: Mapping[str, float]) -> dict[str, float]:
    """The step-bound gains for a communication step ``step`` [s] (docs/studies.md, "ARC: smaller
    steps") of a controller whose 1 ms parameters are ``params``: the sampled reaching law's
    eta2 = 1/(4T) with phi scaled as 1/eta2 (the switching term's slope eta1/phi keeps its ratio
    to eta2), and the differentiator gains for L T^2 fixed at its 1 ms
    value (the same sampling-error scale; L is read back from the last gains, 1.1 L).

    kappa1, kappa2 keep their values (scaling them with T destabilises the loop at any step). At
    T = 1 ms this is the default table.
    """
    r = 1e-3 / step
    lam0 = LEVANT_LAMBDAS[0]
    zeta = levant_gains(3, params["zeta4"] / lam0 * r * r)
    xi = levant_gains(2, params["xi3"] / lam0 * r * r)
    eta2 = 1.0 / (4.0 * step)
    gains = {"eta2": eta2, "phi": params["phi"] * params["eta2"] / eta2}
    gains |= {f"zeta{i + 1}": zeta[i] for i in range(4)}
    return gains | {f"xi{i + 1}": xi[i] for i in range(3)}
