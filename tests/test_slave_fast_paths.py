"""The slaves' fmi2SetReal / fmi2GetReal fast paths, planned for the last value references:
the same values and the same refusals as the checked paths, whatever list comes next."""

from __future__ import annotations

import math

import pytest

from controller_fmu.slaves import ArcControllerSlave
from plant_fmu.slave import EhssPlantSlave


def _vr(slave, name: str) -> int:  # noqa: ANN001
    return next(v.value_reference for v in slave.vars.values() if v.name == name)


def _errors(slave) -> list[str]:  # noqa: ANN001
    messages = [m.msg for m in slave.log_queue if int(m.status) >= 3]
    slave.log_queue.clear()
    return messages


@pytest.mark.parametrize("names", [("u",), ("theta", "p_L", "u_applied")])
def test_a_planned_set_still_refuses_an_input_out_of_range_and_sets_nothing(names) -> None:  # noqa: ANN001
    slave = (EhssPlantSlave if names == ("u",) else ArcControllerSlave)(
        instance_name="x", resources="/tmp"
    )
    vrs = [_vr(slave, n) for n in names]
    slave.set_real(vrs, [0.25] * len(vrs))  # plans this list
    assert [getattr(slave, n) for n in names] == [0.25] * len(names) and not _errors(slave)
    bad = [0.5] * (len(vrs) - 1) + [math.nan]
    slave.set_real(list(vrs), bad)
    (error,) = _errors(slave)
    assert f"input {names[-1]} = nan" in error
    if len(names) == 1:
        assert slave.u == 0.25
    else:  # the checked path sets the inputs before the one refused, as before the plan
        assert getattr(slave, names[-1]) == 0.25
    slave.set_real(vrs, [0.75] * len(vrs))
    assert [getattr(slave, n) for n in names] == [0.75] * len(names) and not _errors(slave)


@pytest.mark.parametrize("bad_at", [0, 1, 2])
def test_a_refused_input_leaves_the_ones_before_it_set_and_the_rest_as_they_were(
    bad_at: int,
) -> None:
    # as the checked path alone did: it sets each input after checking it and stops at the
    # first refused one
    slave = ArcControllerSlave(instance_name="x", resources="/tmp")
    names = ("theta", "p_L", "u_applied")
    vrs = [_vr(slave, n) for n in names]
    slave.set_real(vrs, [0.25] * 3)
    values = [0.5] * 3
    values[bad_at] = 2e9  # outside every range here
    slave.set_real(vrs, values)
    (error,) = _errors(slave)
    assert f"input {names[bad_at]} = 2000000000.0" in error
    expected = [0.5] * bad_at + [0.25] * (3 - bad_at)
    assert [getattr(slave, n) for n in names] == expected


def test_planned_reads_follow_the_list_asked_for_and_refuse_what_is_not_real() -> None:
    slave = EhssPlantSlave(instance_name="x", resources="/tmp")
    slave.theta, slave.omega, slave.p_L = 1.0, 2.0, 3.0
    theta, omega, p_L = (_vr(slave, n) for n in ("theta", "omega", "p_L"))
    assert slave.get_real([theta, omega]) == [1.0, 2.0]
    assert slave.get_real([p_L]) == [3.0]
    assert slave.get_real([omega, theta, p_L]) == [2.0, 1.0, 3.0]
    slave.omega = 5.0
    assert slave.get_real([omega, theta, p_L]) == [5.0, 1.0, 3.0]
    assert slave.get_real([]) == [] and not _errors(slave)
    values = slave.get_real([theta, 99999])
    assert all(math.isnan(v) for v in values)
    assert any("valueReference 99999" in e for e in _errors(slave))
    slave.set_real([theta], [0.0])  # an output: refused by the checked path
    assert any("theta is an output" in e for e in _errors(slave))
