"""``cruisefmu export-ssp``: a scenario as an SSP 1.0 package (System Structure and
Parameterization, Modelica Association).

OUT.ssp is a zip with

* ``SystemStructure.ssd``: one System named after the scenario; a Component
  per instance (``resources/<file>.fmu``, implementation CoSimulation) whose
  Connectors are the FMU's outputs, its connected inputs and the parameters
  the scenario sets (kind output, input, parameter; each with ``ssc:Real``
  and its unit) and a ParameterBinding to its parameter set; the Connections; the
  Units used; a DefaultExperiment with the start and stop time;
* ``resources/<instance>.ssv``: per component, the ParameterSet (SSP1
  SystemStructureParameterValues) of every parameter (parameter file, inline,
  ``--set``) and every start value the master sets, the trim included
  (``cruisefmu.cosim.master.initial_values``), named by variable. Component-level
  bindings are what every SSP tool reads (OSP libcosim reads no other);
* ``resources/*.fmu``: the FMUs.

What SSP 1.0 cannot say goes into annotations of type
``org.cruisefmu.cosim.scenario`` (the master's step, method and call order, and the
reference events). The step is also written for the other tools:

* for OSP libcosim, as its fixed-step algorithm in the DefaultExperiment
  (``com.opensimulationplatform``; without it libcosim cannot load the package);
* for OMSimulator, which makes a system only from its own annotation and reads only a
  system's first one: the system's annotations start with an ``org.openmodelica`` one,
  a fixed-step master at the scenario's step.

Components carry their type (``application/x-fmu-sharedlibrary``, SSP 1.0's default)
written out, as OMSimulator's Python reader skips a component without one. Unconnected
inputs are not exposed as connectors (an SSP master would drive every exposed input,
fmpy's from a connection or 0.0); their start values are in the parameter set. See
docs/master.md.
"""

from __future__ import annotations

import zipfile
from pathlib import Path, PurePosixPath
from xml.etree import ElementTree as ET

from ...errors import OutputError, UserError, os_reason
from ...version import __version__
from ..fmu_info import value_type
from ..master import initial_values
from ..records import Port, Scenario
from ..system import System, build_system
from .schema import (
    ANNOTATION_TYPE,
    FMU_COMPONENT_TYPE,
    OMSIMULATOR_ANNOTATION_TYPE,
    OSP_ANNOTATION_TYPE,
    qualified,
)

_q = qualified


def _num(value: float) -> str:
    return repr(float(value))


def _resource_names(system: System) -> dict:
    """instance -> resources/<file>.fmu, one entry per distinct FMU file."""
    by_digest, taken, names = {}, set(), {}
    for name, info in system.fmus.items():
        if info.sha256 not in by_digest:
            stem, candidate, k = info.path.stem, info.path.name, 2
            while candidate in taken:
                candidate, k = f"{stem}_{k}.fmu", k + 1
            taken.add(candidate)
            by_digest[info.sha256] = f"resources/{candidate}"
        names[name] = by_digest[info.sha256]
    return names


def _unit_element(parent, fmus, unit: str) -> None:
    base = None
    for info in fmus:
        for u in info.description.unitDefinitions:
            if u.name == unit:
                base = u.baseUnit
                break
        if base is not None:
            break
    u = ET.SubElement(parent, _q("ssc", "Unit"), name=unit)
    attrs = {}
    if base is not None:
        attrs = {
            k: str(getattr(base, k))
            for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
            if getattr(base, k)
        }
        if base.factor != 1.0:
            attrs["factor"] = _num(base.factor)
        if base.offset != 0.0:
            attrs["offset"] = _num(base.offset)
    ET.SubElement(u, _q("ssc", "BaseUnit"), attrs)


def parameter_values(system: System, start_values: dict) -> dict:
    """Port -> value: every parameter, then the start values set in initialization mode."""
    values = {}
    for name in system.fmus:
        for param, value in system.parameters[name].items():
            values[Port(name, param)] = value
    values.update(start_values)
    return values


def _omsimulator_annotation(annotations: ET.Element, step_s: float) -> None:
    """OMSimulator's system annotation: its fixed-step master ("oms-ma") at ``step_s``; the
    tolerances are its defaults and unused by a fixed-step master."""
    info = ET.SubElement(
        ET.SubElement(
            ET.SubElement(annotations, _q("ssc", "Annotation"), type=OMSIMULATOR_ANNOTATION_TYPE),
            _q("oms", "Annotations"),
        ),
        _q("oms", "SimulationInformation"),
    )
    ET.SubElement(
        info,
        _q("oms", "FixedStepMaster"),
        {
            "description": "oms-ma",
            "stepSize": _num(step_s),
            "absoluteTolerance": "0.0001",
            "relativeTolerance": "0.0001",
        },
    )


def ssv_names(system: System, values: dict) -> dict:
    """Instance -> the resource of its parameter set, for the instances that have values."""
    return {
        name: f"resources/{name}.ssv"
        for name in system.fmus
        if any(port.instance == name for port in values)
    }


def ssd_document(system: System, values: dict, resources: dict, ssvs: dict) -> ET.Element:
    sc = system.scenario
    root = ET.Element(
        _q("ssd", "SystemStructureDescription"),
        {"version": "1.0", "name": sc.name, "generationTool": f"cruisefmu {__version__}"},
    )
    if sc.description:
        root.set("description", sc.description)
    sysel = ET.SubElement(root, _q("ssd", "System"), name=sc.name)
    elements = ET.SubElement(sysel, _q("ssd", "Elements"))
    units = set()
    for name in system.fmus:
        info = system.fmus[name]
        comp = ET.SubElement(
            elements,
            _q("ssd", "Component"),
            {
                "name": name,
                "type": FMU_COMPONENT_TYPE,
                "source": resources[name],
                "implementation": "CoSimulation",
            },
        )
        connectors = ET.SubElement(comp, _q("ssd", "Connectors"))
        connected = {var for var, _ in system.inputs_of[name]}
        for var, v in info.variables.items():
            port = Port(name, var)
            if v.causality == "output":
                kind = "output"
            elif v.causality == "input" and var in connected:
                kind = "input"
            elif v.causality == "parameter" and port in values:
                kind = "parameter"
            else:
                continue
            c = ET.SubElement(connectors, _q("ssd", "Connector"), name=var, kind=kind)
            unit = info.unit(var)
            kind_of = value_type(v)  # FMI 3.0's Float64 is ssc:Real too
            typed = ET.SubElement(
                c,
                _q(
                    "ssc",
                    kind_of if kind_of in ("Real", "Integer", "Boolean", "String") else "Real",
                ),
            )
            if kind_of == "Real" and unit:
                typed.set("unit", unit)
                units.add(unit)
        if name in ssvs:
            ET.SubElement(
                ET.SubElement(comp, _q("ssd", "ParameterBindings")),
                _q("ssd", "ParameterBinding"),
                source=ssvs[name],
            )
    connections = ET.SubElement(sysel, _q("ssd", "Connections"))
    for c in sc.connections:
        for target in c.targets:
            ET.SubElement(
                connections,
                _q("ssd", "Connection"),
                {
                    "startElement": c.source.instance,
                    "startConnector": c.source.variable,
                    "endElement": target.instance,
                    "endConnector": target.variable,
                },
            )
    if not len(connections):
        sysel.remove(connections)
    annotations = ET.SubElement(sysel, _q("ssd", "Annotations"))
    _omsimulator_annotation(annotations, sc.algorithm.step_s)
    ann = ET.SubElement(annotations, _q("ssc", "Annotation"), type=ANNOTATION_TYPE)
    refs = ET.SubElement(ann, _q("cf", "References"))
    for r in sc.references:
        attrs = {"variable": str(r.port), "kind": r.kind, "time": _num(r.time_s)}
        if r.kind == "ramp":
            attrs["duration"] = _num(r.duration_s)
        if r.delta is not None:
            attrs["delta"] = _num(r.delta)
        else:
            attrs["value"] = _num(r.value)
        ET.SubElement(refs, _q("cf", "Reference"), attrs)
    if units:
        unit_el = ET.SubElement(root, _q("ssd", "Units"))
        for unit in sorted(units):
            _unit_element(unit_el, system.fmus.values(), unit)
    alg = sc.algorithm
    exp = ET.SubElement(
        root,
        _q("ssd", "DefaultExperiment"),
        startTime=_num(alg.start_time_s),
        stopTime=_num(alg.stop_time_s),
    )
    annotations = ET.SubElement(exp, _q("ssd", "Annotations"))
    osp = ET.SubElement(annotations, _q("ssc", "Annotation"), type=OSP_ANNOTATION_TYPE)
    ET.SubElement(
        ET.SubElement(osp, _q("osp", "Algorithm")),
        _q("osp", "FixedStepAlgorithm"),
        baseStepSize=_num(alg.step_s),
    )
    ann = ET.SubElement(annotations, _q("ssc", "Annotation"), type=ANNOTATION_TYPE)
    master = ET.SubElement(
        ann,
        _q("cf", "Master"),
        {
            "stepSize": _num(alg.step_s),
            "method": alg.method,
            "order": " ".join(system.order),
            "recordStride": str(alg.record_stride),
        },
    )
    for key, value in alg.options.items():
        ET.SubElement(
            master,
            _q("cf", "Option"),
            name=key,
            value=_num(value) if isinstance(value, float) else str(value),
        )
    return root


def ssv_document(system: System, values: dict, instance: str) -> ET.Element:
    """The parameter set of one instance: its values in ``values``, named by variable."""
    root = ET.Element(
        _q("ssv", "ParameterSet"),
        {"version": "1.0", "name": instance, "generationTool": f"cruisefmu {__version__}"},
    )
    params = ET.SubElement(root, _q("ssv", "Parameters"))
    units = set()
    for port, value in values.items():
        if port.instance != instance:
            continue
        p = ET.SubElement(params, _q("ssv", "Parameter"), name=port.variable)
        real = ET.SubElement(p, _q("ssv", "Real"), value=_num(value))
        unit = system.fmus[port.instance].unit(port.variable)
        if unit:
            real.set("unit", unit)
            units.add(unit)
    if units:
        unit_el = ET.SubElement(root, _q("ssv", "Units"))
        for unit in sorted(units):
            _unit_element(unit_el, system.fmus.values(), unit)
    return root


def _xml(root: ET.Element) -> bytes:
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def export_ssp(scenario: Scenario, out_path: Path | str) -> Path:
    """Write the scenario as an SSP 1.0 package; returns the path.

    Raises UserError for a bad scenario and SimulationError if an FMU fails
    while the start values (the trim) are computed."""
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".ssp":
        raise UserError(f"{out_path}: the SSP package name must end in .ssp")
    system = build_system(scenario)
    start_values, _ = initial_values(system)
    values = parameter_values(system, start_values)
    resources = _resource_names(system)
    ssvs = ssv_names(system, values)
    ssd = _xml(ssd_document(system, values, resources, ssvs))
    tmp = out_path.with_name(out_path.name + ".part")
    try:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", ssd)
            for instance, member in ssvs.items():
                z.writestr(member, _xml(ssv_document(system, values, instance)))
            written = set()
            for name, resource in resources.items():
                if resource not in written:
                    z.write(system.fmus[name].path, resource)
                    written.add(resource)
        tmp.replace(out_path)
    except OSError as exc:  # a full disk: the path, not only "No space left on device"
        tmp.unlink(missing_ok=True)
        where = f" ({exc.filename})" if exc.filename and str(exc.filename) != str(tmp) else ""
        raise OutputError(f"{out_path}: cannot write {tmp}: {os_reason(exc)}{where}") from None
    return out_path


def fmpy_parameter_set(package: Path | str):
    """The package's values as the one parameter set fmpy's ``simulate_ssp(parameter_set=)``
    takes (fmpy applies no ParameterBinding itself): every component's set, merged, its names
    made ``instance.variable``."""
    from fmpy.ssp.ssd import read_ssv

    with zipfile.ZipFile(package) as z:
        members = sorted(n for n in z.namelist() if n.endswith(".ssv"))
    merged = None
    for member in members:
        values = read_ssv(str(package), resource=member)
        for parameter in values.parameters:
            parameter.name = f"{PurePosixPath(member).stem}.{parameter.name}"
        if merged is None:
            merged = values
        else:
            merged.parameters += values.parameters
    return merged
