"""The plant's stiffness estimate: parameter sets the explicit integrator cannot afford.

The plant integrates with an explicit Dormand-Prince 5(4) pair (plant_fmu/integrator.py), whose
step is bounded by its stability region (about |lambda h| < 3.3 on the negative real axis)
whatever the tolerance: a rate lambda [1/s] in the right-hand side costs on the order of
lambda / 7 trial steps per simulated second (measured: J = 1e-5 kg.m2, B / J = 9e6 1/s, takes
1,320 trial steps per 1 ms step on average). The rates of eqs. (1)-(10), each from the Jacobian
of the right-hand side at rest (omega = 0, p_L = 0):

    viscous friction       B / J                                           eq. (3)
    smoothed friction      c_f (tau_c0 + tau_s0) / J, the slope of eq. (4) at omega = 0
    hydraulic resonance    sqrt(4 beta_e D_m^2 / (V_t J))                  eqs. (1), (6)
    pressure (flow slope)  (4 beta_e / V_t)(c_2 + 2 c_1 P_s + k_t u_max / (2 sqrt(P_s)))
                                                                          eqs. (6)-(10)

A parameter set whose largest rate exceeds MAX_RATE is refused at initialization: at that rate a
1 ms communication step takes about 1,500 trial steps (a fifth of a second of computing), and
ten times the rate reaches the integrator's work limit per call (plant_fmu/integrator.py).
Table 1's values give 637 1/s (the hydraulic resonance); the reproduction's c_f = 100 s/rad
gives 3.8e4 1/s.
The Stribeck slope tau_s0 / (omega_s J) is left out: it acts only within omega_s of rest, where
the integrator locates the friction switches, and costs nothing measurable (omega_s = 1e-5 rad/s:
1.4 trial steps per 1 ms step, as at Table 1's value).
"""

from __future__ import annotations

import math

MAX_RATE = 1e7  # [1/s]


def rates(p: dict[str, float]) -> dict[str, float]:
    """The stiffness rates [1/s] of the module docstring, by name, for the parameters ``p``."""
    hyd = 4.0 * p["beta_e"] / p["V_t"]
    flow_slope = (
        p["c_2"] + 2.0 * p["c_1"] * p["P_s"] + p["k_t"] * p["u_max"] / (2.0 * math.sqrt(p["P_s"]))
    )
    return {
        "viscous friction B / J": p["B"] / p["J"],
        "smoothed friction c_f (tau_c0 + tau_s0) / J": p["c_f"]
        * (p["tau_c0"] + p["tau_s0"])
        / p["J"],
        "hydraulic resonance sqrt(4 beta_e D_m^2 / (V_t J))": math.sqrt(
            hyd * p["D_m"] ** 2 / p["J"]
        ),
        "pressure rate (4 beta_e / V_t)(c_2 + 2 c_1 P_s + k_t u_max / (2 sqrt(P_s)))": hyd
        * flow_slope,
    }


def too_stiff(p: dict[str, float]) -> str | None:
    """A sentence naming the rate that makes ``p`` too stiff to integrate, or None."""
    name, rate = max(rates(p).items(), key=lambda item: item[1])
    if not rate <= MAX_RATE:
        return (
            f"the plant is too stiff to integrate: its {name} = {rate:.3g} 1/s exceeds "
            f"{MAX_RATE:g} 1/s, the fastest rate its explicit integrator resolves at an "
            "affordable cost (plant_fmu/stiffness.py)"
        )
    return None
