"""Fixtures of the master and SSP tests: two tiny FMUs (tests/tiny_fmus), built once per session,
and the closed loop they make (a P controller stepped before a first-order plant)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ehss.components.build import FmuSpec, build_fmu, compile_shim
from ehss.cosim.ssp import Component, Connection, Connector, Parameter, System
from ehss.cosim.ssp_write import pack_ssp
from fmu_support.timegrid import snapped_interval

TINY = Path(__file__).resolve().parent.parent / "tiny_fmus"
H = 1e-3


@pytest.fixture(scope="session")
def tiny_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """TinyPlant.fmu and TinyController.fmu, by component name ("plant", "ctrl")."""
    folder = tmp_path_factory.mktemp("tiny_fmus")
    shim = compile_shim(folder / "shim.so")
    specs = {
        "plant": FmuSpec("TinyPlant", "tiny_fmus.slaves:TinyPlantSlave", ("fmu_support", TINY)),
        "ctrl": FmuSpec(
            "TinyController", "tiny_fmus.slaves:TinyControllerSlave", ("fmu_support", TINY)
        ),
    }
    return {name: build_fmu(spec, folder, shim) for name, spec in specs.items()}


def tiny_system(
    plant_sets: dict[str, dict[str, float]] | None = None,
    ctrl_sets: dict[str, dict[str, float]] | None = None,
    stop: float = 0.2,
    step: float | None = H,
) -> System:
    """Controller then plant, wired both ways, with the given parameter sets."""

    def params(sets: dict[str, dict[str, float]] | None) -> dict[str, tuple[Parameter, ...]]:
        return {
            name: tuple(
                Parameter(k, "Integer" if k == "multiplier" else "Real", v)
                for k, v in values.items()
            )
            for name, values in (sets or {}).items()
        }

    return System(
        name="tiny_loop",
        components=(
            Component(
                "ctrl",
                "resources/TinyController.fmu",
                (
                    Connector("y", "input", "Real"),
                    Connector("u", "output", "Real"),
                    Connector("e1", "output", "Real"),
                ),
                params(ctrl_sets),
            ),
            Component(
                "plant",
                "resources/TinyPlant.fmu",
                (Connector("u", "input", "Real"), Connector("y", "output", "Real")),
                params(plant_sets),
            ),
        ),
        connections=(Connection("plant", "y", "ctrl", "y"), Connection("ctrl", "u", "plant", "u")),
        start_time=0.0,
        stop_time=stop,
        step_size=step,
    )


NOMINAL_PLANT = {"k": 5.0, "tau": 0.05}
NOMINAL_CTRL = {"gain": 3.0, "r": 1.0}


@pytest.fixture(scope="session")
def tiny_ssp(tmp_path_factory: pytest.TempPathFactory, tiny_fmus: dict[str, Path]) -> Path:
    """The tiny loop as a .ssp with one parameter set, "nominal"."""
    system = tiny_system({"nominal": NOMINAL_PLANT}, {"nominal": NOMINAL_CTRL})
    return pack_ssp(system, tiny_fmus, tmp_path_factory.mktemp("ssp") / "tiny_loop.ssp")


def recurrence(
    n: int, order: str, k: float = 5.0, tau: float = 0.05, gain: float = 3.0, r: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """(y, u) of the loop in closed form, row k at t_k = k h, as the master records it.

    u[k] = gain (r - y[k]) (the controller samples y at t_k); the plant then integrates
    exactly over the snapped step with a = exp(-h_k / tau): y[k+1] = a y[k] + (1 - a) k v,
    v = u[k] in Gauss-Seidel order, u[k-1] (u[-1] = 0) in Jacobi order.
    """
    y, u = np.zeros(n), np.zeros(n)
    y_k, u_prev = 0.0, 0.0
    for i in range(n):
        y[i] = y_k
        u[i] = gain * (r - y_k)
        _, h = snapped_interval(i * H, H)
        a = math.exp(-h / tau)
        held = u[i] if order == "gs" else u_prev
        y_k = a * y_k + (1.0 - a) * k * held
        u_prev = u[i]
    return y, u
