"""Reading an SSP 1.0 package (``.ssp``) into a ``Scenario``: parsing apart from running,
so ``cruisefmu run X.ssp`` runs it with the same checked system and master.

Supported: one ``System`` of FMU ``Component``s (sources inside the package, as
``resources/...``), ``Connection``s between component connectors, ``ParameterBinding``s
of the system or a component to an ``.ssv`` file in the package or inline
``ParameterValues`` (Real values; names ``instance.variable`` at system level,
``variable`` at component level), the ``DefaultExperiment``, and the annotations
``cruisefmu export-ssp`` writes (master step, method, order, reference events). A
value for a parameter becomes an inline parameter, one for an input a start value.
Anything else (sub-systems, system-level connectors, parameter mappings, signal
dictionaries, non-Real values) is refused with one line naming the element and its line,
and so is every element SSP 1.0 does not allow where it stands (``known``), anywhere
in the files read.
Without the master annotation the communication step is the fixed step another tool's
annotation gives (``FOREIGN_STEPS``: OMSimulator's, OSP libcosim's), or else 0.01 s,
said in the scenario's ``notes``.
"""

from __future__ import annotations

import atexit
import math
import shutil
import tempfile
from pathlib import Path, PurePosixPath
from xml.etree import ElementTree as ET

from ...errors import UserError
from ..algorithms import ALGORITHMS, algorithm_class
from ..archive import SafeArchive
from ..records import Algorithm, Connection, InstanceSpec, Port, Reference, Scenario, check_times
from ..xml_input import parse_xml
from . import known
from .schema import ANNOTATION_TYPE, NS, OMSIMULATOR_ANNOTATION_TYPE, OSP_ANNOTATION_TYPE

DEFAULT_STEP_S = 0.01
#: where other tools write a fixed communication step: (annotation type, the annotation's
#: parent, the element's local name, its attribute in s); matched by local name, so a tool's
#: schema address may change
FOREIGN_STEPS = (
    (OMSIMULATOR_ANNOTATION_TYPE, "System", "FixedStepMaster", "stepSize"),
    (OSP_ANNOTATION_TYPE, "DefaultExperiment", "FixedStepAlgorithm", "baseStepSize"),
)
_SSD, _SSC, _SSV, _CF = (f"{{{NS[k]}}}" for k in ("ssd", "ssc", "ssv", "cf"))
_extracted: list[str] = []


@atexit.register
def _cleanup() -> None:
    for folder in _extracted:
        shutil.rmtree(folder, ignore_errors=True)


def _local(tag: str) -> str:
    return tag.split("}", 1)[-1]


def _number(text, where: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise UserError(f"{where}: expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise UserError(f"{where}: expected a finite number, got {text!r}")
    return value


class _Package:
    """The package's archive, every member checked on opening (``cruisefmu.cosim.archive``);
    members are unpacked one by one, when needed, into a temporary folder of its own."""

    def __init__(self, path: Path):
        self.path = path
        self.archive = SafeArchive(path, str(path), "SSP package")
        self.folder = Path(tempfile.mkdtemp(prefix="cruisefmu_ssp_"))
        _extracted.append(str(self.folder))
        self.unpacked: dict[str, Path] = {}
        self.lines: dict = {}  # element -> line in its file
        self.files: dict = {}  # element -> the package member it is from

    def discard(self) -> None:
        """Remove what was unpacked (the package was refused)."""
        self.archive.close()
        shutil.rmtree(self.folder, ignore_errors=True)

    def xml(self, name: str, what: str, root_tag: str) -> ET.Element:
        """A member parsed, its root ``root_tag`` (a local name), every element known."""
        if name not in self.archive.members:
            raise UserError(f"{self.path}: {what} {name} is not in the package")
        where = f"{self.path}: {name}"
        data = self.archive.read(name)
        parse_xml(data, where)  # refuses DTDs and entities (docs/security.md)
        try:  # the same document again, keeping each element's line
            root, lines = known.parse(data)
        except ET.ParseError as exc:
            raise UserError(f"{where}: not valid XML ({exc})") from None
        if _local(root.tag) != root_tag:
            raise UserError(f"{where}: expected <{root_tag}>, got <{known.shown(root.tag)}>")
        known.check(root, lines, where)
        self.lines.update(lines)
        self.files.update(dict.fromkeys(lines, name))
        return root

    def at(self, element: ET.Element) -> str:
        """``SystemStructure.ssd line 12``: where an element stands ("" when not known)."""
        if element not in self.lines:
            return ""
        return f"{self.files[element]} line {self.lines[element]}"

    def file(self, name: str, where: str) -> Path:
        member = str(PurePosixPath(name))  # "./resources/x.fmu" is "resources/x.fmu"
        if member not in self.archive.members:
            raise UserError(f"{where}: source {name!r} is not in the package {self.path.name}")
        if member not in self.unpacked:
            self.unpacked[member] = self.archive.extract(member, self.folder)
        return self.unpacked[member]


def _refuse(where: str, element: ET.Element, pkg: _Package | None = None) -> UserError:
    at = pkg.at(element) if pkg is not None else ""
    return UserError(
        f"{where}: <{_local(element.tag)}> is not supported by cruisefmu "
        f"({at + '; ' if at else ''}docs/scenarios.md lists what an SSP package "
        f"may hold)"
    )


def _parameter_values(pkg: _Package, binding: ET.Element, where: str) -> list[tuple[str, float]]:
    if (mapping := binding.find(f"{_SSD}ParameterMapping")) is not None:
        raise _refuse(where, mapping, pkg)
    source = binding.get("source")
    root: ET.Element | None
    if source:
        root = pkg.xml(source, "parameter set", "ParameterSet")
        where = f"{where} ({source})"
    else:
        inline = binding.find(f"{_SSD}ParameterValues")
        root = inline.find(f"{_SSV}ParameterSet") if inline is not None else None
        if root is None:
            raise UserError(f"{where}: expected a source .ssv or inline ParameterValues")
    prefix = binding.get("prefix", "")
    values = []
    for p in root.iter(f"{_SSV}Parameter"):
        name = p.get("name", "")
        typed = list(p)
        real = [t for t in typed if _local(t.tag) == "Real"]
        if not real:
            kinds = ", ".join(_local(t.tag) for t in typed) or "no value"
            raise UserError(
                f"{where}: parameter {name!r}: only Real values are supported, got {kinds}"
            )
        values.append(
            (prefix + name, _number(real[0].get("value"), f"{where}: parameter {name!r}"))
        )
    return values


def read_ssp(path: Path | str) -> Scenario:
    """An SSP 1.0 package as a Scenario (see the module docstring for what is read)."""
    from ..fmu_info import read_fmu

    path = Path(path)
    pkg = _Package(path)
    try:
        scenario = _read(pkg, path, read_fmu)
    except BaseException:
        pkg.discard()
        raise
    pkg.archive.close()
    return scenario


def _read(pkg: _Package, path: Path, read_fmu) -> Scenario:
    root = pkg.xml("SystemStructure.ssd", "system structure", "SystemStructureDescription")
    system = root.find(f"{_SSD}System")
    if system is None:
        raise UserError(f"{path}: SystemStructure.ssd: no <System>")
    sysname = system.get("name") or path.stem
    where = f"{path}: System {sysname!r}"
    if (own := system.find(f"{_SSD}Connectors")) is not None and len(own):
        raise _refuse(f"{where}: Connectors", own[0], pkg)
    if (dictionaries := system.find(f"{_SSD}SignalDictionaries")) is not None:
        raise _refuse(where, dictionaries, pkg)

    instances, fmus, values = {}, {}, []
    elements = system.find(f"{_SSD}Elements")
    for el in elements if elements is not None else ():
        if _local(el.tag) != "Component":
            raise _refuse(f"{where}: Elements", el, pkg)
        name = el.get("name", "")
        w = f"{path}: {pkg.at(el) + ': ' if pkg.at(el) else ''}Component {name!r}"
        if not name.isidentifier():
            raise UserError(f"{w}: a component name must be letters, digits and '_'")
        kind = el.get("type", "application/x-fmu-sharedlibrary")
        if kind != "application/x-fmu-sharedlibrary":
            raise UserError(f"{w}: type {kind!r} is not supported (expected an FMU)")
        if el.get("implementation", "CoSimulation") not in ("CoSimulation", "any"):
            raise UserError(
                f"{w}: implementation {el.get('implementation')!r}: expected CoSimulation"
            )
        fmu = pkg.file(el.get("source", ""), w)
        info = read_fmu(fmu, name, w)
        connectors = el.find(f"{_SSD}Connectors")
        for c in connectors if connectors is not None else ():
            if c.get("name") not in info.variables:
                raise UserError(
                    f"{w}: unknown connector {c.get('name')!r} ({fmu.name} has no such variable)"
                )
        for binding in el.iter(f"{_SSD}ParameterBinding"):
            values += [
                (f"{name}.{n}", v)
                for n, v in _parameter_values(pkg, binding, f"{w}: ParameterBinding")
            ]
        instances[name], fmus[name] = fmu, info
    if not instances:
        raise UserError(f"{where}: no Component in <Elements>")
    bindings = system.find(f"{_SSD}ParameterBindings")
    for binding in bindings if bindings is not None else ():
        values += _parameter_values(pkg, binding, f"{where}: ParameterBinding")

    connections = []
    conns = system.find(f"{_SSD}Connections")
    for i, c in enumerate(conns if conns is not None else ()):
        w = f"{where}: {pkg.at(c) + ': ' if pkg.at(c) else ''}Connection {i + 1}"
        ends = [c.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector")]
        if not ends[0] or not ends[2]:
            raise UserError(f"{w}: a connection to the system's own connectors is not supported")
        for element, connector in (ends[:2], ends[2:]):
            if element not in fmus:
                raise UserError(f"{w}: unknown element {element!r} (components: {', '.join(fmus)})")
            if connector not in fmus[element].variables:
                raise UserError(f"{w}: unknown connector {element}.{connector}")
        transforms = [t for t in c if _local(t.tag) not in ("ConnectionGeometry", "Annotations")]
        if transforms:
            raise _refuse(w, transforms[0], pkg)
        assert ends[1] is not None and ends[3] is not None  # connectors of the FMUs (above)
        connections.append(Connection(Port(ends[0], ends[1]), (Port(ends[2], ends[3]),)))

    parameters: dict[str, dict[str, float]] = {name: {} for name in instances}
    start_values: dict[Port, float] = {}
    for name, value in values:
        instance, _, variable = name.partition(".")
        if instance not in fmus or variable not in fmus[instance].variables:
            raise UserError(
                f"{path}: parameter {name!r}: no such variable "
                f"(expected component.variable of {', '.join(fmus)})"
            )
        v = fmus[instance].variables[variable]
        if v.causality == "input":
            start_values[Port(instance, variable)] = value
        else:
            parameters[instance][variable] = value

    algorithm, references, notes = _experiment(root, system, path)
    unknown = [name for name in algorithm.order if name not in instances]
    if unknown:
        raise UserError(
            f"{path}: DefaultExperiment: Master order names {', '.join(unknown)}, "
            f"which are not components ({', '.join(instances)})"
        )
    specs = {n: InstanceSpec(n, instances[n], parameters[n]) for n in instances}
    return Scenario(
        sysname,
        path,
        specs,
        tuple(connections),
        algorithm,
        root.get("description", ""),
        None,
        start_values,
        references,
        notes=notes,
    )


def _annotation(parent: ET.Element | None, kind: str = ANNOTATION_TYPE):
    if parent is None:
        return None
    for ann in parent.iter(f"{_SSC}Annotation"):
        if ann.get("type") == kind:
            return ann
    return None


def _foreign_step(parents: dict, where: str) -> float | None:
    """The fixed step another tool's annotation gives (``FOREIGN_STEPS``), or None."""
    for kind, parent, name, attribute in FOREIGN_STEPS:
        ann = _annotation(parents[parent], kind)
        for el in ann.iter() if ann is not None else ():
            if _local(el.tag) == name and el.get(attribute) is not None:
                return _number(el.get(attribute), f"{where}: {kind} {name} {attribute}")
    return None


def _experiment(root: ET.Element, system: ET.Element, path: Path) -> tuple[Algorithm, tuple, tuple]:
    """The algorithm, the reference events and the notes of what was assumed."""
    exp = root.find(f"{_SSD}DefaultExperiment")
    w = f"{path}: DefaultExperiment"
    start = _number(exp.get("startTime", "0"), f"{w} startTime") if exp is not None else 0.0
    stop = (
        _number(exp.get("stopTime"), f"{w} stopTime")
        if exp is not None and exp.get("stopTime")
        else start + 10.0
    )
    master = _annotation(exp)
    m = master.find(f"{_CF}Master") if master is not None else None
    step, method, order, stride, options = DEFAULT_STEP_S, "gauss-seidel", (), 1, {}
    notes: tuple[str, ...] = ()
    if m is None:
        foreign = _foreign_step({"System": system, "DefaultExperiment": exp}, w)
        if foreign is not None:
            step = foreign
        else:
            notes = (
                f"{path}: the package gives no communication step (no annotation of "
                f"cruisefmu, OMSimulator or OSP libcosim): {DEFAULT_STEP_S:g} s, the "
                "default",
            )
    else:
        step = _number(m.get("stepSize", DEFAULT_STEP_S), f"{w}: Master stepSize")
        method = m.get("method", method)
        if method not in ALGORITHMS:
            raise UserError(
                f"{w}: Master method: expected one of {', '.join(ALGORITHMS)}, got {method!r}"
            )
        options = algorithm_class(method).check_options(
            {o.get("name"): _option(o.get("value")) for o in m.iter(f"{_CF}Option")}, f"{w}: Master"
        )
        order = tuple(m.get("order", "").split())
        stride = int(_number(m.get("recordStride", "1"), f"{w}: Master recordStride"))
    references = []
    ann = _annotation(system)
    for r in ann.iter(f"{_CF}Reference") if ann is not None else ():
        rw = f"{path}: Reference {r.get('variable')!r}"
        instance, _, variable = (r.get("variable") or "").partition(".")
        delta = r.get("delta")
        references.append(
            Reference(
                Port(instance, variable),
                r.get("kind", "step"),
                _number(r.get("time"), f"{rw} time"),
                _number(r.get("duration", "0"), f"{rw} duration"),
                _number(delta, f"{rw} delta") if delta is not None else None,
                _number(r.get("value"), f"{rw} value") if delta is None else None,
            )
        )
    check_times(step, start, stop, f"{w} stopTime")  # a whole number of steps
    return (
        Algorithm(step, start, stop, method, stride, order, options=options),
        tuple(references),
        notes,
    )


def _option(text: str | None):
    """An algorithm option's value as written: a number where it reads as one."""
    if text is None:
        return text
    try:
        return float(text)
    except (TypeError, ValueError):
        return text
