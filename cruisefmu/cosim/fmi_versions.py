"""The FMI versions cruisefmu reads, in one place: every FMU's modelDescription.xml is
checked here before anything else reads it (``archive.check_fmu``, on the way to fmpy's
reader in ``system.read_fmu``, which every FMU goes through before it is unpacked), so
another version, or a model description without an
attribute its version requires, is one line naming the file, not fmpy's error about a
missing element. ``READABLE`` maps each version read (FMI 2.0 and, issue 29, FMI 3.0) to
the check of what it requires.
"""

from __future__ import annotations

from xml.etree.ElementTree import Element

from ..errors import UserError


def _require(element: Element, attributes, where: str, label: str, version: str) -> None:
    for attribute in attributes:
        if not element.get(attribute):
            raise UserError(
                f"{label}: modelDescription.xml: {where} has no {attribute} "
                f"attribute (FMI {version} requires it)"
            )


def _check(root: Element, label: str, version: str, token: str, variables: str) -> None:
    """The attributes FMI ``version`` requires that cruisefmu (and fmpy) read: the model's
    name and ``token`` (guid, instantiationToken), each interface's modelIdentifier, each
    variable's (the elements ``variables`` finds) name and valueReference."""
    _require(root, ("modelName", token), "<fmiModelDescription>", label, version)
    for kind in ("CoSimulation", "ModelExchange"):
        for element in root.iterfind(kind):
            _require(element, ("modelIdentifier",), f"<{kind}>", label, version)
    for k, variable in enumerate(root.iterfind(variables), 1):
        name = variable.get("name")
        where = f"{variable.tag} {k}" + (f" ({name!r})" if name else "")
        _require(variable, ("name", "valueReference"), where, label, version)
        if not variable.attrib["valueReference"].strip().isdigit():  # _require: it is there
            raise UserError(
                f"{label}: modelDescription.xml: {where}: valueReference "
                f"{variable.get('valueReference')!r} is not a whole number >= 0"
            )


def _check_fmi2(root: Element, label: str) -> None:
    _check(root, label, "2.0", "guid", "ModelVariables/ScalarVariable")


def _check_fmi3(root: Element, label: str) -> None:
    _check(root, label, "3.0", "instantiationToken", "ModelVariables/*")


READABLE = {"2.0": _check_fmi2, "3.0": _check_fmi3}


def readable_text() -> str:
    return "FMI " + " and ".join(READABLE)


def check_version(root: Element, label: str) -> str:
    """The fmiVersion of a parsed modelDescription.xml, or a one-line UserError naming
    ``label`` (the FMU file) when it is not an FMI model description, not of a version
    cruisefmu reads, or lacks what its version requires."""
    if root.tag != "fmiModelDescription":
        raise UserError(
            f"{label}: modelDescription.xml is not an FMI model description (its "
            f"root element is <{root.tag}>, expected <fmiModelDescription>)"
        )
    version = root.get("fmiVersion")
    if version is None:
        raise UserError(
            f"{label}: modelDescription.xml has no fmiVersion attribute "
            f"(cruisefmu reads {readable_text()})"
        )
    if version not in READABLE:
        raise UserError(
            f"{label}: FMI {version} is not supported (cruisefmu reads {readable_text()})"
        )
    READABLE[version](root, label)
    return version
