"""The ARC slaves' weight norms (Fig. 6) are computed when a host reads them, once per step,
and equal the core's; a step that no one reads them after does not compute them."""

from __future__ import annotations

import pytest

from controller_fmu.slaves import ArcControllerSlave, RbfSmcControllerSlave


def initialized(cls: type) -> ArcControllerSlave:
    slave = cls(instance_name="probe", resources="/tmp", visible=False, logger=None)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    return slave


@pytest.mark.parametrize("cls", [ArcControllerSlave, RbfSmcControllerSlave])
def test_weight_norms_are_computed_only_when_read_and_once_per_step(cls: type) -> None:
    slave = initialized(cls)
    core = slave.core.core
    computed = []
    norms = core.networks.weight_norms
    core.networks.weight_norms = lambda: computed.append(1) or norms()
    vr = {v.name: v.value_reference for v in slave.vars.values()}
    names = [s.name for s in cls.ON_READ]
    for k in range(30):
        slave.theta, slave.p_L = 0.01 * k, 1e5 * k
        assert slave.do_step(k * 1e-3, 1e-3)
    assert computed == []  # 30 steps, nothing read
    values = slave.get_real([vr[name] for name in names])
    again = slave.get_real([vr[name] for name in reversed(names)])
    assert len(computed) == 1 and again == values[::-1]
    expected = core.diagnostics()
    assert values == [expected[name] for name in names] and max(values) > 0.0
    slave.theta = 0.5
    assert slave.do_step(30e-3, 1e-3)
    computed.clear()
    first = slave.get_real([vr[names[0]]])
    assert len(computed) == 1  # the new step's norms, not the last step's
    assert first == [core.diagnostics()[names[0]]] and first != values[:1]


def test_the_norms_read_before_the_first_step_are_the_initial_weights() -> None:
    slave = initialized(ArcControllerSlave)
    vr = {v.name: v.value_reference for v in slave.vars.values()}
    assert slave.get_real([vr[s.name] for s in ArcControllerSlave.ON_READ]) == [0.0] * 6
