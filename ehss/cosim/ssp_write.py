"""Write SSD and SSV files and pack ``.ssp`` packages in the one form that fmpy, libcosim and
ecos all load (docs/master.md; tests/cosim/data/minimal-ssp is a two-component example):

- SSP version 1.0, the namespaces bound to exactly the prefixes ``ssd``, ``ssc``, ``ssv`` and
  ``osp`` (libcosim and ecos read prefixes literally);
- ``SystemStructure.ssd`` at the root of the zip, FMUs under ``resources/``;
- a type child (``<ssc:Real/>``) on every connector (libcosim fails without one);
- every parameter set as an ``.ssv`` file ``parameters/<component>_<set>.ssv``, bound once per
  component, the sets of all components named alike (ecos applies a set by name, libcosim the
  first binding of each component);
- a DefaultExperiment with ``osp:FixedStepAlgorithm baseStepSize`` (libcosimpy needs it).

The XML is written as text, not through a serializer, so the prefixes and layout are exactly
those of the example.
"""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ehss.cosim.ssp import (
    NS,
    OSP_ANNOTATION,
    SSD_NAME,
    Component,
    Parameter,
    SspError,
    System,
    Value,
)
from ehss.files.atomic import atomic_path

_XML_HEAD = '<?xml version="1.0" encoding="UTF-8"?>\n'


def _attr(value: object) -> str:
    return quoteattr(str(value))


def _format_value(kind: str, value: Value) -> str:
    if kind == "Real":
        return repr(float(value))  # shortest text that reads back to the same double
    if kind == "Boolean":
        return "true" if value else "false"
    if kind in ("Integer", "Enumeration"):
        return str(int(value))
    return str(value)


def _unit_attr(unit: str | None) -> str:
    return f" unit={_attr(unit)}" if unit else ""


def ssv_text(set_name: str, params: tuple[Parameter, ...]) -> str:
    """An ``ssv:ParameterSet`` document."""
    lines = [
        _XML_HEAD.rstrip("\n"),
        f'<ssv:ParameterSet xmlns:ssv="{NS["ssv"]}" version="1.0" name={_attr(set_name)}>',
        "  <ssv:Parameters>",
    ]
    for p in params:
        lines.append(
            f"    <ssv:Parameter name={_attr(p.name)}><ssv:{p.type} "
            f"value={_attr(_format_value(p.type, p.value))}{_unit_attr(p.unit)}/>"
            "</ssv:Parameter>"
        )
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    return "\n".join(lines)


def ssv_filename(component: str, set_name: str) -> str:
    """Where the SSV file of one component's parameter set goes in a package."""
    return f"parameters/{component}_{set_name}.ssv"


def _component_lines(comp: Component) -> list[str]:
    lines = [
        f"      <ssd:Component name={_attr(comp.name)} source={_attr(comp.source)} "
        'type="application/x-fmu-sharedlibrary">',
        "        <ssd:Connectors>",
    ]
    for c in comp.connectors:
        lines.append(
            f"          <ssd:Connector name={_attr(c.name)} kind={_attr(c.kind)}>"
            f"<ssc:{c.type}{_unit_attr(c.unit)}/></ssd:Connector>"
        )
    lines.append("        </ssd:Connectors>")
    if comp.parameter_sets:
        lines.append("        <ssd:ParameterBindings>")
        for set_name in comp.parameter_sets:
            source = ssv_filename(comp.name, set_name)
            lines.append(f"          <ssd:ParameterBinding source={_attr(source)}/>")
        lines.append("        </ssd:ParameterBindings>")
    lines.append("      </ssd:Component>")
    return lines


def ssd_text(system: System) -> str:
    """The ``SystemStructure.ssd`` of ``system`` (parameter sets bound as SSV files)."""
    lines = [
        _XML_HEAD.rstrip("\n"),
        "<ssd:SystemStructureDescription",
        f'    xmlns:ssc="{NS["ssc"]}"',
        f'    xmlns:ssd="{NS["ssd"]}"',
        f'    xmlns:ssv="{NS["ssv"]}"',
        f'    xmlns:osp="{NS["osp"]}"',
        f'    name={_attr(system.name)} version="1.0">',
        f"  <ssd:System name={_attr(system.name)}>",
        "    <ssd:Elements>",
    ]
    for comp in system.components:
        lines += _component_lines(comp)
    lines.append("    </ssd:Elements>")
    if system.connections:
        lines.append("    <ssd:Connections>")
        for c in system.connections:
            lines.append(
                f"      <ssd:Connection startElement={_attr(c.start_element)} "
                f"startConnector={_attr(c.start_connector)} endElement={_attr(c.end_element)} "
                f"endConnector={_attr(c.end_connector)}/>"
            )
        lines.append("    </ssd:Connections>")
    lines.append("  </ssd:System>")
    stop = "" if system.stop_time is None else f" stopTime={_attr(repr(system.stop_time))}"
    lines.append(f"  <ssd:DefaultExperiment startTime={_attr(repr(system.start_time))}{stop}>")
    if system.step_size is not None:
        lines += [
            "    <ssd:Annotations>",
            f'      <ssc:Annotation type="{OSP_ANNOTATION}">',
            "        <osp:Algorithm>",
            f"          <osp:FixedStepAlgorithm baseStepSize={_attr(repr(system.step_size))}/>",
            "        </osp:Algorithm>",
            "      </ssc:Annotation>",
            "    </ssd:Annotations>",
        ]
    lines += ["  </ssd:DefaultExperiment>", "</ssd:SystemStructureDescription>", ""]
    return "\n".join(lines)


def write_ssd(system: System, folder: Path) -> Path:
    """Write ``SystemStructure.ssd`` and the SSV files of ``system`` into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    for comp in system.components:
        for set_name, params in comp.parameter_sets.items():
            path = folder / ssv_filename(comp.name, set_name)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(ssv_text(set_name, params), encoding="utf-8")
    ssd = folder / SSD_NAME
    ssd.write_text(ssd_text(system), encoding="utf-8")
    return ssd


def pack_ssp(system: System, fmus: dict[str, Path], dest: Path) -> Path:
    """Pack ``system`` into the ``.ssp`` zip ``dest``, with the FMU file ``fmus[component]`` of
    each component at its ``source`` (``resources/<file>.fmu``). The zip is written beside
    ``dest`` and renamed onto it, so ``dest`` is either the old file or the complete new one."""
    missing = [c.name for c in system.components if c.name not in fmus]
    if missing:
        raise SspError(f"pack_ssp: no FMU given for component(s) {', '.join(missing)}")
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ehss_pack_") as tmp:
        folder = Path(tmp)
        write_ssd(system, folder)
        for comp in system.components:
            target = folder / comp.source
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(fmus[comp.name], target)
        with atomic_path(dest) as part, zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(folder / SSD_NAME, SSD_NAME)  # first entry, at the root
            for path in sorted(folder.rglob("*")):
                rel = path.relative_to(folder).as_posix()
                if path.is_file() and rel != SSD_NAME:
                    zf.write(path, rel)
    return dest
