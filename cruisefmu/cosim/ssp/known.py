"""The elements an SSP 1.0 file may hold, and a parse that keeps each element's line.

``parse(data)`` builds an ElementTree with ``xml.parsers.expat`` directly (ElementTree
keeps no positions) and returns the line of every element; ``check(root, lines, where)``
refuses, with one line naming it and its line, every element that is not where SSP 1.0
puts it (``<ssd:Frobnicate>`` in a ``<System>``, a typo, another namespace). What is
inside an ``<ssc:Annotation>`` belongs to the tool that wrote it and is not checked,
except in cruisefmu's own annotation. Elements that SSP defines but cruisefmu does not
run (sub-systems, signal dictionaries, ...) pass here and are refused by the reader
with their own message.
"""

from __future__ import annotations

from xml.etree import ElementTree as ET
from xml.parsers import expat

from ...errors import UserError
from .schema import ANNOTATION_TYPE, NS

_PREFIX = {uri: prefix for prefix, uri in NS.items()}
_TYPES = {"Real", "Integer", "Boolean", "String", "Enumeration", "Binary"}
_GEOMETRY = {"ElementGeometry", "ConnectorGeometry", "ConnectionGeometry", "SystemGeometry"}

# parent (local name) -> the children (local names) SSP 1.0 allows in it
CHILDREN = {
    "SystemStructureDescription": {
        "System",
        "Enumerations",
        "Units",
        "DefaultExperiment",
        "Annotations",
    },
    "System": {
        "Connectors",
        "ElementGeometry",
        "ParameterBindings",
        "Elements",
        "Connections",
        "SignalDictionaries",
        "SystemGeometry",
        "GraphicalElements",
        "Annotations",
    },
    "Elements": {"Component", "SignalDictionaryReference", "System"},
    "Component": {"Connectors", "ElementGeometry", "ParameterBindings", "Annotations"},
    "SignalDictionaryReference": {"Connectors", "ElementGeometry", "Annotations"},
    "Connectors": {"Connector"},
    "Connector": _TYPES | {"ConnectorGeometry", "Annotations"},
    "ParameterBindings": {"ParameterBinding"},
    "ParameterBinding": {"ParameterValues", "ParameterMapping", "Annotations"},
    "ParameterValues": {"ParameterSet"},
    "ParameterSet": {"Enumerations", "Units", "Parameters", "Annotations"},
    "Parameters": {"Parameter"},
    "Parameter": _TYPES | {"Annotations"},
    "Connections": {"Connection"},
    "Connection": {
        "LinearTransformation",
        "BooleanMappingTransformation",
        "IntegerMappingTransformation",
        "EnumerationMappingTransformation",
        "ConnectionGeometry",
        "Annotations",
    },
    "BooleanMappingTransformation": {"MapEntry"},
    "IntegerMappingTransformation": {"MapEntry"},
    "EnumerationMappingTransformation": {"MapEntry"},
    "SignalDictionaries": {"SignalDictionary"},
    "SignalDictionary": {"DictionaryEntry", "Annotations"},
    "DictionaryEntry": _TYPES | {"Annotations"},
    "Units": {"Unit"},
    "Unit": {"BaseUnit", "Annotations"},
    "Enumerations": {"Enumeration"},
    "Enumeration": {"Item", "Annotations"},
    "GraphicalElements": {"Note"},
    "DefaultExperiment": {"Annotations"},
    "Annotations": {"Annotation"},
    **{
        leaf: set()
        for leaf in _TYPES - {"Enumeration"}
        | _GEOMETRY
        | {"LinearTransformation", "MapEntry", "BaseUnit", "Item", "Note"}
    },
}
# not looked into: their content is another schema's, and the reader refuses them anyway
OPAQUE = {"ParameterMapping"}
# cruisefmu's own annotation (cruisefmu/cosim/ssp/write.py writes it)
OWN = {
    "Annotation": {"Master", "References"},
    "References": {"Reference"},
    "Master": {"Option"},
    "Option": set(),
    "Reference": set(),
}


def parse(data: bytes) -> tuple[ET.Element, dict]:
    """The document as an ElementTree root and {element: line (1-based)}; ``ET.ParseError``
    (with its line) if it is not well-formed XML."""
    builder = ET.TreeBuilder()
    lines: dict = {}
    parser = expat.ParserCreate(namespace_separator="}")

    def name(raw: str) -> str:
        return "{" + raw if "}" in raw else raw

    def start(tag, attrs):
        element = builder.start(name(tag), {name(k): v for k, v in attrs.items()})
        lines[element] = parser.CurrentLineNumber

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: builder.end(name(tag))
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        error = ET.ParseError(
            f"{expat.errors.messages[exc.code]}: line {exc.lineno}, column {exc.offset}"
        )
        error.code, error.position = exc.code, (exc.lineno, exc.offset)
        raise error from None
    return builder.close(), lines


def shown(tag: str) -> str:
    """``ssd:System`` for a tag of an SSP namespace, else the tag as written."""
    if tag.startswith("{"):
        uri, local = tag[1:].split("}", 1)
        return f"{_PREFIX[uri]}:{local}" if uri in _PREFIX else tag
    return tag


def local(tag: str) -> str:
    return tag.split("}", 1)[-1]


def check(root: ET.Element, lines: dict, where: str) -> None:
    """A UserError naming the first element (and its line) SSP 1.0 does not allow where
    it stands; ``where`` names the file."""
    ssp = {NS["ssd"], NS["ssc"], NS["ssv"]}

    def walk(element: ET.Element, allowed: dict, own: bool) -> None:
        parent = local(element.tag)
        for child in element:
            tag = child.tag
            uri = tag[1:].split("}", 1)[0] if tag.startswith("{") else ""
            name = local(tag)
            known = (uri == NS["cf"]) if own else (uri in ssp)
            if not known or name not in allowed.get(parent, ()):
                expected = sorted(allowed.get(parent, ()))
                raise UserError(
                    f"{where}: line {lines.get(child, '?')}: unknown element <{shown(tag)}> in "
                    f"<{shown(element.tag)}> (expected "
                    + (f"one of {', '.join(expected)}" if expected else "no elements in it")
                    + "; docs/scenarios.md lists what cruisefmu reads)"
                )
            if name == "Annotation" and not own:
                if child.get("type") == ANNOTATION_TYPE:
                    walk(child, OWN, True)
                continue  # another tool's annotation: its content is that tool's
            if name not in OPAQUE:
                walk(child, allowed, own)

    walk(root, CHILDREN, False)
