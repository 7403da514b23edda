"""The plant's parameter table: Table 1 of the paper, the valve limit, disturbances (61), initial
state, friction smoothing and integrator settings. The single source for the core's defaults, the
FMU's start values, SSV files and docs/model.md."""

from __future__ import annotations

import math

from fmu_support.params import (
    ANGLE,
    BULK_MODULUS,
    DISPLACEMENT,
    FLOW_GAIN,
    FREQUENCY,
    INERTIA,
    LEAKAGE_CONSTANT,
    LEAKAGE_LINEAR,
    LEAKAGE_QUADRATIC,
    SUPPLY_PRESSURE,
    VOLUME,
    Param,
    non_negative,
    positive,
)

PLANT_PARAMETERS: tuple[Param, ...] = (
    # Table 1 (mechanics)
    positive("J", "J", "kg.m2", 0.2, "moment of inertia of the load, eq. (1)", **INERTIA),
    positive("B", "B", "N.m.s/rad", 90.0, "viscous friction coefficient, eq. (3)"),
    positive(
        "D_m",
        "D_m",
        "m3/rad",
        5.8e-5,
        "radian displacement of the actuator, eq. (2)",
        **DISPLACEMENT,
    ),
    non_negative("tau_c0", "tau_c0", "N.m", 35.0, "Coulomb friction torque, eq. (3)"),
    non_negative("tau_s0", "tau_s0", "N.m", 40.0, "Stribeck friction torque, eq. (3)"),
    positive("omega_s", "omega_s", "rad/s", 0.01, "Stribeck velocity, eq. (3)"),
    # Table 1 (hydraulics)
    positive(
        "beta_e", "beta_e", "Pa", 7e8, "effective bulk modulus of the oil, eq. (6)", **BULK_MODULUS
    ),
    positive(
        "k_t",
        "k_t",
        "m3/(s.V.Pa0.5)",
        1.1969e-8,
        "total load flow coefficient, eq. (10)",
        **FLOW_GAIN,
    ),
    non_negative(
        "c_1",
        "C_0 (c_1)",
        "m3/(s.Pa2)",
        0.0,
        "quadratic leakage coefficient, eq. (7)",
        **LEAKAGE_QUADRATIC,
    ),
    non_negative(
        "c_2",
        "C_1 (c_2)",
        "m3/(s.Pa)",
        1e-12,
        "linear leakage coefficient, eq. (7)",
        **LEAKAGE_LINEAR,
    ),
    Param("c_3", "C_2 (c_3)", "m3/s", 0.0, "constant leakage flow, eq. (7)", **LEAKAGE_CONSTANT),
    positive("P_s", "P_s", "Pa", 1e7, "supply pressure, eq. (8)", **SUPPLY_PRESSURE),
    positive(
        "V_t", "V_t", "m3", 1.16e-4, "total control volume of the actuator, eq. (6)", **VOLUME
    ),
    # valve, friction model, disturbances (61)
    positive("u_max", "u_max", "V", 10.0, "servo-valve input saturation |u| <= u_max"),
    non_negative(
        "c_f",
        "c_f",
        "s/rad",
        0.0,
        "friction smoothing: 0 is the sgn friction of eq. (3), > 0 uses tanh(c_f omega), eq. (4)",
    ),
    Param(
        "d1_amplitude",
        "d_1",
        "rad/s2",
        1.5e3,
        "amplitude of the injected d1(t), eq. (61)",
        lower=-1e7,
        upper=1e7,
        bounds="an acceleration over 3,000 times the actuator's own D_m P_s / J = 2.9e3 rad/s2 "
        "(Table 1)",
    ),
    Param(
        "d2_amplitude",
        "d_2",
        "rad/s3",
        1e6,
        "amplitude of the injected d2(t), eq. (61)",
        lower=-1e10,
        upper=1e10,
        bounds="a rate of x3 = D_m p_L / J over 3,000 times the valve's own, (D_m / J)(4 beta_e "
        "/ V_t) k_t u_max sqrt(P_s) = 2.6e6 rad/s3 (Table 1)",
    ),
    Param(
        "d_frequency",
        "-",
        "rad/s",
        math.pi,
        "angular frequency of d1(t), d2(t), eq. (61)",
        **FREQUENCY,
    ),
    # initial state
    Param("theta0", "theta(0)", "rad", 0.0, "initial angular position", **ANGLE),
    Param(
        "omega0",
        "omega(0)",
        "rad/s",
        0.0,
        "initial angular velocity",
        lower=-1e3,
        upper=1e3,
        bounds="150 times the actuator's no-load speed k_t u_max sqrt(P_s) / D_m = 6.5 rad/s "
        "(Table 1)",
    ),
    Param("p_L0", "P_L(0)", "Pa", 0.0, "initial load pressure, |p_L0| <= P_s"),
    # measurement noise (for robustness sweeps; zero by default)
    non_negative("theta_noise", "-", "rad", 0.0, "std. dev. of Gaussian noise on the theta output"),
    non_negative("p_L_noise", "-", "Pa", 0.0, "std. dev. of Gaussian noise on the p_L output"),
    Param(
        "noise_seed",
        "-",
        "1",
        0,
        "seed of the measurement noise (same seed, same noise on every host)",
        lower=0,
        upper=2**31 - 1,
        integer=True,
    ),
    # integrator
    Param(
        "rel_tol",
        "-",
        "1",
        1e-6,
        "relative tolerance of the plant's adaptive Dormand-Prince integrator",
        lower=1e-14,
        upper=1e-2,
    ),
)
