"""Complete pythonfmu's model description: units, InitialUnknowns and a GUID derived from content.

pythonfmu's ``to_xml()`` writes neither ``unit`` attributes nor UnitDefinitions, and no
InitialUnknowns for outputs whose initial value is calculated, and a random GUID at each build.
``complete_model_description`` fixes all three on the element tree the builder writes, so the
FMU passes ``fmpy validate`` and its GUID changes only when its interface does.
"""

from __future__ import annotations

import hashlib
import math
import uuid
from xml.etree.ElementTree import Element, SubElement, tostring

# SI base-unit exponents (kg, m, s, A, rad) of the units our variables use; a unit with a
# fractional exponent (k_t's Pa^-1/2) or none (dimensionless "1") is declared without BaseUnit.
BASE_UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "rad/s3": {"rad": 1, "s": -3},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "kg.m2": {"kg": 1, "m": 2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "m3": {"m": 3},
    "m3/rad": {"m": 3, "rad": -1},
    "m3/s": {"m": 3, "s": -1},
    "m3/(s.Pa)": {"kg": -1, "m": 4, "s": 1},
    "m3/(s.Pa2)": {"kg": -2, "m": 5, "s": 3},
    "s/rad": {"s": 1, "rad": -1},
    "1/s": {"s": -1},
}

GUID_NAMESPACE = uuid.UUID("5b0f4a6e-6c1e-4d0e-9a59-0d1c0e5ea1b2")

# children of fmiModelDescription in the order of the FMI 2.0 schema
_SCHEMA_ORDER = (
    "ModelExchange",
    "CoSimulation",
    "UnitDefinitions",
    "TypeDefinitions",
    "LogCategories",
    "DefaultExperiment",
    "VendorAnnotations",
    "ModelVariables",
    "ModelStructure",
)


def complete_model_description(
    root: Element, units: dict[str, str], ranges: dict[str, tuple[float, float]] | None = None
) -> Element:
    """Add ``unit`` attributes (``units`` maps variable name to unit), ``min``/``max`` of the
    inputs in ``ranges``, UnitDefinitions and InitialUnknowns, and set a GUID that is a hash of
    everything else."""
    ranges = ranges or {}
    used: list[str] = []
    for index, var in enumerate(root.iter("ScalarVariable"), start=1):
        var.set("index", str(index))  # scratch: removed below
        unit = units.get(var.get("name", ""))
        real = var.find("Real")
        if unit and real is not None:
            real.set("unit", unit)
            if unit not in used:
                used.append(unit)
        lo, hi = ranges.get(var.get("name", ""), (-math.inf, math.inf))
        if real is not None and math.isfinite(lo):
            real.set("min", f"{lo:.16g}")
        if real is not None and math.isfinite(hi):
            real.set("max", f"{hi:.16g}")
    if used:
        definitions = Element("UnitDefinitions")
        for name in used:
            unit_el = SubElement(definitions, "Unit", {"name": name})
            exponents = BASE_UNITS.get(name)
            if exponents:
                SubElement(unit_el, "BaseUnit", {k: str(v) for k, v in exponents.items()})
        root.append(definitions)

    structure = root.find("ModelStructure")
    if structure is None:
        structure = SubElement(root, "ModelStructure")
    outputs = [
        v.get("index")
        for v in root.iter("ScalarVariable")
        if v.get("causality") == "output" and v.get("initial") in (None, "approx", "calculated")
    ]
    if outputs and structure.find("InitialUnknowns") is None:
        initial = SubElement(structure, "InitialUnknowns")
        for index in outputs:
            SubElement(initial, "Unknown", {"index": index})
    for var in root.iter("ScalarVariable"):
        del var.attrib["index"]

    children = sorted(root, key=lambda el: _SCHEMA_ORDER.index(el.tag))
    for child in list(root):
        root.remove(child)
    root.extend(children)

    root.attrib.pop("generationDateAndTime", None)
    root.set("guid", "{00000000-0000-0000-0000-000000000000}")
    digest = hashlib.sha256(tostring(root)).hexdigest()
    root.set("guid", "{" + str(uuid.uuid5(GUID_NAMESPACE, digest)) + "}")
    return root
