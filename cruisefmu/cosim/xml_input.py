"""XML from someone else (SSD, SSV, modelDescription.xml), parsed with ``defusedxml``:
a document type declaration (``<!DOCTYPE``), and so every entity declaration, external
entity (XXE) or entity expansion ("billion laughs"), is refused with one line naming
the file, before any of it is expanded (docs/security.md)."""

from __future__ import annotations

from xml.etree.ElementTree import Element, ParseError

from defusedxml import (
    DefusedXmlException,
    DTDForbidden,
    EntitiesForbidden,
    ExternalReferenceForbidden,
)
from defusedxml.ElementTree import fromstring

from ..errors import UserError


def parse_xml(data: bytes, where: str) -> Element:
    """The root element of ``data``; ``where`` names the file in a refusal."""
    try:
        return fromstring(data, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except DefusedXmlException as exc:
        raise UserError(
            f"{where}: refused: {_what(exc)}; cruisefmu reads XML without DTDs "
            "or entities (docs/security.md)"
        ) from None
    except ParseError as exc:
        raise UserError(f"{where}: not valid XML ({exc})") from None


def _what(exc: DefusedXmlException) -> str:
    if isinstance(exc, DTDForbidden):
        return f"it declares a DTD (<!DOCTYPE {exc.name}>)"
    if isinstance(exc, EntitiesForbidden):
        return f"it declares the entity {exc.name!r}"
    if isinstance(exc, ExternalReferenceForbidden):
        return f"it refers to the external resource {exc.sysid!r}"
    return str(exc)
