"""The master's exchange plan: every input gets its source's latest value, whether the inputs
are read in place from the shared array (one contiguous run there) or gathered from it."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from ehss.cosim.master import _loop, _wire


class _FakeInstance:
    """Stands for an instantiated FMU: outputs out_i = 100 * (its step count) + i, and every
    fmi2SetReal noted as {input name: value}. Its calls take the ctypes arguments the master
    passes to the FMU's functions (the counts as c_size_t)."""

    def __init__(self, name: str, outputs: list[str], inputs: list[str]) -> None:
        self.name = name
        self.vr = {v: j for j, v in enumerate(outputs + inputs)}
        self.names = {j: v for v, j in self.vr.items()}
        self.n_steps = 0
        self.seen: list[dict[str, float]] = []
        self.c = None

        def set_real(c: Any, vr: Any, n: Any, ptr: Any) -> int:
            self.seen.append({self.names[vr[i]]: ptr[i] for i in range(n.value)})
            return 0

        def do_step(c: Any, t: Any, h: Any, no_set_prior: Any) -> int:
            self.n_steps += 1
            return 0

        def get_real(c: Any, vr: Any, n: Any, ptr: Any) -> int:
            for i in range(n.value):
                ptr[i] = 100.0 * self.n_steps + vr[i] + (1000.0 if name == "b" else 0.0)
            return 0

        self.set_real, self.do_step, self.get_real = set_real, do_step, get_real

    def real_vr(self, var: str, what: str) -> int:
        return self.vr[var]

    def failure(self, function: str, t: float, status: int) -> str:
        return f"{self.name}: {function} failed"


def _run(instances: list[_FakeInstance], vals: np.ndarray, order: str, n: int) -> None:
    """The first read after initialization, then n steps."""
    for inst in instances:
        if inst.out_n:
            inst.get_real(inst.c, inst.out_vr, inst.out_count, inst.out_ptr)
    _loop(instances, vals, np.empty((n + 1, len(vals))), order, 1e-3, 0.0, n, True, [0], [False])


def _connection(start: str, end: str) -> SimpleNamespace:
    (se, sc), (ee, ec) = start.split("."), end.split(".")
    return SimpleNamespace(start_element=se, start_connector=sc, end_element=ee, end_connector=ec)


@pytest.mark.parametrize("order", ["gs", "jacobi"])
def test_inputs_from_one_run_of_the_shared_array_are_read_in_place(order: str) -> None:
    a = _FakeInstance("a", ["o1", "o2"], [])
    b = _FakeInstance("b", ["o"], ["x"])
    c = _FakeInstance("c", [], ["from_b", "from_a1", "from_a2"])
    system = SimpleNamespace(
        connections=[
            _connection("a.o1", "c.from_a1"),
            _connection("a.o2", "b.x"),
            _connection("b.o", "c.from_b"),
            _connection("a.o2", "c.from_a2"),
        ]
    )
    index, vals = _wire(system, [a, b, c], [], set())  # vals: a.o1, a.o2, b.o
    assert b.in_src is None and c.in_src is None  # both read in place
    c_inputs = [c.names[c.in_vr[i]] for i in range(c.in_n)]
    assert c_inputs == ["from_a1", "from_a2", "from_b"]  # ordered by where the sources sit
    _run([a, b, c], vals, order, 3)
    for k in range(3):  # GS: a and b already stepped k + 1 times; Jacobi: k times
        a_k = 100.0 * (k + 1 if order == "gs" else k)
        b_k = 1000.0 + 100.0 * (k + 1 if order == "gs" else k)
        assert c.seen[k] == {"from_a1": a_k, "from_a2": a_k + 1, "from_b": b_k}
        assert b.seen[k] == {"x": a_k + 1}


@pytest.mark.parametrize("order", ["gs", "jacobi"])
def test_inputs_that_are_not_one_run_of_the_shared_array_are_gathered(order: str) -> None:
    a = _FakeInstance("a", ["o1", "o2"], [])
    b = _FakeInstance("b", ["o"], [])
    c = _FakeInstance("c", [], ["p", "q", "r"])
    connections = [_connection("a.o1", "c.p"), _connection("a.o1", "c.q")]  # o1 to two inputs
    connections.append(_connection("b.o", "c.r"))
    index, vals = _wire(SimpleNamespace(connections=connections), [a, b, c], ["a.o2"], set())
    assert list(c.in_src) == [0, 0, 2]  # vals: a.o1, a.o2, b.o
    _run([a, b, c], vals, order, 2)
    for k in range(2):
        a_k = 100.0 * (k + 1 if order == "gs" else k)
        assert c.seen[k] == {"p": a_k, "q": a_k, "r": 1000.0 + a_k}
