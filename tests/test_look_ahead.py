"""The delay compensation's look-ahead without a copy of the core (controller_fmu/look_ahead.py,
each core's ``step_ahead``): the same doubles as the step of a deep copy it replaces, and the
core's state after it the state before it.

The Jacobi loops of all four controllers (their readback finds one step of loop delay) are
fingerprinted by tests/test_bit_for_bit.py; here the paths those do not take: the predictor a
controller does not run by default, and ``delay_compensation`` = 1 or 2 with the readback
unconnected (the one-step-ahead compensation from the first step on, as ``OneStepAhead``).
"""

from __future__ import annotations

import copy
import importlib
from typing import Any

import numpy as np
import pytest

from controller_fmu import delay, readback
from controller_fmu.arc import ArcController, RbfSmcController
from controller_fmu.delay import OneStepAhead
from controller_fmu.eso_bc import EsoBcController
from controller_fmu.look_ahead import step_restored
from controller_fmu.pid import PidController
from controller_fmu.readback import ReadbackLoop
from controller_fmu.trajectories import SLOW
from ehss.components.monolithic import run_closed_loop
from fmu_support.state import to_bytes
from plant_fmu.model import EhssPlant

H = 1e-3
CORES = {
    "arc": ArcController,
    "rbf_smc": RbfSmcController,
    "eso_bc": EsoBcController,
    "pid": PidController,
}


def _command_ahead_by_copy(
    core: Any,
    arx: Any,
    t: float,
    theta: float,
    p_L: float,
    h: float,
    u_held: float,
    u_before: float,
) -> float:
    """The look-ahead as it was before ``step_ahead``: a deep copy of the core stepped once on
    the predicted samples and discarded."""
    if arx is None:
        theta_ahead, p_ahead = core.predict_measurements(h, u_held)
    else:
        theta_ahead, p_ahead = arx.predict(theta, p_L, u_held, u_before, h)
    return copy.deepcopy(core).step(t + h, theta_ahead, p_ahead)


def _run(controller: str, predictor: str, unconnected: bool) -> dict[str, np.ndarray]:
    """2 s of the controller with the plant core in Jacobi order, compensating: from its
    readback (delay 1 found), or with the readback unconnected (the fallback, that is
    ``delay_compensation`` = 1 for "arx" and 2 for "model")."""
    core = CORES[controller](**SLOW)
    if not unconnected:
        loop = ReadbackLoop(core, predictor)
        return run_closed_loop(EhssPlant(), loop, 2.0, H, order="jacobi", readback=True)
    loop = ReadbackLoop(core, predictor, fallback=predictor)
    plant, u_held, rows = EhssPlant(), 0.0, {}
    for k in range(round(2.0 / H)):
        t = k * H
        u = loop.step(t, *plant.measurement(t), 0.0, H)
        for name, value in {"u": u, **loop.diagnostics()}.items():
            rows.setdefault(name, []).append(value)
        plant.step(t, H, u_held)
        u_held = u
    assert loop.delay is None
    return {name: np.array(values) for name, values in rows.items()}


CASES = [  # (controller, predictor, unconnected readback)
    ("arc", "model", False),  # the Jacobi fingerprints run each controller's default predictor
    ("rbf_smc", "arx", False),
    *((c, "arx", True) for c in CORES),
    ("arc", "model", True),
    ("rbf_smc", "model", True),
]


@pytest.mark.parametrize(("controller", "predictor", "unconnected"), CASES)
def test_the_look_ahead_gives_the_deep_copys_doubles(
    monkeypatch: pytest.MonkeyPatch, controller: str, predictor: str, unconnected: bool
) -> None:
    found = _run(controller, predictor, unconnected)
    with monkeypatch.context() as patch:
        patch.setattr(readback, "command_ahead", _command_ahead_by_copy)
        patch.setattr(delay, "command_ahead", _command_ahead_by_copy)
        by_copy = _run(controller, predictor, unconnected)
    assert found.keys() == by_copy.keys()
    for name, values in by_copy.items():  # the same float64 bytes, -0.0 and NaN included
        assert found[name].tobytes() == values.tobytes(), name
    assert np.ptp(found["u"]) > 1.0 and np.all(np.isfinite(found["u"]))  # a loop that moves


def test_one_step_ahead_is_the_copys_too(monkeypatch: pytest.MonkeyPatch) -> None:
    def run() -> list[float]:
        comp, plant, u_held, out = OneStepAhead(ArcController(**SLOW)), EhssPlant(), 0.0, []
        for k in range(500):
            t = k * H
            u = comp.step(t, *plant.measurement(t), H)
            out.append(u)
            plant.step(t, H, u_held)
            u_held = u
        return out

    found = run()
    monkeypatch.setattr(delay, "command_ahead", _command_ahead_by_copy)
    assert found == run()


# Work buffers (every step fills them before it reads them) and caches of coefficients by dt
# (pure functions of dt): the only parts of the ARC core a look-ahead may leave changed.
def _work_and_caches(core: Any) -> tuple[list[np.ndarray], list[dict]]:
    if not isinstance(core, ArcController):
        return [], []
    nets = core.networks
    buffers = [core.layers.h, core.layers._norm2, core.layer_x._xn, core.layer_o._xn]
    buffers += [nets._h_cols, nets._out, nets._norms, nets._tmp, nets._gain_h]
    caches = [nets._coefficients]
    for dob in (core.dob1, core.dob2):
        caches.append(dob._phis if hasattr(dob, "_phis") else dob._decays)
    return buffers, caches


def _lasting_state(core: Any) -> bytes:
    """The core's FMU state (fmu_support/state.py, every attribute of every object) with its
    work buffers zeroed and its caches emptied."""
    twin = copy.deepcopy(core)
    buffers, caches = _work_and_caches(twin)
    for buffer in buffers:
        buffer.fill(0.0)
    for cache in caches:
        cache.clear()
    return to_bytes(twin)


def _compensating(controller: str, steps: int = 400) -> tuple[ReadbackLoop, float]:
    """A loop run in Jacobi order until its readback found the delay and compensated a while;
    returns it and the time of its next step."""
    loop = ReadbackLoop(CORES[controller](**SLOW), "model" if controller == "rbf_smc" else "arx")
    run_closed_loop(EhssPlant(), loop, steps * H, H, order="jacobi", readback=True)
    assert loop.delay == 1
    return loop, steps * H


@pytest.mark.parametrize("controller", CORES)
def test_the_state_after_a_look_ahead_is_the_state_before(controller: str) -> None:
    loop, t = _compensating(controller)
    core = loop.core
    before = _lasting_state(core)
    ahead = core.step_ahead(t, 0.02, 3e5)
    assert _lasting_state(core) == before
    assert ahead == copy.deepcopy(core).step(t, 0.02, 3e5)
    # and the step that follows is the one a core that never looked ahead takes
    twin = copy.deepcopy(core)
    assert core.step(t, 0.02, 3e5) == twin.step(t, 0.02, 3e5)
    assert _lasting_state(core) == _lasting_state(twin)


def _restoring_all_but(missed: tuple[int, str]) -> Any:
    """``step_restored`` that puts back every attribute but one (part, name)."""

    def step_restored(step: Any, parts: Any, *args: Any, **kwargs: Any) -> float:
        saved = [(vars(part), vars(part).copy()) for part in parts]
        u = step(*args, **kwargs)
        for i, (attributes, old) in enumerate(saved):
            attributes.update({k: v for k, v in old.items() if (i, k) != missed})
        return u

    return step_restored


def _module(core: Any) -> Any:
    """The module whose ``step_restored`` the core's ``step_ahead`` calls."""
    return importlib.import_module(type(core).__module__)


def _attributes_a_step_rebinds(core: Any) -> list[tuple[int, str]]:
    """(part, name) of every attribute of the parts ``step_ahead`` restores that a look-ahead
    step rebinds to another value when nothing is put back."""
    changed = []

    def spy(step: Any, parts: Any, *args: Any, **kwargs: Any) -> float:
        parts = list(parts)
        before = [(vars(part).copy(), copy.deepcopy(vars(part))) for part in parts]
        u = step(*args, **kwargs)
        for i, (part, (refs, old)) in enumerate(zip(parts, before, strict=True)):
            for name, value in vars(part).items():
                if name not in old or (
                    value is not refs[name] and to_bytes(value) != to_bytes(old[name])
                ):
                    changed.append((i, name))
        return u

    twin = copy.deepcopy(core)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(_module(core), "step_restored", spy)
        twin.step_ahead(twin.t_prev + H, 0.02, 3e5)
    return changed


@pytest.mark.parametrize("controller", CORES)
def test_a_restore_that_misses_one_attribute_fails_the_state_check(controller: str) -> None:
    loop, t = _compensating(controller, 200)
    core = loop.core
    changed = _attributes_a_step_rebinds(core)
    names = {name for _, name in changed}
    assert {"t_prev", "u"} <= names  # what every core's step writes
    if controller in ("arc", "rbf_smc"):
        assert {"z", "_f_prev", "_sample", "_x3_prev_sample", "u_unsat"} <= names
    if controller == "arc":  # its observers and gain estimate (the RBF-SMC's skip both)
        assert {"d_hat", "q", "rate", "_observed", "rho_hat", "_gain_S", "_f1_prev"} <= names
    for missed in changed:
        twin = copy.deepcopy(core)
        before = _lasting_state(twin)
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(_module(core), "step_restored", _restoring_all_but(missed))
            twin.step_ahead(t, 0.02, 3e5)
        assert _lasting_state(twin) != before, missed


def test_the_arc_work_buffers_and_caches_are_filled_before_they_are_read() -> None:
    """What ``_lasting_state`` leaves out cannot change a step: NaN in every work buffer and
    empty caches give the same doubles."""
    loop, t = _compensating("arc", 200)
    core, twin = loop.core, copy.deepcopy(loop.core)
    buffers, caches = _work_and_caches(twin)
    for buffer in buffers:
        buffer.fill(np.nan)
    for cache in caches:
        cache.clear()
    for k in range(5):
        tk = t + k * H
        assert core.step(tk, 0.02, 3e5) == twin.step(tk, 0.02, 3e5)
        assert core.step_ahead(tk + H, 0.021, 3e5) == twin.step_ahead(tk + H, 0.021, 3e5)
    assert core.diagnostics() == twin.diagnostics()


def test_a_failed_look_ahead_leaves_the_state_as_it_was() -> None:
    loop, t = _compensating("arc", 200)
    core = loop.core
    before = _lasting_state(core)

    def fail(inputs: Any) -> Any:
        raise FloatingPointError("activation")

    core.layers.activate = fail  # after the differentiators, the gain estimate, t_prev
    with pytest.raises(FloatingPointError):
        core.step_ahead(t, 0.02, 3e5)
    del core.layers.activate
    assert _lasting_state(core) == before


def test_the_first_look_ahead_of_the_eso_bc_drops_the_coefficients_it_made() -> None:
    core = EsoBcController(**SLOW)
    core.step(0.0, 0.0, 0.0)
    before = to_bytes(core)
    core.step_ahead(H, 1e-4, 1e5)  # its first step with an elapsed time: coefficients made
    assert core._coef == () and core._coef_dt_ns == -1
    assert to_bytes(core) == before


def test_an_attribute_set_for_the_first_time_in_the_step_is_removed() -> None:
    class Core:
        def __init__(self) -> None:
            self.x = 1.0

        def step(self, y: float) -> float:
            self.x, self.memo = y, [y]
            return 2.0 * y

    core = Core()
    assert step_restored(core.step, (core,), 3.0) == 6.0
    assert vars(core) == {"x": 1.0}


def test_an_attribute_deleted_while_another_is_set_comes_back_and_the_new_one_goes() -> None:
    class Core:
        def __init__(self) -> None:
            self.x, self.y = 1.0, 2.0

        def step(self) -> float:
            del self.y
            self.z = 3.0  # as many attributes as before
            return self.x

    core = Core()
    assert step_restored(core.step, (core,)) == 1.0
    assert list(vars(core).items()) == [("x", 1.0), ("y", 2.0)]


@pytest.mark.parametrize("controller", ["arc", "eso_bc", "pid"])
def test_the_learned_predictions_and_the_commands_stay_python_floats(controller: str) -> None:
    """numpy scalars out of the predictor would carry into the look-ahead step, its command, the
    plant and the next samples, each of their operations about three times a float's cost."""
    loop = ReadbackLoop(CORES[controller](**SLOW), "arx")
    plant = EhssPlant()
    run_closed_loop(plant, loop, 0.3, H, order="jacobi", readback=True)
    assert loop.delay == 1 and loop.arx["arx"].learned > 200
    assert type(loop.y_prev) is float and type(loop.y_before) is float
    assert type(plant.theta) is float and type(plant.p_L) is float
    t = loop.core.t_prev
    predicted = loop.arx["arx"].predict(*plant.measurement(t + H), 0.5, 0.4, H)
    assert [type(v) for v in predicted] == [float, float]


def test_the_look_ahead_step_is_asked_for_by_keyword_only() -> None:
    """A fourth positional argument (a host's u_applied or h) must not turn it on silently: that
    step leaves out the weight laws and the diagnostics."""
    core = ArcController(**SLOW)
    core.step(0.0, 0.0, 0.0)
    with pytest.raises(TypeError):
        core.step(H, 1e-4, 1e5, 0.5)
