"""The system blueprint: FMU model descriptions, checked wiring, call order.

Kept apart from running (``cruisefmu.cosim.master``): nothing here instantiates an FMU.
Checks: every FMU file readable and Co-Simulation; every connected or
recorded variable exists with the right causality; Real to Real; equal
declared units; no input connected twice; parameters (inline, from a
parameter file or ``--set``) exist and are tunable or fixed (not constant,
not calculated, not an input or output); start values and ``--set`` target
parameters or unconnected inputs; references drive unconnected inputs or
tunable parameters; the trim's instances have the variables the trim writes.

Value layers, lowest first (docs/scenarios.md): parameter file, inline
parameters, ``--set`` parameters (all set before initialization), then in
initialization mode the trim (which overwrites file and inline values of the
variables it writes, but not a ``--set`` value), ``initial.start_values``
and ``--set`` inputs.
"""
from __future__ import annotations

import hashlib
from functools import lru_cache
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import read_model_description

from ..errors import UserError
from .scenario import Port, Scenario, require_file

# Variables the trim (cruisefmu.cosim.master.trim_start_values) reads or writes, by role.
TRIM_VARIABLES = {
    "airframe": ("airspeed_start_mps", "alpha_start_rad", "theta_start_rad", "altitude_start_m",
                 "elevator_start_rad"),
    "engine": ("throttle_norm", "airspeed_mps", "altitude_m", "thrust_N"),
}


@dataclass(frozen=True)
class FmuInfo:
    path: Path
    description: object  # fmpy ModelDescription
    variables: dict      # name -> fmpy ScalarVariable
    sha256: str

    @property
    def guid(self) -> str:
        return self.description.guid

    def unit(self, name: str):
        v = self.variables[name]
        if v.unit is not None:
            return v.unit
        return getattr(v.declaredType, "unit", None) if v.declaredType is not None else None

    def outputs(self) -> list[str]:
        return [n for n, v in self.variables.items() if v.causality == "output"]

    def feedthrough(self) -> dict:
        """output name -> set of input names it depends on directly."""
        inputs = {n for n, v in self.variables.items() if v.causality == "input"}
        result = {}
        for unknown in self.description.outputs:
            deps = unknown.dependencies
            name = unknown.variable.name
            result[name] = inputs if deps is None else {d.name for d in deps if d.name in inputs}
        return result


# Keyed by path, size and modification time: a sweep worker reads each FMU file once.
@lru_cache(maxsize=64)
def _model_description(path: str, size: int, mtime_ns: int):
    return read_model_description(path, validate=False)


@lru_cache(maxsize=64)
def _sha256(path: str, size: int, mtime_ns: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_fmu(path: Path, instance: str, where: str | None = None) -> FmuInfo:
    """The model description of an FMU file; ``where`` names the key that gave it."""
    path = Path(path)
    w = where or f"instance {instance!r}"
    require_file(path, w, "FMU file",
                 " (run 'cruisefmu build' first)" if path.parent.name == "fmus" else "")
    try:
        stat = path.stat()
        md = _model_description(str(path.resolve()), stat.st_size, stat.st_mtime_ns)
    except Exception as exc:  # BadZipFile, KeyError, XML errors; fmpy raises bare Exception
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise UserError(f"{w}: {path} is not a readable FMU ({reason})") from None
    if md.fmiVersion != "2.0":
        raise UserError(f"{w}: {path} is FMI {md.fmiVersion}, expected FMI 2.0")
    if md.coSimulation is None:
        raise UserError(f"{w}: {path} does not support co-simulation")
    digest = _sha256(str(path.resolve()), stat.st_size, stat.st_mtime_ns)
    return FmuInfo(path, md, {v.name: v for v in md.modelVariables}, digest)


@dataclass(frozen=True)
class System:
    scenario: Scenario
    fmus: dict          # instance -> FmuInfo
    order: tuple        # instance names in Gauss-Seidel call order
    inputs_of: dict     # instance -> list of (input variable, source Port)
    parameters: dict = field(default_factory=dict)  # instance -> {name: value}, all layers merged
    explicit: dict = field(default_factory=dict)    # Port -> value of a --set parameter
    overrides: dict = field(default_factory=dict)   # Port -> value: --set of unconnected inputs
    references: dict = field(default_factory=dict)  # Port -> events sorted by time
    connected: dict = field(default_factory=dict)   # input Port -> source Port

    def variable(self, port: Port):
        return self.fmus[port.instance].variables[port.variable]


def _require(fmus: dict, port: Port, where: str, causalities=None):
    if port.instance not in fmus:
        raise UserError(f"{where}: unknown instance {port.instance!r} "
                        f"(instances: {', '.join(fmus)})")
    info = fmus[port.instance]
    if port.variable not in info.variables:
        raise UserError(f"{where}: {info.path.name} has no variable {port.variable!r}")
    v = info.variables[port.variable]
    if causalities and v.causality not in causalities:
        raise UserError(f"{where}: {port} is a{'n' if v.causality[0] in 'aeiou' else ''} "
                        f"{v.causality}, expected {' or '.join(causalities)}")
    return v


def _check_parameter(fmus: dict, port: Port, where: str) -> None:
    v = _require(fmus, port, where)
    if v.causality != "parameter" or v.variability not in ("fixed", "tunable"):
        raise UserError(f"{where}: {port} is not a tunable or fixed parameter (causality "
                        f"{v.causality}, variability {v.variability})")


def _check_settable(fmus: dict, connected: dict, port: Port, where: str) -> str:
    """A start value target: a fixed/tunable parameter or an unconnected input.
    Returns the causality."""
    v = _require(fmus, port, where)
    if v.causality == "input":
        if port in connected:
            raise UserError(f"{where}: {port} is connected from {connected[port]}; its value "
                            f"comes from the connection")
        return "input"
    if v.causality == "parameter" and v.variability in ("fixed", "tunable"):
        return "parameter"
    raise UserError(f"{where}: {port} is not a tunable or fixed parameter or an unconnected "
                    f"input (causality {v.causality}, variability {v.variability})")


def _order(scenario: Scenario, fmus: dict, edges: list) -> tuple:
    """Topological order of the direct-feedthrough graph; declaration order breaks ties
    and cycles (docs/master.md)."""
    if scenario.algorithm.order:
        rest = [n for n in fmus if n not in scenario.algorithm.order]
        return tuple(scenario.algorithm.order) + tuple(rest)
    names = list(fmus)
    after = {n: set() for n in names}
    for src, dst in edges:
        if src != dst:
            after[dst].add(src)
    order = []
    while len(order) < len(names):
        ready = [n for n in names if n not in order and after[n] <= set(order)]
        if not ready:  # a cycle: fall back to declaration order for the rest
            ready = [n for n in names if n not in order][:1]
        order.append(ready[0])
    return tuple(order)


def build_system(scenario: Scenario) -> System:
    where = str(scenario.path)
    fmus = {}
    for name, spec in scenario.instances.items():
        key = (f"--swap {name}=..." if spec.original_fmu is not None
               else f"{where}: instances.{name}.fmu")
        fmus[name] = read_fmu(spec.fmu, name, key)
    inputs_of = {name: [] for name in fmus}
    connected = {}
    edges = []
    feed = {name: info.feedthrough() for name, info in fmus.items()}
    for i, c in enumerate(scenario.connections):
        w = f"{where}: connections[{i}]"
        src = _require(fmus, c.source, f"{w}.from", ("output",))
        for target in c.targets:
            dst = _require(fmus, target, f"{w}.to", ("input",))
            if target in connected:
                raise UserError(f"{w}.to: input {target} is already connected from "
                                f"{connected[target]}")
            if src.type != dst.type:
                raise UserError(f"{w}: type mismatch, {c.source} is {src.type} but {target} is {dst.type}")
            su, du = fmus[c.source.instance].unit(c.source.variable), fmus[target.instance].unit(target.variable)
            if su is not None and du is not None and su != du:
                raise UserError(f"{w}: unit mismatch, {c.source} is in {su!r} but {target} is in {du!r}")
            connected[target] = c.source
            inputs_of[target.instance].append((target.variable, c.source))
            if any(target.variable in deps for deps in feed[target.instance].values()):
                edges.append((c.source.instance, target.instance))

    parameters, explicit, overrides = {}, {}, {}
    for name, spec in scenario.instances.items():
        if spec.parameter_file is not None:
            for param in spec.file_parameters:
                _check_parameter(fmus, Port(name, param), f"{spec.parameter_file}: parameters.{param}")
        for param in spec.parameters:
            _check_parameter(fmus, Port(name, param), f"{where}: instances.{name}.parameters.{param}")
        parameters[name] = dict(spec.all_parameters)
    for port, value in scenario.settings.items():
        kind = _check_settable(fmus, connected, port, f"--set {port}")
        if kind == "parameter":
            parameters[port.instance][port.variable] = value
            explicit[port] = value
        else:
            overrides[port] = value
    for port in scenario.start_values:
        _check_settable(fmus, connected, port, f"{where}: initial.start_values.{port}")

    if scenario.trim is not None:
        for role, names in TRIM_VARIABLES.items():
            instance = getattr(scenario.trim, role)
            missing = [n for n in names if n not in fmus[instance].variables]
            if missing:
                raise UserError(f"{where}: initial.{role}: instance {instance!r} "
                                f"({fmus[instance].path.name}) is not an {role} for the trim: "
                                f"no variable {', '.join(missing)}")

    references = {}
    for i, ref in enumerate(scenario.references):
        w = f"{where}: references[{i}].variable"
        v = _require(fmus, ref.port, w, ("input", "parameter"))
        if v.causality == "parameter" and v.variability != "tunable":
            raise UserError(f"{w}: {ref.port} is a {v.variability} parameter; references drive "
                            f"unconnected inputs or tunable parameters")
        if ref.port in connected:
            raise UserError(f"{w}: {ref.port} is connected from "
                            f"{connected[ref.port]}; references drive unconnected inputs only")
        if ref.in_degrees and fmus[ref.port.instance].unit(ref.port.variable) not in ("rad", "rad/s"):
            raise UserError(f"{where}: references[{i}]: delta_deg/value_deg need a variable in "
                            f"rad, {ref.port} is in {fmus[ref.port.instance].unit(ref.port.variable)!r}")
        references.setdefault(ref.port, []).append(ref)
    references = {p: tuple(sorted(evs, key=lambda e: e.time_s)) for p, evs in references.items()}
    for port in scenario.record:
        _require(fmus, port, f"{where}: record.variables")
    return System(scenario, fmus, _order(scenario, fmus, edges), inputs_of, parameters, explicit,
                  overrides, references, connected)
