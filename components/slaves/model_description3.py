"""The FMI 3.0 modelDescription.xml and terminalsAndIcons.xml of a slave.

The FMI 3.0 model description is the FMI 2.0 one (``model_description.complete``: exact
start values, ranges, units, dependencies) written in FMI 3.0's terms, so every start
value, range, unit and description is the FMI 2.0 twin's text and every variable keeps its
value reference:

* ``ScalarVariable``/``Real`` -> ``Float64`` (its attributes; ``derivative`` names the
  state by value reference);
* ``time`` (the independent variable) first, the event indicators' variables last
  (``fmi3_variables``);
* ModelStructure: ``Output``, ``ContinuousStateDerivative``, ``InitialUnknown`` from
  Outputs, Derivatives and InitialUnknowns (indices become value references), and one
  ``EventIndicator`` per indicator with its dependencies (``indicator_dependencies``);
* the interfaces' FMI 3.0 capabilities (``MODEL_EXCHANGE3``, ``CO_SIMULATION3``): no early
  return from fmi3DoStep, no event mode in Co-Simulation, no intermediate update;
* ``instantiationToken`` derived from the bundled code, as the GUID is, and not the same.
"""

from __future__ import annotations

import uuid
from xml.etree.ElementTree import Element, SubElement

from .model_description import child

MODEL_EXCHANGE3 = {
    "needsExecutionTool": "false",
    "canBeInstantiatedOnlyOncePerProcess": "false",
    "canGetAndSetFMUState": "true",
    "canSerializeFMUState": "true",
    "providesDirectionalDerivatives": "false",
    "providesAdjointDerivatives": "false",
    "providesPerElementDependencies": "false",
    "needsCompletedIntegratorStep": "false",
    "providesEvaluateDiscreteStates": "false",
}
CO_SIMULATION3 = {
    "needsExecutionTool": "false",
    "canBeInstantiatedOnlyOncePerProcess": "false",
    "canGetAndSetFMUState": "true",
    "canSerializeFMUState": "true",
    "providesDirectionalDerivatives": "false",
    "providesAdjointDerivatives": "false",
    "providesPerElementDependencies": "false",
    "canHandleVariableCommunicationStepSize": "true",
    "maxOutputDerivativeOrder": "0",
    "providesIntermediateUpdate": "false",
    "mightReturnEarlyFromDoStep": "false",
    "canReturnEarlyAfterIntermediateUpdate": "false",
    "hasEventMode": "false",
    "providesEvaluateDiscreteStates": "false",
}
HEADER = (
    "modelName",
    "description",
    "author",
    "version",
    "copyright",
    "license",
    "generationTool",
    "generationDateAndTime",
    "variableNamingConvention",
)
VARIABLE = ("name", "valueReference", "description", "causality", "variability", "initial")
REAL = ("unit", "min", "max", "start")


def instantiation_token(model_name: str) -> str:
    """The instantiation token of the FMI 3.0 build of ``model_name`` with this code."""
    bundle = (__package__ or "components").split(".")[0]
    token = uuid.uuid5(uuid.NAMESPACE_URL, f"cruisefmu:fmi3:{bundle}:{model_name}")
    return f"{{{token}}}"


def fmi3_xml(slave, fmi2: Element) -> Element:
    """The FMI 3.0 model description of ``slave`` (instantiated with fmi_version "3.0")
    from its FMI 2.0 one, ``fmi2``."""
    root = Element("fmiModelDescription", {"fmiVersion": "3.0"})
    for key in HEADER:
        value = fmi2.get(key)
        if value is not None:
            root.set(key, value)
        if key == "modelName":
            root.set("instantiationToken", instantiation_token(slave.modelName))
    identifier = child(fmi2, "CoSimulation").attrib["modelIdentifier"]
    SubElement(root, "ModelExchange", {"modelIdentifier": identifier, **MODEL_EXCHANGE3})
    SubElement(root, "CoSimulation", {"modelIdentifier": identifier, **CO_SIMULATION3})
    for name in ("UnitDefinitions", "LogCategories", "DefaultExperiment"):
        element = fmi2.find(name)
        if element is not None:
            root.append(element)
    _define_seconds(child(root, "UnitDefinitions"))
    for category in root.iterfind("LogCategories/Category"):
        text = category.get("description")
        if text:
            category.set("description", text.replace("fmi2", "fmi3"))
    vr_of = _variables(slave, fmi2, SubElement(root, "ModelVariables"))
    _structure(slave, child(fmi2, "ModelStructure"), SubElement(root, "ModelStructure"), vr_of)
    return root


def _define_seconds(units: Element) -> None:
    """The unit of ``time``, s, among the units (sorted by name, as FMI 2.0's are)."""
    names = [u.attrib["name"] for u in units]
    if "s" not in names:
        unit = Element("Unit", {"name": "s"})
        SubElement(unit, "BaseUnit", {"s": "1"})
        units.insert(sum(1 for n in names if n < "s"), unit)


def _variables(slave, fmi2: Element, out: Element) -> dict[int, str]:
    """The Float64 variables into ``out``; FMI 2.0 index (1-based) -> value reference."""
    extras = slave.fmi3_variables()
    vr_of: dict[int, str] = {}
    for vr, extra in extras.items():
        if extra.causality == "independent":
            attrs = {
                "name": extra.name,
                "valueReference": str(vr),
                "description": extra.description,
                "causality": "independent",
                "variability": "continuous",
                "unit": extra.unit,
            }
            SubElement(out, "Float64", attrs)
    variables = child(fmi2, "ModelVariables")
    for index, sv in enumerate(variables, start=1):
        vr_of[index] = sv.attrib["valueReference"]
    for sv in variables:
        real = child(sv, "Real")
        attrs = {key: sv.attrib[key] for key in VARIABLE if key in sv.attrib}
        attrs.update({key: real.attrib[key] for key in REAL if key in real.attrib})
        derivative = real.get("derivative")
        if derivative is not None:
            attrs["derivative"] = vr_of[int(derivative)]
        SubElement(out, "Float64", attrs)
    for vr, extra in extras.items():
        if extra.causality == "local":
            SubElement(
                out,
                "Float64",
                {
                    "name": extra.name,
                    "valueReference": str(vr),
                    "description": extra.description,
                    "causality": "local",
                    "variability": "continuous",
                    "initial": "calculated",
                },
            )
    return vr_of


def _structure(slave, fmi2: Element, out: Element, vr_of: dict[int, str]) -> None:
    """Outputs, state derivatives and initial unknowns as FMI 2.0 lists them, then the
    event indicators, every reference a value reference."""
    for list_name, element in (
        ("Outputs", "Output"),
        ("Derivatives", "ContinuousStateDerivative"),
        ("InitialUnknowns", "InitialUnknown"),
    ):
        for unknown in fmi2.iterfind(f"{list_name}/Unknown"):
            attrs = {"valueReference": vr_of[int(unknown.attrib["index"])]}
            deps = unknown.get("dependencies", "").split()
            attrs["dependencies"] = " ".join(vr_of[int(i)] for i in deps)
            kind = unknown.get("dependenciesKind")
            if kind is not None:
                attrs["dependenciesKind"] = kind
            SubElement(out, element, attrs)
    vr = {v.name: v.value_reference for v in slave.vars.values()}
    vr.update({extra.name: i for i, extra in slave.fmi3_variables().items()})
    needs = slave.indicator_dependencies()
    for name in slave.indicator_names:
        deps = sorted(vr[d] for d in needs[name])
        attrs = {"valueReference": str(vr[name]), "dependencies": " ".join(map(str, deps))}
        if deps:
            attrs["dependenciesKind"] = " ".join("dependent" for _ in deps)
        SubElement(out, "EventIndicator", attrs)


def terminals_xml(slave) -> Element:
    """terminalsAndIcons.xml: the slave's ``terminals`` (name, description, ports), each a
    bus whose members are its ports by name, so hosts that draw blocks can wire them."""
    root = Element("fmiTerminalsAndIcons", {"fmiVersion": "3.0"})
    terminals = SubElement(root, "Terminals")
    for name, description, ports in slave.terminals:
        terminal = SubElement(
            terminals, "Terminal", {"name": name, "matchingRule": "bus", "description": description}
        )
        for port in ports:
            SubElement(
                terminal,
                "TerminalMemberVariable",
                {"variableName": port, "memberName": port, "variableKind": "signal"},
            )
    return root
