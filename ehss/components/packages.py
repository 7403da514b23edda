"""Make the project's SSP packages, ``fmus/<controller>_<scenario>.ssp``, from the one table
``ssp/packages.toml`` (wiring, scenarios) and the catalogue's controllers: plant + controller
wired, one parameter set named after the scenario.

Connectors are every input and output of each FMU (from its modelDescription, with the FMI
type), parameter values take their type from the FMU too, and every package is read back and
checked against its FMUs before it is kept.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ehss.components.catalogue import CONTROLLERS, ROOT
from ehss.cosim.ssp import (
    Component,
    Connection,
    Connector,
    Parameter,
    SspError,
    System,
    open_ssp,
    read_fmu_description,
)
from ehss.cosim.ssp_write import pack_ssp

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TABLE = ROOT / "ssp" / "packages.toml"


@dataclass
class PackageReport:
    """What ``build_packages`` made, and what it skipped with the reason."""

    built: list[Path] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)


def load_table(path: Path = TABLE) -> dict[str, Any]:
    """The package table (``ssp/packages.toml``) as a dict; its ``controllers`` (loop name ->
    model identifier) are the catalogue's unless the table names its own."""
    with open(path, "rb") as f:
        table = tomllib.load(f)
    table.setdefault("controllers", {c.name: c.model_identifier for c in CONTROLLERS})
    return table


def _connectors(md: Any) -> tuple[Connector, ...]:
    return tuple(
        Connector(v.name, v.causality, "Integer" if v.type == "Enumeration" else v.type)
        for v in md.modelVariables
        if v.causality in ("input", "output")
    )


def _parameters(md: Any, values: dict[str, Any], where: str) -> tuple[Parameter, ...]:
    by_name = {v.name: v for v in md.modelVariables}
    params = []
    for name, value in values.items():
        var = by_name.get(name)
        if var is None:
            raise SspError(f"{where}: '{name}' is not a variable of {md.modelName}")
        kind = "Integer" if var.type == "Enumeration" else var.type
        params.append(Parameter(name, kind, value))  # no unit: minimal-ssp form
    return tuple(params)


def package_system(
    table: dict[str, Any],
    controller: str,
    scenario: str,
    descriptions: dict[str, Any],
    overrides: dict[str, dict[str, Any]] | None = None,
) -> System:
    """The system of one package; ``descriptions`` maps a component to its modelDescription,
    ``overrides`` a component to parameter values set beside (or over) the scenario's."""
    where = f"{TABLE.name}: {controller}_{scenario}"
    components = []
    for name in table["components"]:
        md = descriptions[name]
        values = table["scenarios"][scenario].get(name, {}) | (overrides or {}).get(name, {})
        components.append(
            Component(
                name=name,
                source=f"resources/{md.coSimulation.modelIdentifier}.fmu",
                connectors=_connectors(md),
                parameter_sets={scenario: _parameters(md, values, where)},
            )
        )
    connections = []
    for con in table["connections"]:
        start, _, start_conn = con["from"].partition(".")
        end, _, end_conn = con["to"].partition(".")
        connections.append(Connection(start, start_conn, end, end_conn))
    sys_table = table["system"]
    return System(
        name=f"{sys_table['name']}_{controller}_{scenario}",
        components=tuple(components),
        connections=tuple(connections),
        start_time=float(sys_table["start_time"]),
        stop_time=float(sys_table["stop_time"]),
        step_size=float(sys_table["step_size"]),
    )


def build_packages(
    fmus_dir: Path,
    dest: Path | None = None,
    table_path: Path = TABLE,
    overrides: dict[str, dict[str, Any]] | None = None,
) -> PackageReport:
    """Make ``<controller>_<scenario>.ssp`` in ``dest`` (default ``fmus_dir``) for every
    controller and scenario of the table whose FMUs are in ``fmus_dir``; a controller whose FMU
    is not built yet is skipped, with the reason in the report. ``overrides`` maps a component
    to parameter values bound in every package beside the scenario's."""
    fmus_dir = Path(fmus_dir)
    dest = Path(dest) if dest is not None else fmus_dir
    table = load_table(table_path)
    report = PackageReport()
    for controller, model in table["controllers"].items():
        files = {
            name: fmus_dir / f"{comp['fmu'].format(controller=model)}.fmu"
            for name, comp in table["components"].items()
        }
        missing = [p.name for p in files.values() if not p.is_file()]
        if missing:
            report.skipped.append(
                f"{controller}: skipped, {', '.join(missing)} not built in {fmus_dir}"
            )
            continue
        descriptions = {
            name: read_fmu_description(path, f"component '{name}'") for name, path in files.items()
        }
        for scenario in table["scenarios"]:
            system = package_system(table, controller, scenario, descriptions, overrides)
            fmus = {c.name: files[c.name] for c in system.components}
            target = dest / f"{controller}_{scenario}.ssp"
            pack_ssp(system, fmus, target)
            with open_ssp(target):  # read back and check against its FMUs
                pass
            report.built.append(target)
    return report
