"""The modelDescription.xml of a slave: what pythonfmu's XML leaves out, added.

Exact start values (``repr``; pythonfmu writes 16 digits), parameter ranges
(``min``/``max``), units from the names' SI suffixes and their UnitDefinitions,
output dependencies (direct feedthrough and the continuous states), the continuous
states' ``derivative`` attributes and ``Derivatives``, complete InitialUnknowns, the
``ModelExchange`` element and ``numberOfEventIndicators`` (when the binary offers Model
Exchange), and a GUID derived from the bundled code (so a build is reproducible).
"""

from __future__ import annotations

import uuid
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality

UNIT_SUFFIXES = {
    "_mps": "m/s",
    "_m": "m",
    "_rad": "rad",
    "_radps": "rad/s",
    "_N": "N",
    "_W": "W",
    "_norm": "1",
    "_s": "s",
    "_kg": "kg",
    "_kgm2": "kg.m2",
    "_m2": "m2",
    "_per_s": "1/s",
    "_rad_s": "rad.s",
    "_rad_s2": "rad.s2",
}


BASE_UNITS = {  # FMI 2.0 BaseUnit exponents of each unit used
    "m/s": {"m": 1, "s": -1},
    "m": {"m": 1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
    "1": {},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "m2": {"m": 2},
    "1/s": {"s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s2": {"rad": 1, "s": -2},
    "rad.s": {"rad": 1, "s": 1},
    "rad.s2": {"rad": 1, "s": 2},
}
# the Model Exchange capabilities (the CoSimulation element's come from pythonfmu's options)
MODEL_EXCHANGE = {
    "needsExecutionTool": "false",
    "completedIntegratorStepNotNeeded": "true",
    "canBeInstantiatedOnlyOncePerProcess": "false",
    "canNotUseMemoryManagementFunctions": "true",
    "canGetAndSetFMUstate": "true",
    "canSerializeFMUstate": "true",
    "providesDirectionalDerivative": "false",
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


def child(element: Element, path: str) -> Element:
    """The element at ``path`` under ``element``, one that a model description always has."""
    found = element.find(path)
    if found is None:
        raise ValueError(f"no {path} in the {element.tag} element")
    return found


def complete(slave, root: Element, model_exchange: bool = True) -> Element:
    """``root`` (pythonfmu's XML of ``slave``) with the additions above."""
    bundle = (__package__ or "components").split(".")[0]
    guid = uuid.uuid5(uuid.NAMESPACE_URL, f"cruisefmu:{bundle}:{slave.modelName}")
    root.set("guid", f"{{{guid}}}")
    variables = child(root, "ModelVariables")
    index = {}
    used = set()
    derivative_of = {s.derivative: s.name for s in slave.states}
    for i, sv in enumerate(variables, start=1):
        name = sv.attrib["name"]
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
        if name in derivative_of:
            attrs["derivative"] = str(index[derivative_of[name]])
        real.attrib.clear()
        real.attrib.update(attrs)
    units = Element("UnitDefinitions")
    for unit in sorted(used):
        u = SubElement(units, "Unit", name=unit)
        if BASE_UNITS[unit]:
            SubElement(u, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[unit].items()})
    cosimulation = child(root, "CoSimulation")
    position = list(root).index(cosimulation) + 1
    root.insert(position, units)
    if model_exchange:  # before CoSimulation (the schema's order)
        root.insert(
            position - 1,
            Element(
                "ModelExchange",
                {"modelIdentifier": cosimulation.attrib["modelIdentifier"], **MODEL_EXCHANGE},
            ),
        )
        root.set("numberOfEventIndicators", str(len(slave.indicator_names)))
    _structure(slave, child(root, "ModelStructure"), index)
    return root


def _structure(slave, structure: Element, index: dict[str, int]) -> None:
    """Outputs (on inputs and states), Derivatives (on states and inputs) and the
    InitialUnknowns: every output, state and derivative, on the inputs and all parameters."""
    for child in list(structure):
        structure.remove(child)
    outputs = SubElement(structure, "Outputs")
    parameters = [
        index[v.name] for v in slave.vars.values() if v.causality == Fmi2Causality.parameter
    ]
    initial = {}
    for name, deps in slave.dependencies().items():
        states = slave.state_dependencies.get(name, ())
        SubElement(
            outputs,
            "Unknown",
            _unknown(index[name], sorted(index[d] for d in (*deps, *states)), kind=True),
        )
        # in initialization mode an output may depend on every parameter too
        initial[index[name]] = sorted(index[d] for d in deps) + parameters
    if slave.states:
        derivatives = SubElement(structure, "Derivatives")
        needs = slave.derivative_dependencies()
        for state in slave.states:
            deps = needs[state.name]
            SubElement(
                derivatives,
                "Unknown",
                _unknown(index[state.derivative], sorted(index[d] for d in deps), kind=True),
            )
            inputs = [index[d] for d in deps if d not in {s.name for s in slave.states}]
            initial[index[state.derivative]] = inputs + parameters
            initial.setdefault(index[state.name], list(parameters))
    unknowns = SubElement(structure, "InitialUnknowns")
    for i in sorted(initial):
        SubElement(unknowns, "Unknown", _unknown(i, sorted(set(initial[i]))))


def _unknown(index: int, dependencies: list, kind: bool = False) -> dict[str, str]:
    attrs = {"index": str(index), "dependencies": " ".join(map(str, dependencies))}
    if kind and dependencies:
        attrs["dependenciesKind"] = " ".join("dependent" for _ in dependencies)
    return attrs
