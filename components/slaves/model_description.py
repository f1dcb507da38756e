"""The modelDescription.xml of a slave: what pythonfmu's XML leaves out, added.

Exact start values (``repr``; pythonfmu writes 16 digits), parameter ranges
(``min``/``max``), units from the names' SI suffixes and their UnitDefinitions,
output dependencies (direct feedthrough) and InitialUnknowns, and a GUID derived
from the bundled code (so a build is reproducible).
"""
from __future__ import annotations

import uuid
from typing import Dict
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality

UNIT_SUFFIXES = {
    "_mps": "m/s", "_m": "m", "_rad": "rad", "_radps": "rad/s", "_N": "N", "_W": "W",
    "_norm": "1", "_s": "s", "_kg": "kg", "_kgm2": "kg.m2", "_m2": "m2", "_per_s": "1/s",
}


BASE_UNITS = {  # FMI 2.0 BaseUnit exponents of each unit used
    "m/s": {"m": 1, "s": -1}, "m": {"m": 1}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3}, "1": {}, "s": {"s": 1},
    "kg": {"kg": 1}, "kg.m2": {"kg": 1, "m": 2}, "m2": {"m": 2}, "1/s": {"s": -1},
}


def unit_of(name: str) -> str:
    """FMI unit of a port named with an SI suffix; dimensionless otherwise."""
    for suffix in sorted(UNIT_SUFFIXES, key=len, reverse=True):
        if name.endswith(suffix):
            return UNIT_SUFFIXES[suffix]
    return "1"


def number(x: float) -> str:
    """The shortest text that reads back as the same double (``repr``), without ``.0``
    for whole numbers (``1``, ``-2000``, ``0.4363323129985824``)."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def complete(slave, root: Element) -> Element:
    """``root`` (pythonfmu's XML of ``slave``) with the additions above."""
    bundle = (__package__ or "components").split(".")[0]
    root.set("guid", "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, f"cruisefmu:{bundle}:{slave.modelName}"))
    variables = root.find("ModelVariables")
    index = {}
    used = set()
    for i, sv in enumerate(variables, start=1):
        name = sv.get("name")
        index[name] = i
        real = sv[0]
        attrs = {}
        unit = slave.units.get(name)
        if unit is not None:
            attrs["unit"] = unit
            used.add(unit)
        low, high = slave.ranges.get(name, (None, None))
        if low is not None:
            attrs["min"] = number(low)
        if high is not None:
            attrs["max"] = number(high)
        if real.get("start") is not None:
            attrs["start"] = repr(float(getattr(slave, name)))
        real.attrib.clear()
        real.attrib.update(attrs)
    units = Element("UnitDefinitions")
    for unit in sorted(used):
        u = SubElement(units, "Unit", name=unit)
        if BASE_UNITS[unit]:
            SubElement(u, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[unit].items()})
    position = list(root).index(root.find("CoSimulation")) + 1
    root.insert(position, units)
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = SubElement(structure, "Outputs")
    initial = SubElement(structure, "InitialUnknowns")
    parameters = [index[v.name] for v in slave.vars.values()
                  if v.causality == Fmi2Causality.parameter]
    for name, deps in slave.dependencies().items():
        feed = sorted(index[d] for d in deps)
        SubElement(outputs, "Unknown", _unknown(index[name], feed, kind=True))
        # in initialization mode an output may depend on every parameter too
        SubElement(initial, "Unknown", _unknown(index[name], sorted(feed + parameters)))
    return root


def _unknown(index: int, dependencies: list, kind: bool = False) -> Dict[str, str]:
    attrs = {"index": str(index), "dependencies": " ".join(map(str, dependencies))}
    if kind and dependencies:
        attrs["dependenciesKind"] = " ".join("dependent" for _ in dependencies)
    return attrs
