"""The exported FMU file: the container the toolbox built, with cruisefmu's
``modelDescription.xml`` and ``documentation/``, written reproducibly.

The toolbox's model description names the container's variables but gives them no unit;
here the exposed inputs and outputs get their children's units and descriptions (with
the port inside, e.g. ``[airframe.airspeed_mps]``), the units used are declared, the
model is named after the output file, and the start and stop time are the scenario's;
it declares that it cannot handle a variable communication step (the container runs
whole inner steps).
The link values the toolbox declares as local variables (``airframe.airspeed_mps``, ...)
keep their names and get their units too.

The archive is written with sorted entries and fixed timestamps, and the GUID is derived
from the content, so exporting the same system twice gives the same bytes.
"""

from __future__ import annotations

import hashlib
import uuid
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from ..cosim.archive import SafeArchive
from ..cosim.xml_input import parse_xml
from ..errors import OutputError, os_reason
from ..version import __version__
from .plan import ExportPlan

MODEL_DESCRIPTION = "modelDescription.xml"
#: zip timestamp of every entry (the earliest a zip can hold)
ZIP_TIME = (1980, 1, 1, 0, 0, 0)
# where FMI 2.0 and 3.0 put <UnitDefinitions>: after <CoSimulation>/<ModelExchange>
_AFTER = ("ModelExchange", "CoSimulation")


def toolbox_version() -> str:
    from importlib.metadata import version

    return version("fmu-manipulation-toolbox")


def read_entries(path: Path) -> dict:
    """name -> bytes of every file in a zip, in its order."""
    with zipfile.ZipFile(path) as z:
        return {i.filename: z.read(i) for i in z.infolist() if not i.is_dir()}


def _unit_elements(plan: ExportPlan, used: set) -> list:
    """<Unit> elements of the units ``used``, from the children's model descriptions."""
    found: dict[str | None, ET.Element] = {}
    for info in plan.system.fmus.values():
        with SafeArchive(info.path, str(info.path), "FMU") as z:  # checked as read_fmu checks it
            root = parse_xml(z.read(MODEL_DESCRIPTION), f"{info.path}: {MODEL_DESCRIPTION}")
        for unit in root.iterfind("UnitDefinitions/Unit"):
            found.setdefault(unit.get("name"), unit)
    return [found.get(name, ET.Element("Unit", name=name)) for name in sorted(used)]


def model_description(xml: bytes, plan: ExportPlan, identifier: str, guid: str) -> bytes:
    """The container's model description with cruisefmu's names, units and descriptions."""
    root = ET.fromstring(xml)
    sc, alg = plan.scenario, plan.scenario.algorithm
    for attribute in ("generationDateAndTime", "author", "license", "copyright"):
        root.attrib.pop(attribute, None)
    fmi3 = root.get("fmiVersion", "").startswith("3.")
    root.set("modelName", identifier)
    root.set("instantiationToken" if fmi3 else "guid", guid)
    root.set(
        "description",
        f"{sc.name}: {sc.description or 'cruisefmu scenario'} (closed loop "
        f"of {', '.join(plan.system.order)} as one FMU; documentation/index.html)",
    )
    root.set(
        "generationTool",
        f"cruisefmu {__version__} export-fmu (FMUContainer of "
        f"fmu-manipulation-toolbox {toolbox_version()})",
    )
    root.set("author", "cruisefmu")
    # the container steps whole inner steps: a shorter doStep does nothing until the next
    # inner step is due and then takes the inputs set meanwhile (a host splitting steps at
    # input events, as fmpy does when it may, would move the events)
    cosimulation = root.find("CoSimulation")
    variables = root.find("ModelVariables")
    experiment = root.find("DefaultExperiment")
    # the toolbox's container model description has all three
    assert cosimulation is not None and variables is not None and experiment is not None
    cosimulation.set("canHandleVariableCommunicationStepSize", "false")
    exposed = {e.name: e for e in (*plan.inputs, *plan.outputs)}
    links = {f"{c.source.instance}.{c.source.variable}": c.source for c in sc.connections}
    used = set()
    for sv in variables:  # FMI 2.0 ScalarVariable/Real, FMI 3.0 Float64
        real = sv if sv.tag == "Float64" else sv.find("Real")
        name = sv.get("name")
        if real is None:
            continue
        if sv.get("causality") in ("input", "output") and name in exposed:
            e = exposed[name]
            unit, text = e.unit, f"{e.description} [{e.port}]" if e.description else f"[{e.port}]"
        elif sv.get("causality") == "local" and name in links:
            port = links[name]
            unit = plan.system.fmus[port.instance].unit(port.variable) or ""
            text = f"Value on the link from {port}"
        else:
            continue
        sv.set("description", text)
        if unit:
            real.set("unit", unit)
            used.add(unit)
    if used:
        units = ET.Element("UnitDefinitions")
        units.extend(_unit_elements(plan, used))
        position = max(i for i, child in enumerate(root) if child.tag in _AFTER) + 1
        root.insert(position, units)
    experiment.attrib.update(
        {
            "startTime": repr(alg.start_time_s),
            "stopTime": repr(alg.stop_time_s),
            "stepSize": repr(alg.step_s),
        }
    )
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def content_guid(entries: dict) -> str:
    """A GUID from the content of every entry (the model description with a placeholder
    GUID): the same content gives the same GUID, any change another."""
    h = hashlib.sha256()
    for name in sorted(entries):
        h.update(name.encode() + b"\0" + hashlib.sha256(entries[name]).digest())
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "cruisefmu:export:" + h.hexdigest())) + "}"


def write_fmu(entries: dict, out_path: Path) -> Path:
    """The entries as a zip at ``out_path`` (through a ``.part`` file): sorted, fixed
    timestamps, the binaries executable. A file-system failure is an ``OutputError``
    naming the file, with no ``.part`` left."""
    tmp = out_path.with_name(out_path.name + ".part")
    try:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            for name in sorted(entries):
                info = zipfile.ZipInfo(name, ZIP_TIME)
                info.compress_type = zipfile.ZIP_DEFLATED
                mode = 0o755 if name.endswith((".so", ".dll", ".dylib")) else 0o644
                info.external_attr = (0o100000 | mode) << 16
                z.writestr(info, entries[name])
        tmp.replace(out_path)
    except OSError as exc:  # a full disk: the path, not only "No space left on device"
        tmp.unlink(missing_ok=True)
        raise OutputError(
            f"{out_path}: cannot write {exc.filename or tmp}: {os_reason(exc)}"
        ) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out_path
