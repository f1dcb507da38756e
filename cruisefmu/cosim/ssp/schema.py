"""The XML namespaces and the annotation type cruisefmu writes and reads."""

from __future__ import annotations

from xml.etree import ElementTree as ET

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "cf": "urn:cruisefmu:scenario",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
ANNOTATION_TYPE = "org.cruisefmu.cosim.scenario"
OMSIMULATOR_ANNOTATION_TYPE = "org.openmodelica"  # written for OMSimulator, its step read
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"  # written for OSP libcosim, its step read
FMU_COMPONENT_TYPE = "application/x-fmu-sharedlibrary"  # SSP 1.0's default, written out
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)


def qualified(prefix: str, tag: str) -> str:
    """``{namespace}tag`` of a prefix in NS."""
    return f"{{{NS[prefix]}}}{tag}"
