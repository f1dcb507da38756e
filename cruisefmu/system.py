"""The system blueprint: FMU model descriptions, checked wiring, call order.

Kept apart from running (``cruisefmu.master``): nothing here instantiates an FMU.
Checks: every FMU file readable and Co-Simulation; every connected or
recorded variable exists with the right causality; Real to Real; equal
declared units; no input connected twice; parameters exist and are tunable
or fixed (not constant, not calculated).
"""
from __future__ import annotations

import hashlib
import zipfile
from dataclasses import dataclass
from pathlib import Path

from fmpy import read_model_description

from .errors import UserError
from .scenario import Port, Scenario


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


def read_fmu(path: Path, instance: str) -> FmuInfo:
    path = Path(path)
    if not path.is_file():
        raise UserError(f"instance {instance!r}: FMU file {path} not found"
                        + (" (run 'cruisefmu build' first)" if path.parent.name == "fmus" else ""))
    try:
        md = read_model_description(str(path), validate=False)
    except (zipfile.BadZipFile, KeyError, OSError, ValueError, Exception) as exc:  # fmpy raises bare Exception
        raise UserError(f"instance {instance!r}: {path} is not a readable FMU ({exc})") from None
    if md.coSimulation is None:
        raise UserError(f"instance {instance!r}: {path} does not support co-simulation")
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return FmuInfo(path, md, {v.name: v for v in md.modelVariables}, digest)


@dataclass(frozen=True)
class System:
    scenario: Scenario
    fmus: dict          # instance -> FmuInfo
    order: tuple        # instance names in Gauss-Seidel call order
    inputs_of: dict     # instance -> list of (input variable, source Port)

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
        raise UserError(f"{where}: {port} is a {v.causality}, expected {' or '.join(causalities)}")
    return v


def _order(scenario: Scenario, fmus: dict, edges: list) -> tuple:
    """Topological order of the direct-feedthrough graph; declaration order breaks ties."""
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
        if not ready:  # an algebraic loop: fall back to declaration order for the rest
            ready = [n for n in names if n not in order][:1]
        order.append(ready[0])
    return tuple(order)


def build_system(scenario: Scenario) -> System:
    where = str(scenario.path)
    fmus = {name: read_fmu(spec.fmu, name) for name, spec in scenario.instances.items()}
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
    for name, spec in scenario.instances.items():
        for param in spec.parameters:
            v = _require(fmus, Port(name, param), f"{where}: instances.{name}.parameters.{param}")
            if v.causality != "parameter" or v.variability not in ("fixed", "tunable"):
                raise UserError(f"{where}: instances.{name}.parameters.{param}: {name}.{param} is "
                                f"not a tunable or fixed parameter (causality {v.causality}, "
                                f"variability {v.variability})")
    for port in scenario.start_values:
        _require(fmus, port, f"{where}: initial.start_values.{port}")
    for i, ref in enumerate(scenario.references):
        _require(fmus, ref.port, f"{where}: references[{i}].variable", ("input", "parameter"))
        if ref.port in connected:
            raise UserError(f"{where}: references[{i}].variable: {ref.port} is connected from "
                            f"{connected[ref.port]}; references drive unconnected inputs only")
    for port in scenario.record:
        _require(fmus, port, f"{where}: record.variables")
    return System(scenario, fmus, _order(scenario, fmus, edges), inputs_of)
