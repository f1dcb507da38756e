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
from typing import Dict
from xml.etree.ElementTree import Element, SubElement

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
    return "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, f"cruisefmu:fmi3:{bundle}:{model_name}")


def fmi3_xml(slave, fmi2: Element) -> Element:
    """The FMI 3.0 model description of ``slave`` (instantiated with fmi_version "3.0")
    from its FMI 2.0 one, ``fmi2``."""
    root = Element("fmiModelDescription", {"fmiVersion": "3.0"})
    for key in HEADER:
        if fmi2.get(key) is not None:
            root.set(key, fmi2.get(key))
        if key == "modelName":
            root.set("instantiationToken", instantiation_token(slave.modelName))
    identifier = fmi2.find("CoSimulation").get("modelIdentifier")
    SubElement(root, "ModelExchange", {"modelIdentifier": identifier, **MODEL_EXCHANGE3})
    SubElement(root, "CoSimulation", {"modelIdentifier": identifier, **CO_SIMULATION3})
    for name in ("UnitDefinitions", "LogCategories", "DefaultExperiment"):
        element = fmi2.find(name)
        if element is not None:
            root.append(element)
    _define_seconds(root.find("UnitDefinitions"))
    for category in root.iterfind("LogCategories/Category"):
        text = category.get("description")
        if text:
            category.set("description", text.replace("fmi2", "fmi3"))
    vr_of = _variables(slave, fmi2, SubElement(root, "ModelVariables"))
    _structure(slave, fmi2.find("ModelStructure"), SubElement(root, "ModelStructure"), vr_of)
    return root


def _define_seconds(units: Element) -> None:
    """The unit of ``time``, s, among the units (sorted by name, as FMI 2.0's are)."""
    names = [u.get("name") for u in units]
    if "s" not in names:
        unit = Element("Unit", {"name": "s"})
        SubElement(unit, "BaseUnit", {"s": "1"})
        units.insert(sum(1 for n in names if n < "s"), unit)


def _variables(slave, fmi2: Element, out: Element) -> Dict[int, str]:
    """The Float64 variables into ``out``; FMI 2.0 index (1-based) -> value reference."""
    extras = slave.fmi3_variables()
    vr_of = {}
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
    for index, sv in enumerate(fmi2.find("ModelVariables"), start=1):
        vr_of[index] = sv.get("valueReference")
    for sv in fmi2.find("ModelVariables"):
        real = sv.find("Real")
        attrs = {key: sv.get(key) for key in VARIABLE if sv.get(key) is not None}
        attrs.update({key: real.get(key) for key in REAL if real.get(key) is not None})
        if real.get("derivative") is not None:
            attrs["derivative"] = vr_of[int(real.get("derivative"))]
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


def _structure(slave, fmi2: Element, out: Element, vr_of: Dict[int, str]) -> None:
    """Outputs, state derivatives and initial unknowns as FMI 2.0 lists them, then the
    event indicators, every reference a value reference."""
    for list_name, element in (
        ("Outputs", "Output"),
        ("Derivatives", "ContinuousStateDerivative"),
        ("InitialUnknowns", "InitialUnknown"),
    ):
        for unknown in fmi2.iterfind(f"{list_name}/Unknown"):
            attrs = {"valueReference": vr_of[int(unknown.get("index"))]}
            deps = unknown.get("dependencies", "").split()
            attrs["dependencies"] = " ".join(vr_of[int(i)] for i in deps)
            if unknown.get("dependenciesKind") is not None:
                attrs["dependenciesKind"] = unknown.get("dependenciesKind")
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
