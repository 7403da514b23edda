"""The ARC's plant-gain ratio estimate rho_hat (docs/deviations.md, "The ARC's plant-gain
estimate"): the regression itself on exact data, and the closed loop on short horizons."""

from __future__ import annotations

import copy
import math
import random
import sys
from pathlib import Path

from controller_fmu.arc import ArcController
from controller_fmu.arc_parameters import GAIN_MAX
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import Compensated, run_closed_loop
from ehss.studies.metrics import tracking_metrics
from plant_fmu.model import EhssPlant

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import arc_adaptation  # noqa: E402
from arc_margins import plant_variant  # noqa: E402

DT = 1e-3


def feed(core: ArcController, rho: float, commands: list[float], drift: float) -> list[float]:
    """rho_hat after each interval of x3 data made exactly by x3' = drift + rho g2_nominal u."""
    x3, p_L, out = 0.0, 2e6, []
    for u in commands:
        x3_step = DT * (drift + rho * core.g2_nominal(p_L, u) * u)
        out.append(core._estimate_gain(x3_step, p_L, u, DT))
        x3 += x3_step
    return out


def test_the_regression_recovers_the_ratio_of_exact_data_with_a_constant_drift() -> None:
    rng = random.Random(1)
    core = ArcController()
    commands = [0.2 * rng.uniform(-1.0, 1.0) for _ in range(5000)]
    rho = feed(core, 2.0, commands, drift=3e5)
    # the prior (1) keeps a share phi0^2 / (S + phi0^2) of the weight: a few per cent here
    assert 1.9 < rho[-1] < 2.0
    assert rho[-1] > rho[100] > 1.0  # it moves towards the data as they accumulate


def test_without_excitation_rho_hat_stays_at_its_prior_and_within_its_bounds() -> None:
    core = ArcController()
    assert feed(core, 2.0, [1.5] * 2000, drift=-2e5) == [1.0] * 2000  # a held command: phi = 0
    rng = random.Random(2)
    rho = feed(ArcController(), 50.0, [rng.uniform(-1.0, 1.0) for _ in range(3000)], drift=0.0)
    assert max(rho) == GAIN_MAX


def run_rho(plant: EhssPlant, core: ArcController, stop: float, order: str = "gs"):
    """The record and rho_hat after every step (the core's own, with the compensation around it
    in Jacobi order)."""
    rho: list[float] = []
    inner = Compensated(core, "arx") if order == "jacobi" else core

    class Probe:
        def step(self, t: float, theta: float, p_L: float) -> float:
            u = inner.step(t, theta, p_L)
            rho.append(core.rho_hat)
            return u

        def diagnostics(self) -> dict[str, float]:
            return inner.diagnostics()

    return run_closed_loop(plant, Probe(), stop, order=order), rho


def test_rho_hat_moves_towards_the_true_ratio_on_twice_the_valve_gain() -> None:
    plant = EhssPlant(c_f=0.0, k_t=2.0 * EhssPlant().params["k_t"])
    record, rho = run_rho(plant, ArcController(**SCENARIOS["slow"]), 0.5)
    u_held = [0.0, *record["u"][:-1]]
    core = ArcController()
    g = [
        float(arc_adaptation.true_g2(plant, p, u)) / core.g2_nominal(p, u)
        for p, u in zip(record["p_L"][100:], u_held[100:], strict=True)
    ]
    g_median = sorted(g)[len(g) // 2]  # about 2.06
    # within 0.5 s 40 % of the gap 1 -> g closed (the prior keeps its weight; g/rho_hat is
    # then 1.4, inside the sampled loop's 2.23), and never past g
    assert (rho[-1] - 1.0) > 0.4 * (g_median - 1.0)
    assert max(rho) < g_median


def test_rho_hat_stays_near_its_prior_on_the_nominal_plant() -> None:
    _, rho = run_rho(EhssPlant(c_f=0.0), ArcController(**SCENARIOS["slow"]), 1.0)
    assert min(rho) > 0.9 and max(rho) < 1.2  # the Table 1 plant's g is 1.03


def test_the_jacobi_compensation_gives_the_estimate_the_command_really_held() -> None:
    plant = EhssPlant(c_f=0.0, **plant_variant("both", 1.5))  # g about 1.55
    _, rho = run_rho(plant, ArcController(**SCENARIOS["slow"]), 0.5, order="jacobi")
    # the plant's gain over Table 2's (the estimate's regressor keeps Table 2's g2 under the
    # delay margin); on its own (delayed) command it stayed below 1
    assert rho[-1] > 1.25


def test_the_high_gain_cell_that_chatters_on_the_datasheet_g2_does_not_with_the_estimate() -> None:
    def chattering(**gains: float) -> float:
        plant = EhssPlant(c_f=0.0, **plant_variant("k_t", 2.5))
        record = run_closed_loop(plant, ArcController(**(SCENARIOS["fast"] | gains)), 1.0)
        return tracking_metrics(record["theta_true"] - record["theta_ref"], record["u"])[
            "chattering_v"
        ]

    assert chattering(gain_memory=0.0) > 0.03  # g about 2.6, past the sampled loop's 2.23
    assert chattering() < 0.02


def test_the_estimate_is_part_of_the_core_state() -> None:
    core = ArcController(**SCENARIOS["slow"])
    plant = EhssPlant(c_f=0.0, k_t=2.0 * EhssPlant().params["k_t"])
    run_closed_loop(plant, core, 0.2)
    assert core.rho_hat > 1.1
    assert copy.deepcopy(core).rho_hat == core.rho_hat
    core.reset()
    assert core.rho_hat == 1.0 and core._gain_S == 0.0
    assert math.isfinite(core.step(0.0, 0.0, 0.0))
