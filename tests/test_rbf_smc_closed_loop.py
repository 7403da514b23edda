"""The RBF-SMC (Section 5.1 item 2) in closed loop with the plant core at 1 kHz (no FMI).

The RBF-SMC's targets: M_e <= 0.8 deg (slow) and 0.9 deg (fast), chattering index <= 0.02 V on
both plants in Gauss-Seidel order; in Jacobi order with the delay compensation, M_e within 1.5x
of Gauss-Seidel's and the same chattering limit. Measured over 0-20 s
(`.venv/bin/python scripts/delay_study.py rbf_smc gs none arx model --metrics --stop 20`):
M_e 0.635 deg (slow) and 0.668 deg (fast) on both plants, chattering at most 0.0023 V; the
worst error of a period comes within its first 4 s, the horizon here (0.635 / 0.663 deg).
"""

from __future__ import annotations

import pytest

from controller_fmu.arc import RbfSmcController
from controller_fmu.delay import OneStepAhead
from controller_fmu.levant import levant_gains
from controller_fmu.trajectories import SCENARIOS
from ehss.components.monolithic import Compensated, run_closed_loop
from ehss.studies.metrics import tracking_metrics
from plant_fmu.model import EhssPlant

H = 1e-3
STOP = 4.0  # one period of the slow reference, four of the fast one
TARGET_DEG = {"slow": 0.8, "fast": 0.9}
CHATTERING_LIMIT_V = 0.02
CASES = [("slow", 0.0), ("slow", 100.0), ("fast", 0.0), ("fast", 100.0)]


def metrics(
    scenario: str,
    c_f: float,
    order: str = "gs",
    delay_compensation: int = 0,
    stop: float = STOP,
    **overrides: float,
) -> dict[str, float]:
    core = RbfSmcController(**(SCENARIOS[scenario] | overrides))
    controller = (
        Compensated(core, OneStepAhead.PREDICTORS[delay_compensation - 1], H)
        if delay_compensation
        else core
    )
    record = run_closed_loop(EhssPlant(c_f=c_f), controller, stop, H, order=order)
    return tracking_metrics(record["e1"], record["u"])


@pytest.fixture(scope="module")
def gauss_seidel() -> dict[tuple[str, float], dict[str, float]]:
    return {case: metrics(*case) for case in CASES}


@pytest.mark.parametrize("case", CASES)
def test_the_rbf_smc_meets_its_targets_at_1_khz(gauss_seidel, case) -> None:
    m = gauss_seidel[case]
    assert m["max_deg"] <= TARGET_DEG[case[0]]
    assert m["chattering_v"] <= CHATTERING_LIMIT_V
    assert m["max_abs_u"] < 10.0  # below the valve limit


@pytest.mark.parametrize("delay_compensation", [1, 2])
@pytest.mark.parametrize("case", [("slow", 0.0), ("fast", 100.0)])
def test_the_compensated_jacobi_loop_keeps_the_gauss_seidel_figures(
    gauss_seidel, case, delay_compensation
) -> None:
    """Measured over 0-20 s: within 0.1 % of Gauss-Seidel's M_e with either predictor; the
    chattering is 2.3-2.9x Gauss-Seidel's with 1 (the learned model), 0.94-1.06x with 2 (its own
    model), all below 0.006 V. Uncompensated the loop chatters at 0.7-1.4 V (the next test)."""
    m = metrics(*case, order="jacobi", delay_compensation=delay_compensation)
    assert m["max_deg"] <= 1.5 * gauss_seidel[case]["max_deg"]
    assert m["chattering_v"] <= CHATTERING_LIMIT_V


def test_the_uncompensated_jacobi_loop_chatters() -> None:
    """One step of delay in the pressure feedback (lambda + k) x3 of (43): (lambda + k) T = 1.15
    puts the delayed loop's poles outside the unit circle, whatever eta2."""
    assert metrics("slow", 0.0, order="jacobi", stop=1.0)["chattering_v"] > 0.2


def test_the_differentiator_bound_is_what_keeps_the_input_smooth() -> None:
    """The same eta2 with (27) at the plain ARC's L = 1.5e5 rad/s4 and 10 sub-steps: the
    sampling-error scale L T^2 goes into u through eta2 / g2 (0.15-0.17 V over 0-5 s)."""
    zeta = {f"zeta{i + 1}": g for i, g in enumerate(levant_gains(3, 1.5e5))}
    m = metrics("slow", 0.0, stop=2.0, diff_substeps=10, **zeta)
    assert m["chattering_v"] > 5.0 * CHATTERING_LIMIT_V
