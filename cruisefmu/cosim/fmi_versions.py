"""The FMI versions cruisefmu reads, in one place: every FMU's modelDescription.xml is
checked here before anything else reads it (``archive.check_fmu``, on the way to fmpy's
reader in ``system.read_fmu``, which every FMU goes through before it is unpacked), so
another version, or a model description without an
attribute its version requires, is one line naming the file, not fmpy's error about a
missing element. ``READABLE`` maps each version read to the check of what it requires; a
version the master learns to read (FMI 3.0) is added there.
"""
from __future__ import annotations

from xml.etree.ElementTree import Element

from ..errors import UserError


def _require(element: Element, attributes, where: str, label: str) -> None:
    for attribute in attributes:
        if not element.get(attribute):
            raise UserError(f"{label}: modelDescription.xml: {where} has no {attribute} "
                            "attribute (FMI 2.0 requires it)")


def _check_fmi2(root: Element, label: str) -> None:
    """The attributes FMI 2.0 requires that cruisefmu (and fmpy) read."""
    _require(root, ("modelName", "guid"), "<fmiModelDescription>", label)
    for kind in ("CoSimulation", "ModelExchange"):
        for element in root.iterfind(kind):
            _require(element, ("modelIdentifier",), f"<{kind}>", label)
    for k, variable in enumerate(root.iterfind("ModelVariables/ScalarVariable"), 1):
        name = variable.get("name")
        where = f"ScalarVariable {k}" + (f" ({name!r})" if name else "")
        _require(variable, ("name", "valueReference"), where, label)
        if not variable.get("valueReference").strip().isdigit():
            raise UserError(f"{label}: modelDescription.xml: {where}: valueReference "
                            f"{variable.get('valueReference')!r} is not a whole number >= 0")


READABLE = {"2.0": _check_fmi2}


def readable_text() -> str:
    return "FMI " + " and ".join(READABLE)


def check_version(root: Element, label: str) -> str:
    """The fmiVersion of a parsed modelDescription.xml, or a one-line UserError naming
    ``label`` (the FMU file) when it is not an FMI model description, not of a version
    cruisefmu reads, or lacks what its version requires."""
    if root.tag != "fmiModelDescription":
        raise UserError(f"{label}: modelDescription.xml is not an FMI model description (its "
                        f"root element is <{root.tag}>, expected <fmiModelDescription>)")
    version = root.get("fmiVersion")
    if version is None:
        raise UserError(f"{label}: modelDescription.xml has no fmiVersion attribute "
                        f"(cruisefmu reads {readable_text()})")
    if version not in READABLE:
        raise UserError(f"{label}: FMI {version} is not supported (cruisefmu reads "
                        f"{readable_text()})")
    READABLE[version](root, label)
    return version
