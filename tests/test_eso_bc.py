"""The ESO-BC core (section 5.1, controller 3; eqs. (59)-(60)) alone and in closed loop."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from controller_fmu.eso_bc import ESO_BC_PARAMETERS, EsoBcController
from controller_fmu.sampled import discretise, expm
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import run_closed_loop
from ehss.studies.metrics import tracking_metrics
from plant_fmu.model import EhssPlant


def closed_loop(scenario: str, c_f: float, **overrides: float) -> dict[str, float]:
    controller = EsoBcController(**SCENARIOS[scenario], **overrides)
    run = run_closed_loop(EhssPlant(c_f=c_f), controller, 10.0)
    for name in ("theta", "u", "omega_est", "d1_hat", "d2_hat"):
        assert np.all(np.isfinite(run[name])), name
    return tracking_metrics(run["e1"], run["u"])


@pytest.mark.parametrize("scenario", ["slow", "fast"])
@pytest.mark.parametrize("c_f", [0.0, 100.0])
def test_closed_loop_is_bounded_accurate_and_smooth(scenario: str, c_f: float) -> None:
    m = closed_loop(scenario, c_f)
    assert m["max_abs_u"] <= 10.0
    assert m["chattering_v"] <= 0.02
    assert m["max_deg"] <= 0.1


def test_slow_max_error_on_true_friction_is_within_twice_the_paper() -> None:
    """The target: M_e <= 0.063 deg (the paper's 0.0315 twice) on the c_f = 0 plant."""
    assert closed_loop("slow", 0.0)["max_deg"] <= 0.063


class NominalPlant:
    """The controller's own nominal model (11)-(12) with constant d1, d2: every state known.

    Integrated by RK4 with 20 sub-steps per sample, u held.
    """

    def __init__(self, model: EsoBcController, d1: float, d2: float) -> None:
        self.m, self.d1, self.d2 = model, d1, d2
        self.x = (0.0, 0.0, 0.0)

    def rhs(self, x: tuple[float, float, float], u: float) -> tuple[float, float, float]:
        m, (_, x2, x3) = self.m, x
        sign_u = 1.0 if u > 0.0 else -1.0 if u < 0.0 else 0.0
        return (
            x2,
            x3 + m.f10(x2) + self.d1,
            m.f20(x2, x3) + m.g20(x3, sign_u) * u + self.d2,
        )

    def step(self, h: float, u: float, n: int = 20) -> None:
        dt = h / n
        x = self.x
        for _ in range(n):
            k1 = self.rhs(x, u)
            k2 = self.rhs(tuple(a + 0.5 * dt * b for a, b in zip(x, k1, strict=True)), u)
            k3 = self.rhs(tuple(a + 0.5 * dt * b for a, b in zip(x, k2, strict=True)), u)
            k4 = self.rhs(tuple(a + dt * b for a, b in zip(x, k3, strict=True)), u)
            x = tuple(
                a + dt / 6.0 * (b + 2.0 * c + 2.0 * d + e)
                for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)
            )
        self.x = x


def test_estimates_converge_to_known_states_and_constant_disturbances() -> None:
    """On the nominal model with d1 = 300 rad/s2, d2 = 2e5 rad/s3 the ESOs (60) recover x2,
    d1, d2 while the loop tracks the slow reference."""
    ctrl = EsoBcController(**SCENARIOS["slow"])
    plant = NominalPlant(ctrl, d1=300.0, d2=2e5)
    per_pa = ctrl.params["D_m"] / ctrl.params["J"]
    h = 1e-3
    errors = []
    for k in range(1500):
        x1, x2, x3 = plant.x
        u = ctrl.step(k * h, x1, x3 / per_pa)
        if k >= 1000:
            errors.append((ctrl.x2_hat - x2, ctrl.d1_hat - 300.0, ctrl.d2_hat - 2e5))
        plant.step(h, u)
    e2, ed1, ed2 = (max(abs(e[i]) for e in errors) for i in range(3))
    assert e2 < 2e-3  # rad/s, beside |x2| up to 0.4 rad/s
    assert ed1 < 3.0  # rad/s2, 1 % of d1
    assert ed2 < 2e3  # rad/s3, 1 % of d2
    assert abs(ctrl.e1) < 1e-3


def test_matrix_exponential_matches_scipy() -> None:
    linalg = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(1)
    for _ in range(5):
        m = rng.normal(size=(6, 6)) * 3.0
        assert np.allclose(expm(m), linalg.expm(m), rtol=1e-12, atol=1e-12)


def test_discretisation_is_exact_for_a_ramp_input() -> None:
    """x' = -a x + b v with v a ramp: the closed form against discretise's G0, G1."""
    a, b, h = 800.0, 3.0, 1e-3
    phi, g0, g1, gz = discretise(
        np.array([[-a]]),
        np.array([[b]]),
        np.array([[1.0]]),
        h,
        np.array([1.0]),
        np.array([1.0]),
        np.array([1.0]),
    )
    e = math.exp(-a * h)
    ramp = b / a * (1.0 - (1.0 - e) / (a * h))  # response to v = t / h from x = 0
    assert phi[0, 0] == pytest.approx(e, rel=1e-13)
    assert g1[0, 0] == pytest.approx(ramp, rel=1e-12)
    assert g0[0, 0] + g1[0, 0] == pytest.approx(b / a * (1.0 - e), rel=1e-12)
    assert gz[0, 0] == pytest.approx((1.0 - e) / a, rel=1e-12)


def test_sub_steps_converge() -> None:
    """The held nonlinear terms: 16 sub-steps per sample agree with 64 once the start-up
    transient of the observers (x2h = d1h = d2h = 0 at t = 0) has passed."""
    runs = {}
    for n_sub in (16, 64):
        ctrl = EsoBcController(**SCENARIOS["slow"], n_sub=n_sub)
        runs[n_sub] = run_closed_loop(EhssPlant(c_f=100.0), ctrl, 2.0)["e1"] * 180.0 / math.pi
    assert np.max(np.abs(runs[16][500:] - runs[64][500:])) < 1e-4  # deg, after 0.5 s
    m16, m64 = np.max(np.abs(runs[16])), np.max(np.abs(runs[64]))
    assert abs(m16 - m64) < 0.05 * m64


def test_elapsed_time_sets_the_discretisation() -> None:
    ctrl = EsoBcController()
    for k in range(3):
        ctrl.step(k * 1e-3, 0.0, 0.0)
    assert ctrl._coef_dt_ns == 1_000_000
    ctrl.step(0.0025, 0.0, 0.0)
    assert ctrl._coef_dt_ns == 500_000
    with pytest.raises(ValueError, match="time went back"):
        ctrl.step(0.001, 0.0, 0.0)


def test_state_is_captured_by_deepcopy() -> None:
    a = EsoBcController(**SCENARIOS["fast"])
    plant = EhssPlant()
    for k in range(300):
        plant.step(k * 1e-3, 1e-3, a.step(k * 1e-3, plant.theta, plant.p_L))
    b = copy.deepcopy(a)
    for k in range(300, 500):
        t, th, p = k * 1e-3, plant.theta + 1e-4 * k, plant.p_L
        assert a.step(t, th, p) == b.step(t, th, p)
    assert a.diagnostics() == b.diagnostics()


def test_diagnostics_name_the_estimates() -> None:
    ctrl = EsoBcController()
    ctrl.step(0.0, 0.01, 0.0)
    d = ctrl.diagnostics()
    assert set(d) == {"theta_ref", "e1", "omega_est", "d1_hat", "d2_hat"}
    assert d["e1"] == pytest.approx(0.01 - d["theta_ref"])


@pytest.mark.parametrize(
    ("overrides", "name"),
    [
        ({"k4": 1.0}, "k4"),
        ({"omega1": 0.0}, "omega1"),
        ({"V_t0": -1e-4}, "V_t0"),
        ({"n_sub": 2.5}, "n_sub"),
        ({"n_sub": 0}, "n_sub"),
        ({"alpha_dot": 2}, "alpha_dot"),
        ({"c_f": math.nan}, "c_f"),
    ],
)
def test_bad_parameters_are_rejected_by_name(overrides: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        EsoBcController(**overrides)


def test_parameter_table_has_table_2_and_the_interface() -> None:
    table = {p.name: p for p in ESO_BC_PARAMETERS}
    for name, value in {
        "B0": 80.0,
        "beta_e0": 7e8,
        "k_t0": 1e-8,
        "V_t0": 1e-4,
        "C10": 1e-12,
    }.items():
        assert table[name].default == value
    assert table["C00"].default == table["C20"].default == 0.0
    assert {"D_m", "J", "u_max", "ref_amplitude", "ref_frequency"} <= set(table)
    assert all(p.unit and p.description for p in ESO_BC_PARAMETERS)
