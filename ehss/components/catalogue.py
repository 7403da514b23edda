"""The catalogue of the project's FMUs: the plant and each controller, declared once.

Every list of FMUs, controllers or labels in the host side is derived from here: the FMUs
``ehss build`` makes (``ehss.components.build.FMUS``), the parameter docs, the reference loops
(``ehss.components.reference.LOOPS``), the controllers of the SSP packages (``ssp/packages.toml``
holds the wiring and scenarios, the catalogue which controllers), the reproduction's controllers
and the labels of its tables and figures, the sweeps' and the bench's loops. Adding a controller
is its core, its slave and one ``Model`` in ``CONTROLLERS``.

Names are import strings (``"package.module:Class"``) so that reading the catalogue imports no
FMU code; ``load`` resolves one.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]  # the repository (source tree) root
CONTROLLER_PACKAGES = ("fmu_support", "controller_fmu")
PLANT_PACKAGES = ("fmu_support", "plant_fmu")


@dataclass(frozen=True)
class Model:
    """One FMU of the project: what it is built from, how it is named and where it runs.

    ``name`` is the loop's name (package prefix ``fmus/<name>_<scenario>.ssp``, sweep and bench
    loop, the reproduction's key); ``label`` is its name in the reproduction's tables,
    ``short`` in figures, sweeps and checks. ``reference_loop`` is the SSP package (without
    ``.ssp``) whose recorded Gauss-Seidel run gives this FMU's reference inputs. ``in_paper``:
    one of the paper's four compared controllers (section 5, Tables 3-4), run by ``ehss
    reproduce``.
    """

    name: str
    model_identifier: str
    slave: str  # "package.module:Class", the pythonfmu slave
    core: str  # "package.module:Class", the numpy core the slave maps onto
    packages: tuple[str | Path, ...]  # source packages bundled into the FMU
    label: str
    short: str
    reference_loop: str
    in_paper: bool = True


PLANT = Model(
    name="plant",
    model_identifier="EhssPlant",
    slave="plant_fmu.slave:EhssPlantSlave",
    core="plant_fmu.model:EhssPlant",
    packages=PLANT_PACKAGES,
    label="EHSS plant",
    short="plant",
    # the plant driven by the RBF-SMC loop's command: of the four loops' commands, the one on
    # which the plant's legitimate spread is smallest and a 1 % change of every Table 1
    # parameter leaves the default band farthest (docs/hosts.md, "The plant's reference input")
    reference_loop="rbf_smc_slow",
)

# in the paper's order (Tables 3-4)
CONTROLLERS: tuple[Model, ...] = (
    Model(
        name="arc",
        model_identifier="ArcController",
        slave="controller_fmu.slaves:ArcControllerSlave",
        core="controller_fmu.arc:ArcController",
        packages=CONTROLLER_PACKAGES,
        label="ARC (proposed)",
        short="ARC",
        reference_loop="arc_slow",
    ),
    Model(
        name="rbf_smc",
        model_identifier="RbfSmcController",
        slave="controller_fmu.slaves:RbfSmcControllerSlave",
        core="controller_fmu.arc:RbfSmcController",
        packages=CONTROLLER_PACKAGES,
        label="RBF-SMC",
        short="RBF-SMC",
        reference_loop="rbf_smc_slow",
    ),
    Model(
        name="eso_bc",
        model_identifier="EsoBcController",
        slave="controller_fmu.slaves:EsoBcControllerSlave",
        core="controller_fmu.eso_bc:EsoBcController",
        packages=CONTROLLER_PACKAGES,
        label="ESO-BC",
        short="ESO-BC",
        reference_loop="eso_bc_slow",
    ),
    Model(
        name="pid",
        model_identifier="PidController",
        slave="controller_fmu.slaves:PidControllerSlave",
        core="controller_fmu.pid:PidController",
        packages=CONTROLLER_PACKAGES,
        label="PID",
        short="PID",
        reference_loop="pid_slow",
    ),
)


def models() -> tuple[Model, ...]:
    """Every FMU of the project: the plant, then the controllers."""
    return (PLANT, *CONTROLLERS)


def controller(name: str) -> Model:
    """The controller of loop ``name``; KeyError names the known ones."""
    for c in CONTROLLERS:
        if c.name == name:
            return c
    raise KeyError(f"unknown controller {name!r}; known: {', '.join(names())}")


def names(paper_only: bool = False) -> tuple[str, ...]:
    """The controllers' loop names (``paper_only``: the paper's compared four)."""
    return tuple(c.name for c in CONTROLLERS if c.in_paper or not paper_only)


def labels(short: bool = False) -> dict[str, str]:
    """Loop name -> display label (``short``: the figures' and sweeps' label)."""
    return {c.name: c.short if short else c.label for c in CONTROLLERS}


def load(path: str) -> Any:
    """The object an import string ``"package.module:Name"`` names."""
    module, _, attr = path.partition(":")
    return getattr(importlib.import_module(module), attr)
