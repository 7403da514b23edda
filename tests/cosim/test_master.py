"""The master against a loop whose answer is known in closed form (tests/tiny_fmus)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ehss.cosim.master import SimulationError, simulate, simulate_ssp
from ehss.cosim.ssp import open_ssp
from ehss.cosim.ssp_write import pack_ssp
from fmu_support.timegrid import snapped_interval
from tests.cosim.conftest import NOMINAL_CTRL, NOMINAL_PLANT, H, recurrence, tiny_system

N = 200  # 0.2 s


@pytest.mark.parametrize("order", ["gs", "jacobi"])
def test_each_order_matches_its_exact_discrete_recurrence(tiny_ssp: Path, order: str) -> None:
    result = simulate_ssp(tiny_ssp, order=order, quiet=True)
    y, u = recurrence(N, order)
    assert result.complete and len(result.time) == N
    np.testing.assert_allclose(result["plant.y"], y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result["ctrl.u"], u, rtol=0, atol=1e-12)
    assert np.array_equal(result.time, np.arange(N) * H)  # t_k = k h


def test_jacobi_differs_from_gauss_seidel_by_one_step_of_delay(tiny_ssp: Path) -> None:
    gs = simulate_ssp(tiny_ssp, order="gs", quiet=True)
    jacobi = simulate_ssp(tiny_ssp, order="jacobi", quiet=True)
    assert gs["plant.y"][1] > 0.0 and jacobi["plant.y"][1] == 0.0  # u[-1] = 0 held first
    assert not np.allclose(gs["plant.y"], jacobi["plant.y"])


def test_default_records_every_output_and_a_chosen_set_only_that(tiny_ssp: Path) -> None:
    full = simulate_ssp(tiny_ssp, quiet=True, stop=0.01)
    assert full.names == ("ctrl.u", "ctrl.e1", "plant.y")
    chosen = simulate_ssp(tiny_ssp, quiet=True, stop=0.01, record=["plant.y", "plant.tau"])
    assert chosen.names == ("plant.y", "plant.tau")
    assert np.all(chosen["plant.tau"] == 0.05)
    assert np.array_equal(chosen["plant.y"], full["plant.y"])


def test_the_parameter_set_changes_the_result_as_predicted(
    tmp_path: Path, tiny_fmus: dict[str, Path]
) -> None:
    system = tiny_system(
        {"nominal": NOMINAL_PLANT, "slow": {"k": 5.0, "tau": 0.2}},
        {"nominal": NOMINAL_CTRL, "slow": {"gain": 1.5, "r": 0.5}},
    )
    ssp = pack_ssp(system, tiny_fmus, tmp_path / "two_sets.ssp")
    for name, kwargs in (("nominal", {}), ("slow", {"tau": 0.2, "gain": 1.5, "r": 0.5})):
        result = simulate_ssp(ssp, parameter_set=name, quiet=True)
        y, _ = recurrence(N, "gs", **kwargs)
        np.testing.assert_allclose(result["plant.y"], y, rtol=0, atol=1e-12)
        assert result.settings["parameter_set"] == name


def test_overrides_apply_after_the_set_with_the_variables_type(tiny_ssp: Path) -> None:
    # multiplier is an FMI Integer (fmi2SetInteger): 2 x gain 3 = gain 6
    result = simulate_ssp(
        tiny_ssp, quiet=True, overrides={"ctrl": {"multiplier": 2}, "plant": {"k": 2.0}}
    )
    y, u = recurrence(N, "gs", gain=6.0, k=2.0)
    np.testing.assert_allclose(result["plant.y"], y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result["ctrl.u"], u, rtol=0, atol=1e-12)


def test_several_parameter_sets_need_a_choice(tmp_path: Path, tiny_fmus: dict[str, Path]) -> None:
    system = tiny_system({"a": NOMINAL_PLANT, "b": NOMINAL_PLANT})
    ssp = pack_ssp(system, tiny_fmus, tmp_path / "ab.ssp")
    with pytest.raises(SimulationError, match="parameter sets a, b: choose one"):
        simulate_ssp(ssp, quiet=True)
    with pytest.raises(SimulationError, match="no parameter set 'c' \\(it has: a, b\\)"):
        simulate_ssp(ssp, parameter_set="c", quiet=True)


def test_step_and_stop_default_to_the_ssd_and_step_else_to_1_ms(
    tmp_path: Path, tiny_fmus: dict[str, Path]
) -> None:
    ssp = pack_ssp(tiny_system(stop=0.05, step=5e-3), tiny_fmus, tmp_path / "coarse.ssp")
    result = simulate_ssp(ssp, quiet=True)
    assert result.settings["step"] == 5e-3 and len(result.time) == 10
    ssp = pack_ssp(tiny_system(stop=0.05, step=None), tiny_fmus, tmp_path / "nostep.ssp")
    result = simulate_ssp(ssp, quiet=True)
    assert result.settings["step"] == 1e-3 and len(result.time) == 50


def test_an_fmu_error_mid_run_names_the_instance_the_time_and_the_logged_message(
    tiny_ssp: Path,
) -> None:
    with pytest.raises(SimulationError) as info:
        simulate_ssp(tiny_ssp, quiet=True, overrides={"plant": {"fail_time": 0.0105}})
    message = str(info.value)
    assert "FMU instance 'plant' (TinyPlant)" in message
    assert "fmi2DoStep failed with status error at t = 0.011 s" in message
    assert "left its range at t = 0.011 s" in message  # what the FMU logged
    partial = info.value.partial
    assert partial is not None and not partial.complete
    assert len(partial.time) == 11 and partial.time_reached == pytest.approx(0.011)
    y, _ = recurrence(11, "gs")
    np.testing.assert_allclose(partial["plant.y"], y, rtol=0, atol=1e-12)


def test_a_parameter_the_fmu_refuses_is_reported_at_initialization(tiny_ssp: Path) -> None:
    with pytest.raises(SimulationError, match=r"'plant' \(TinyPlant\).*tau = -1.0.*domain"):
        simulate_ssp(tiny_ssp, quiet=True, overrides={"plant": {"tau": -1.0}})


def test_each_instance_gets_its_own_log_messages(tiny_fmus: dict[str, Path]) -> None:
    from ehss.cosim.fmu_instance import instance

    # fmpy's logger proxy keeps one Python logger per process: the first instance's error used
    # to reach the instance created last
    plant = tiny_fmus["plant"]
    with instance(plant, "first") as first, instance(plant, "second") as second:
        first.fmu.setupExperiment(startTime=0.0)
        first.fmu.enterInitializationMode()
        with pytest.raises(Exception, match="fmi2SetReal"):  # fmpy: the status was fmi2Error
            first.fmu.setReal([first.vr["tau"]], [-1.0])
        assert any("tau = -1.0" in text for _, text in first.messages)
        assert not any("tau" in text for _, text in second.messages)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"order": "seidel"}, "order must be one of gs, jacobi"),
        ({"step": 0.0}, "step size 0.0 must be positive"),
        ({"stop": 0.0}, "leaves no step"),
        ({"record": ["plant.nope"]}, "'plant' \\(TinyPlant\\) has no variable 'nope'"),
        ({"overrides": {"pump": {"k": 1.0}}}, "no component 'pump'"),
        ({"overrides": {"plant": {"kk": 1.0}}}, "has no variable 'kk'"),
    ],
)
def test_bad_settings_are_one_clear_error(tiny_ssp: Path, kwargs: dict, match: str) -> None:
    with pytest.raises((SimulationError, ValueError), match=match):
        simulate_ssp(tiny_ssp, quiet=True, **kwargs)


def test_the_recording_rule_follows_the_element_order(tiny_ssp: Path) -> None:
    """Plant first: the plant feeds only a later component, so it is the one recorded after
    its step (row k: y[k+1]), the controller before its step (row k: u[k-1])."""
    with open_ssp(tiny_ssp) as system:
        flipped = replace(system, components=system.components[::-1])
        result = simulate(flipped, quiet=True)
    assert result.settings["sampled"] == ["plant"]
    y, u = np.zeros(N), np.zeros(N)
    y_k, u_k = 0.0, 0.0  # plant steps with u[k-1], then the controller samples y[k+1]
    for i in range(N):
        a = np.exp(-snapped_interval(i * H, H)[1] / 0.05)
        y_k = a * y_k + (1 - a) * 5.0 * u_k
        y[i], u[i] = y_k, u_k
        u_k = 3.0 * (1.0 - y_k)
    np.testing.assert_allclose(result["plant.y"], y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result["ctrl.u"], u, rtol=0, atol=1e-12)
