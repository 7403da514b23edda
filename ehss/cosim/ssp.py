"""Read an SSP 1.0 system structure (an SSD with its SSV files, a folder or a ``.ssp`` zip) into
plain data, and check it against the FMUs it names.

Everything read from disk is treated as hostile: XML goes through defusedxml (no DTDs, no
entities, no external references), zips are unpacked by ``safe_extract`` (no ``..`` or absolute
entry names, no links, bounded size, never a write outside the destination), with one budget for
everything a package expands to (its own zip and the FMU zips inside it, ``UnpackBudget``), file
references must stay inside the package, and only regular files are opened (a FIFO would
block). Every problem raises ``SspError`` with one sentence that names the file and what is
wrong in it.
"""

from __future__ import annotations

import math
import stat
import tempfile
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any
from xml.etree.ElementTree import Element, ParseError

import defusedxml.ElementTree as SafeET
from defusedxml import DefusedXmlException

from ehss.cosim.fmi_values import fmi_integer_problem

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
SSD_NAME = "SystemStructure.ssd"
OSP_ANNOTATION = "com.opensimulationplatform"
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")
MAX_UNPACKED_BYTES = 2 * 1024**3  # a package that unpacks to more than this is refused
MAX_ENTRIES = 20_000  # ... or to more entries than this (its FMUs' included)

Value = float | int | bool | str


class SspError(ValueError):
    """An SSP, SSD, SSV or FMU that cannot be used, with one sentence saying why."""


@dataclass(frozen=True)
class Connector:
    """A connector of a component: an FMU variable exposed in the SSD."""

    name: str
    kind: str  # one of KINDS
    type: str  # one of TYPES
    unit: str | None = None


@dataclass(frozen=True)
class Parameter:
    """One value of a parameter set (an ``ssv:Parameter``)."""

    name: str
    type: str  # one of TYPES
    value: Value
    unit: str | None = None


@dataclass(frozen=True)
class Component:
    """An FMU instance of the system; ``parameter_sets`` maps a set name to its values."""

    name: str
    source: str  # as written in the SSD: a path relative to the package root
    connectors: tuple[Connector, ...] = ()
    parameter_sets: dict[str, tuple[Parameter, ...]] = field(default_factory=dict)

    def connector(self, name: str) -> Connector | None:
        """The connector called ``name``, or None."""
        return next((c for c in self.connectors if c.name == name), None)


@dataclass(frozen=True)
class Connection:
    """A signal from ``start_element.start_connector`` to ``end_element.end_connector``."""

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str

    def __str__(self) -> str:
        return (
            f"{self.start_element}.{self.start_connector} -> "
            f"{self.end_element}.{self.end_connector}"
        )


@dataclass(frozen=True)
class System:
    """A system structure: components in SSD element order, connections, default experiment.

    ``root`` is the folder the component sources resolve against (the package root); it is
    None for a system built in memory before it is written.
    """

    name: str
    components: tuple[Component, ...]
    connections: tuple[Connection, ...] = ()
    start_time: float = 0.0
    stop_time: float | None = None
    step_size: float | None = None  # the OSP FixedStepAlgorithm baseStepSize
    root: Path | None = None

    def component(self, name: str) -> Component:
        """The component called ``name``."""
        for comp in self.components:
            if comp.name == name:
                return comp
        raise SspError(f"system '{self.name}' has no component '{name}'")

    def fmu_path(self, component: str) -> Path:
        """Where the FMU of ``component`` is on disk."""
        if self.root is None:
            raise SspError(f"system '{self.name}' was not read from disk: no FMU paths")
        return self.root / self.component(component).source

    def parameter_set_names(self) -> list[str]:
        """The names of the parameter sets bound anywhere in the system, in order of appearance."""
        names: list[str] = []
        for comp in self.components:
            names.extend(n for n in comp.parameter_sets if n not in names)
        return names


# -- safe file access -----------------------------------------------------------------------


def parse_xml(data: bytes, where: str) -> Element:
    """Parse XML with defusedxml: DTDs, entity declarations and external references refused."""
    try:
        return SafeET.fromstring(data, forbid_dtd=True)
    except DefusedXmlException as err:
        raise SspError(f"{where}: refused: the XML declares a DTD or entities ({err})") from None
    except ParseError as err:
        raise SspError(f"{where}: not well-formed XML ({err})") from None


def check_member_name(name: str, where: str) -> PurePosixPath:
    """A zip entry or package reference as a relative path that cannot leave its folder."""
    path = PurePosixPath(name.replace("\\", "/"))
    if name and not path.parts:
        raise SspError(f"{where}: refused: entry '{name}' names the folder itself, not a file")
    if not name or path.is_absolute() or name.startswith(("/", "\\")) or ":" in path.parts[0]:
        raise SspError(f"{where}: refused: entry '{name}' is an absolute path")
    if ".." in path.parts:
        raise SspError(f"{where}: refused: entry '{name}' points outside its folder ('..')")
    return path


class UnpackBudget:
    """What a package may still expand to, in bytes and entries, charged by every level of it
    (the package's zip and each FMU zip inside it) against one limit: MAX_UNPACKED_BYTES and
    MAX_ENTRIES when it is made. Sizes are the zip headers'; ``safe_extract`` refuses an entry
    that holds more than its header says, so what is written stays within the budget."""

    def __init__(self) -> None:
        self.limit_bytes, self.limit_entries = MAX_UNPACKED_BYTES, MAX_ENTRIES
        self.bytes, self.entries = MAX_UNPACKED_BYTES, MAX_ENTRIES

    def charge(self, infos: list[zipfile.ZipInfo], where: str) -> None:
        """Take ``infos``' entries and sizes from the budget; SspError when they exceed it."""
        size = sum(i.file_size for i in infos)
        if len(infos) > self.entries:
            raise SspError(
                f"{where}: refused: the package unpacks to more than {self.limit_entries} "
                "entries (its FMUs included)"
            )
        if size > self.bytes:
            raise SspError(
                f"{where}: refused: the package unpacks to more than {self.limit_bytes} bytes "
                "(its FMUs included)"
            )
        self.entries -= len(infos)
        self.bytes -= size

    def charge_zip(self, archive: Path, where: str) -> None:
        """Charge what the zip ``archive`` unpacks to (nothing if it is not a readable zip:
        whoever opens it then says so)."""
        try:
            with zipfile.ZipFile(archive) as zf:
                infos = zf.infolist()
        except (zipfile.BadZipFile, OSError):
            return
        self.charge(infos, where)


def safe_extract(archive: Path, dest: Path, budget: UnpackBudget | None = None) -> None:
    """Unpack the zip ``archive`` into ``dest``, refusing anything that could write elsewhere.

    Refused: entry names that are absolute or contain ``..``, symbolic links, an archive that
    is not a regular file, more entries or bytes than ``budget`` has left (default: a budget of
    its own, MAX_ENTRIES entries and MAX_UNPACKED_BYTES).
    """
    where = archive.name
    if not archive.is_file():
        raise SspError(f"{where}: not a regular file")
    try:
        zf = zipfile.ZipFile(archive)
    except (zipfile.BadZipFile, OSError) as err:
        raise SspError(f"{where}: not a readable zip file ({err})") from None
    with zf:
        infos = zf.infolist()
        (budget or UnpackBudget()).charge(infos, where)
        root = dest.resolve()
        for info in infos:
            rel = check_member_name(info.filename, where)
            if stat.S_ISLNK(info.external_attr >> 16):
                raise SspError(f"{where}: refused: entry '{info.filename}' is a symbolic link")
            target = (root / rel).resolve()
            if not target.is_relative_to(root):
                raise SspError(f"{where}: refused: entry '{info.filename}' leaves the folder")
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            with zf.open(info) as src, open(target, "wb") as out:
                remaining = info.file_size
                while chunk := src.read(1 << 20):
                    remaining -= len(chunk)
                    if remaining < 0:
                        raise SspError(
                            f"{where}: refused: entry '{info.filename}' is larger "
                            "than its header says"
                        )
                    out.write(chunk)


def _resolve_reference(root: Path, ref: str, where: str) -> Path:
    """A file named in an SSD (relative URI) as a path inside ``root``."""
    if "://" in ref or ref.startswith("file:"):
        raise SspError(f"{where}: refused: '{ref}' is not a path inside the package")
    rel = check_member_name(ref, where)
    target = (root / rel).resolve()
    if not target.is_relative_to(root.resolve()):
        raise SspError(f"{where}: refused: '{ref}' points outside the package")
    return target


# -- parsing ----------------------------------------------------------------------------------


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _local(el: Element) -> tuple[str | None, str]:
    """(namespace prefix, local name) of an element."""
    if el.tag.startswith("{"):
        uri, _, local = el.tag[1:].partition("}")
        prefix = next((p for p, u in NS.items() if u == uri), uri)
        return prefix, local
    return None, el.tag


def _float(text: str | None, what: str, where: str, default: float | None = None) -> float | None:
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        raise SspError(f"{where}: {what} = '{text}' is not a number") from None
    if not math.isfinite(value):
        raise SspError(f"{where}: {what} = '{text}' is not finite")
    return value


def _value(kind: str, text: str | None, what: str, where: str) -> Value:
    if text is None:
        raise SspError(f"{where}: {what} has no value attribute")
    if kind == "Real":
        value = _float(text, what, where)
        assert value is not None
        return value
    if kind in ("Integer", "Enumeration"):
        try:
            value = int(text)
        except ValueError:
            raise SspError(f"{where}: {what} = '{text}' is not an integer") from None
        problem = fmi_integer_problem(value)
        if problem is not None:
            raise SspError(f"{where}: {what} = '{text}' {problem}")
        return value
    if kind == "Boolean":
        if text not in ("true", "false", "1", "0"):
            raise SspError(f"{where}: {what} = '{text}' is not a boolean")
        return text in ("true", "1")
    return text


def _type_child(el: Element, what: str, where: str) -> tuple[str, str | None]:
    """The (type, unit) of a connector or parameter from its single ``ssc:``/``ssv:`` child."""
    typed = [c for c in el if _local(c)[1] in TYPES]
    if len(typed) != 1:
        raise SspError(f"{where}: {what} needs exactly one type child such as <ssc:Real/>")
    return _local(typed[0])[1], typed[0].get("unit") or None


def read_ssv(data: bytes, where: str) -> tuple[str, tuple[Parameter, ...]]:
    """Parse an ``ssv:ParameterSet`` document into (set name, parameters)."""
    return _parameter_set(parse_xml(data, where), where)


def _parameter_set(el: Element, where: str) -> tuple[str, tuple[Parameter, ...]]:
    if el.tag != _q("ssv", "ParameterSet"):
        raise SspError(f"{where}: expected an ssv:ParameterSet, found <{el.tag}>")
    name = el.get("name")
    if not name:
        raise SspError(f"{where}: the parameter set has no name")
    params: list[Parameter] = []
    for p in el.iterfind("ssv:Parameters/ssv:Parameter", NS):
        pname = p.get("name")
        if not pname:
            raise SspError(f"{where}: a parameter of set '{name}' has no name")
        if any(q.name == pname for q in params):
            raise SspError(f"{where}: parameter '{pname}' appears twice in set '{name}'")
        kind, unit = _type_child(p, f"parameter '{pname}'", where)
        child = next(c for c in p if _local(c)[1] == kind)
        params.append(Parameter(pname, kind, _value(kind, child.get("value"), pname, where), unit))
    return name, tuple(params)


def _connectors(el: Element, comp: str, where: str) -> tuple[Connector, ...]:
    out: list[Connector] = []
    for c in el.iterfind("ssd:Connectors/ssd:Connector", NS):
        name, kind = c.get("name"), c.get("kind")
        if not name:
            raise SspError(f"{where}: a connector of component '{comp}' has no name")
        if kind not in KINDS:
            raise SspError(
                f"{where}: connector {comp}.{name} has kind '{kind}' (not one of "
                f"{', '.join(KINDS)})"
            )
        if any(o.name == name for o in out):
            raise SspError(f"{where}: component '{comp}' declares connector '{name}' twice")
        ctype, unit = _type_child(c, f"connector {comp}.{name}", where)
        out.append(Connector(name, kind, ctype, unit))
    return tuple(out)


def _bindings(el: Element, comp: str, root: Path, where: str) -> dict[str, tuple[Parameter, ...]]:
    sets: dict[str, dict[str, Parameter]] = {}
    for b in el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        if b.get("prefix"):
            raise SspError(
                f"{where}: component '{comp}': parameter binding prefixes are not supported"
            )
        if b.find("ssd:ParameterMapping", NS) is not None:
            raise SspError(f"{where}: component '{comp}': parameter mappings are not supported")
        kind = b.get("type", "application/x-ssp-parameter-set")
        if kind != "application/x-ssp-parameter-set":
            raise SspError(
                f"{where}: component '{comp}': parameter binding type '{kind}' is not supported"
            )
        source, inline = b.get("source"), b.find("ssd:ParameterValues", NS)
        if (source is None) == (inline is None):
            raise SspError(
                f"{where}: component '{comp}': a parameter binding needs either a "
                "source or inline ssd:ParameterValues"
            )
        if source is not None:
            path = _resolve_reference(root, source, f"{where}, component '{comp}'")
            if not path.is_file():
                raise SspError(f"{where}: component '{comp}': parameter file '{source}' not found")
            name, params = read_ssv(path.read_bytes(), source)
        else:
            assert inline is not None
            sets_inline = list(inline)
            if len(sets_inline) != 1:
                raise SspError(
                    f"{where}: component '{comp}': ssd:ParameterValues must hold one "
                    "ssv:ParameterSet"
                )
            name, params = _parameter_set(sets_inline[0], f"{where}, component '{comp}'")
        merged = sets.setdefault(name, {})
        merged.update({p.name: p for p in params})  # a later binding overrides an earlier one
    return {name: tuple(values.values()) for name, values in sets.items()}


def _connections(system: Element, where: str) -> tuple[Connection, ...]:
    out: list[Connection] = []
    for c in system.iterfind("ssd:Connections/ssd:Connection", NS):
        ends = [c.get(a) for a in ("startElement", "startConnector", "endElement", "endConnector")]
        if not ends[1] or not ends[3]:
            raise SspError(f"{where}: a connection lacks startConnector or endConnector")
        if not ends[0] or not ends[2]:
            raise SspError(
                f"{where}: connection to a system-level connector "
                f"('{ends[1]}' -> '{ends[3]}') is not supported"
            )
        extra = [_local(x)[1] for x in c if _local(x)[1] != "Annotations"]
        if extra:
            raise SspError(
                f"{where}: connection {ends[0]}.{ends[1]} -> {ends[2]}.{ends[3]}: "
                f"{extra[0]} is not supported"
            )
        out.append(Connection(*ends))  # type: ignore[arg-type]
    return tuple(out)


def _experiment(root: Element, where: str) -> tuple[float, float | None, float | None]:
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is None:
        return 0.0, None, None
    start = _float(exp.get("startTime"), "startTime", where, 0.0)
    stop = _float(exp.get("stopTime"), "stopTime", where)
    step = None
    for ann in exp.iterfind("ssd:Annotations/ssc:Annotation", NS):
        if ann.get("type") != OSP_ANNOTATION:
            continue
        fixed = ann.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
        if fixed is not None:
            step = _float(fixed.get("baseStepSize"), "baseStepSize", where)
            if step is None or step <= 0.0:
                raise SspError(f"{where}: baseStepSize must be a positive number")
    assert start is not None
    if stop is not None and stop < start:
        raise SspError(f"{where}: stopTime {stop} is before startTime {start}")
    return start, stop, step


def parse_ssd(data: bytes, root: Path, where: str = SSD_NAME) -> System:
    """Parse SSD text; SSV files are read from ``root``. Structural checks only (no FMUs)."""
    doc = parse_xml(data, where)
    if doc.tag != _q("ssd", "SystemStructureDescription"):
        raise SspError(
            f"{where}: the root element is <{doc.tag}>, not an SSP 1.0 "
            "ssd:SystemStructureDescription"
        )
    systems = doc.findall("ssd:System", NS)
    if len(systems) != 1:
        raise SspError(f"{where}: expected one ssd:System, found {len(systems)}")
    sys_el = systems[0]
    components: list[Component] = []
    for el in sys_el.iterfind("ssd:Elements/*", NS):
        kind = _local(el)[1]
        if kind != "Component":
            raise SspError(f"{where}: element <{kind}> is not supported (only FMU components)")
        name, source = el.get("name"), el.get("source")
        if not name or not source:
            raise SspError(f"{where}: a component needs a name and a source")
        if any(c.name == name for c in components):
            raise SspError(f"{where}: two components are named '{name}'")
        ctype = el.get("type", "application/x-fmu-sharedlibrary")
        if ctype != "application/x-fmu-sharedlibrary":
            raise SspError(f"{where}: component '{name}' has type '{ctype}' (FMUs only)")
        _resolve_reference(root, source, f"{where}, component '{name}'")
        components.append(
            Component(name, source, _connectors(el, name, where), _bindings(el, name, root, where))
        )
    if not components:
        raise SspError(f"{where}: the system has no components")
    start, stop, step = _experiment(doc, where)
    system = System(
        name=doc.get("name") or sys_el.get("name") or "system",
        components=tuple(components),
        connections=_connections(sys_el, where),
        start_time=start,
        stop_time=stop,
        step_size=step,
        root=root,
    )
    check_structure(system, where)
    return system


def check_structure(system: System, where: str = SSD_NAME) -> None:
    """Connections join declared connectors output -> input of one type and unit, each input
    fed once; parameter sets are named alike across components."""
    fed: dict[tuple[str, str], Connection] = {}
    for con in system.connections:
        ends = []
        for elem, conn in (
            (con.start_element, con.start_connector),
            (con.end_element, con.end_connector),
        ):
            comp = next((c for c in system.components if c.name == elem), None)
            if comp is None:
                raise SspError(f"{where}: connection {con} names an unknown component '{elem}'")
            connector = comp.connector(conn)
            if connector is None:
                raise SspError(
                    f"{where}: connection {con}: component '{elem}' has no connector '{conn}'"
                )
            ends.append(connector)
        start, end = ends
        if start.kind not in ("output", "inout", "parameter", "calculatedParameter"):
            raise SspError(
                f"{where}: connection {con} starts at {start.kind} '{start.name}', not at an output"
            )
        if end.kind not in ("input", "inout"):
            raise SspError(
                f"{where}: connection {con} ends at {end.kind} '{end.name}', not at an input"
            )
        if start.type != end.type:
            raise SspError(
                f"{where}: connection {con} joins mismatched types {start.type} and {end.type}"
            )
        if start.unit and end.unit and start.unit != end.unit:
            raise SspError(
                f"{where}: connection {con} joins mismatched units '{start.unit}' and '{end.unit}'"
            )
        key = (con.end_element, con.end_connector)
        if key in fed:
            raise SspError(f"{where}: input {key[0]}.{key[1]} is fed twice ({fed[key]}; {con})")
        fed[key] = con


# -- reading from disk ------------------------------------------------------------------------


def read_ssd(path: Path) -> System:
    """Read ``SystemStructure.ssd`` (or the folder that holds it) with its SSV files.

    Structural checks only; ``check_fmus`` checks the system against its FMUs.
    """
    path = Path(path)
    ssd = path / SSD_NAME if path.is_dir() else path
    if not ssd.is_file():
        raise SspError(f"{path}: no {SSD_NAME} found")
    return parse_ssd(ssd.read_bytes(), ssd.parent.resolve(), ssd.name)


@contextmanager
def open_ssp(path: Path, check: bool = True) -> Iterator[System]:
    """The system of an SSP package (a ``.ssp`` zip or an unpacked folder), checked against its
    FMUs unless ``check`` is False. A zip is unpacked into a temporary folder (removed on exit)."""
    path = Path(path)
    if not path.exists():
        raise SspError(f"{path}: no such file or folder")
    if not (path.is_dir() or path.is_file()):
        raise SspError(f"{path}: not a regular file or a folder (a FIFO or a device?)")
    budget = UnpackBudget()
    if path.is_dir() or path.suffix == ".ssd":
        system = read_ssd(path)
        _charge_fmus(system, budget, path.name)
        if check:
            check_fmus(system)
        yield system
        return
    with tempfile.TemporaryDirectory(prefix="ehss_ssp_") as tmp:
        safe_extract(path, Path(tmp), budget)
        if not (Path(tmp) / SSD_NAME).is_file():
            raise SspError(f"{path.name}: no {SSD_NAME} at the root of the package")
        system = read_ssd(Path(tmp))
        _charge_fmus(system, budget, path.name)
        if check:
            check_fmus(system)
        yield system


def _charge_fmus(system: System, budget: UnpackBudget, where: str) -> None:
    """Charge ``budget`` with what each distinct FMU zip of ``system`` unpacks to (the master
    extracts each one once), so that a package and its FMUs share one limit."""
    seen: set[Path] = set()
    for comp in system.components:
        fmu = system.fmu_path(comp.name).resolve()
        if fmu not in seen and fmu.is_file():
            seen.add(fmu)
            budget.charge_zip(fmu, f"{where}: {comp.source}")


# -- checks against the FMUs --------------------------------------------------------------


def read_fmu_description(fmu: Path, where: str) -> Any:
    """fmpy's model description of an FMU (a zip or an unpacked folder), its XML first read
    with the hardened parser so that fmpy's lxml never sees a DTD or an entity."""
    from fmpy import read_model_description

    if fmu.is_dir():
        xml_path = fmu / "modelDescription.xml"
        if not xml_path.is_file():
            raise SspError(f"{where}: {fmu.name} has no modelDescription.xml")
        data = xml_path.read_bytes()
    elif not fmu.is_file():
        raise SspError(f"{where}: {fmu.name} is not a regular file or a folder")
    else:
        try:
            with zipfile.ZipFile(fmu) as zf:
                for info in zf.infolist():
                    check_member_name(info.filename, f"{where} ({fmu.name})")
                data = zf.read("modelDescription.xml")
        except KeyError:
            raise SspError(f"{where}: {fmu.name} has no modelDescription.xml") from None
        except (zipfile.BadZipFile, OSError) as err:
            raise SspError(f"{where}: {fmu.name} is not a readable FMU ({err})") from None
    parse_xml(data, f"{where}: {fmu.name}/modelDescription.xml")
    try:
        md = read_model_description(str(fmu))
    except Exception as err:
        raise SspError(f"{where}: {fmu.name}: invalid modelDescription.xml ({err})") from None
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise SspError(f"{where}: {fmu.name} is not an FMI 2.0 co-simulation FMU")
    return md


def variable_unit(var: Any) -> str | None:
    """The unit of an fmpy model variable (its own or its declared type's), or None."""
    unit = getattr(var, "unit", None)
    if not unit and getattr(var, "declaredType", None) is not None:
        unit = getattr(var.declaredType, "unit", None)
    return unit or None


_CAUSALITY_OF_KIND = {
    "input": ("input",),
    "output": ("output",),
    "inout": ("input", "output"),
    "parameter": ("parameter",),
    "calculatedParameter": ("calculatedParameter",),
}


def _compatible(ssp_type: str, fmi_type: str) -> bool:
    return ssp_type == fmi_type or (ssp_type == "Integer" and fmi_type == "Enumeration")


def check_fmus(system: System) -> dict[str, Any]:
    """Check every component against its FMU's modelDescription; returns them by component.

    Checked: the FMU exists and is FMI 2.0 co-simulation; every connector is a variable of
    that name, causality, type and unit; every connection joins variables of one unit; every
    parameter value names a settable variable of its type and unit.
    """
    descriptions: dict[str, Any] = {}
    variables: dict[str, dict[str, Any]] = {}
    for comp in system.components:
        where = f"component '{comp.name}'"
        fmu = system.fmu_path(comp.name)
        if not fmu.exists():
            raise SspError(f"{where}: FMU '{comp.source}' not found in the package")
        md = read_fmu_description(fmu, where)
        descriptions[comp.name] = md
        by_name = {v.name: v for v in md.modelVariables}
        variables[comp.name] = by_name
        for con in comp.connectors:
            var = by_name.get(con.name)
            if var is None:
                raise SspError(f"{where}: connector '{con.name}' is not a variable of {fmu.name}")
            if var.causality not in _CAUSALITY_OF_KIND[con.kind]:
                raise SspError(
                    f"{where}: connector '{con.name}' is declared {con.kind} but is "
                    f"{var.causality} in {fmu.name}"
                )
            if not _compatible(con.type, var.type):
                raise SspError(
                    f"{where}: connector '{con.name}' is declared {con.type} but is "
                    f"{var.type} in {fmu.name}"
                )
            unit = variable_unit(var)
            if con.unit and unit and con.unit != unit:
                raise SspError(
                    f"{where}: connector '{con.name}' is declared in '{con.unit}' but "
                    f"{fmu.name} has it in '{unit}'"
                )
        for set_name, params in comp.parameter_sets.items():
            for p in params:
                what = f"{where}: parameter set '{set_name}'"
                var = by_name.get(p.name)
                if var is None:
                    raise SspError(f"{what} sets '{p.name}', which is not a variable of {fmu.name}")
                if var.causality not in ("parameter", "input") or var.variability == "constant":
                    raise SspError(
                        f"{what} sets '{p.name}', a {var.variability} "
                        f"{var.causality} of {fmu.name} that cannot be set"
                    )
                if not _compatible(p.type, var.type):
                    raise SspError(
                        f"{what} gives '{p.name}' a {p.type} value, but it is "
                        f"{var.type} in {fmu.name}"
                    )
                unit = variable_unit(var)
                if p.unit and unit and p.unit != unit:
                    raise SspError(
                        f"{what} gives '{p.name}' in '{p.unit}', but {fmu.name} has it in '{unit}'"
                    )
    for con in system.connections:
        start = variables[con.start_element][con.start_connector]
        end = variables[con.end_element][con.end_connector]
        su, eu = variable_unit(start), variable_unit(end)
        if su and eu and su != eu:
            raise SspError(f"connection {con} joins mismatched units '{su}' and '{eu}'")
    return descriptions
