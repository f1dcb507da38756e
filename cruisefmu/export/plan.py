"""What the exported FMU is made of, computed from a checked ``System``: the ports it
exposes, with their names, units and start values, and the start values baked into its
child FMUs (the system initialized once by the master, the trim included).

Exposed ports (docs/scenarios.md, ``[export]``): the inputs are by default every
unconnected input of the system, the outputs the recorded variables that are outputs
(``record.variables``, else every output of every instance). A port is named after its
variable (``airspeed_ref_mps``); when two exposed ports share a variable name, both are
named ``<instance>_<variable>``.

Baked start values, in the order the master sets them: every parameter the scenario sets
(parameter file, inline, ``--set``), the start values of initialization mode (the
initializer's, e.g. the trim, then ``initial.start_values`` and ``--set`` inputs), then
each connected input at the value it holds after the master's initialization (so a child
initialized before its loop inputs are propagated starts from them too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..cosim.master import Master, record_ports
from ..cosim.records import Port
from ..cosim.system import System
from ..errors import UserError


@dataclass(frozen=True)
class Exposed:
    """One variable of the exported FMU: ``name`` there, ``port`` inside; ``start`` is an
    input's start value, or an output's value at the start time."""

    port: Port
    name: str
    unit: str
    description: str
    start: float


@dataclass(frozen=True)
class ExportPlan:
    system: System
    inputs: tuple
    outputs: tuple
    start_values: dict  # Port -> value, in setting order
    initialization: dict  # the initializer's record (the trim), {} without one
    not_carried: tuple = ()  # references and signals on inputs the FMU does not expose
    warnings: tuple = field(default_factory=tuple)  # the master's initialization warnings

    @property
    def scenario(self):
        return self.system.scenario


def _where(system: System, key: str) -> str:
    return f"{system.scenario.path}: export.{key}"


def _require(system: System, port: Port, key: str, causality: str) -> None:
    """``export.<key>`` names a variable of that causality, or a one-line UserError."""
    info = system.fmus.get(port.instance)
    if info is None or port.variable not in info.variables:
        raise UserError(
            f"{_where(system, key)}: {port}: no such variable (instances: {', '.join(system.fmus)})"
        )
    found = info.variables[port.variable].causality
    if found != causality:
        raise UserError(
            f"{_where(system, key)}: {port} is a{'n' if found[0] in 'aeiou' else ''} "
            f"{found}, expected an {causality}"
        )


def _chosen_inputs(system: System) -> list[Port]:
    unconnected = [
        Port(n, v)
        for n, info in system.fmus.items()
        for v in info.inputs()
        if Port(n, v) not in system.connected
    ]
    chosen = system.scenario.export.inputs
    if chosen is None:
        return unconnected
    for port in chosen:
        if port in system.connected:
            raise UserError(
                f"{_where(system, 'inputs')}: {port} is connected from "
                f"{system.connected[port]}; only unconnected inputs are exposed"
            )
        _require(system, port, "inputs", "input")
    return list(chosen)


def _chosen_outputs(system: System) -> list[Port]:
    chosen = system.scenario.export.outputs
    if chosen is None:
        return [
            p
            for p in record_ports(system)
            if system.fmus[p.instance].variables[p.variable].causality == "output"
        ]
    for port in chosen:
        _require(system, port, "outputs", "output")
    return list(chosen)


def exposed_names(ports) -> dict:
    """Port -> its name in the exported FMU: the variable name, or ``<instance>_<variable>``
    for every port whose variable name another exposed port shares."""
    count: dict[str, int] = {}
    for p in ports:
        count[p.variable] = count.get(p.variable, 0) + 1
    names = {
        p: p.variable if count[p.variable] == 1 else f"{p.instance}_{p.variable}" for p in ports
    }
    if len(set(names.values())) != len(names):
        clash = sorted(n for n in names.values() if list(names.values()).count(n) > 1)
        raise UserError(f"export: two exposed ports would both be named {clash[0]!r}")
    return names


def make_plan(system: System) -> ExportPlan:
    """Initialize the system once (instantiate, trim, propagate; no step) and record
    everything the exported FMU needs. Raises UserError for a bad ``[export]`` table and
    SimulationError if an FMU fails while initializing."""
    inputs, outputs = _chosen_inputs(system), _chosen_outputs(system)
    if not outputs:
        raise UserError(
            f"{system.scenario.path}: export: no output to expose "
            f"(export.outputs or record.variables name none)"
        )
    names = exposed_names([*inputs, *outputs])
    values: dict[Port, float] = {}
    for name in system.order:
        for param, value in system.parameters[name].items():
            values[Port(name, param)] = value
    master = Master(system)
    try:
        master.initialize()
        values.update(master.start_values)
        values.update(
            {
                port: value
                for port, value in master.algorithm.values().items()
                if port in system.connected
            }
        )  # the connected inputs as set
        starts = {p: values[p] if p in values else master.get(p) for p in inputs}
        starts.update({p: master.get(p) for p in outputs})
        initialization, warnings = dict(master.state.initialization), tuple(master.state.warnings)
    finally:
        master.close()
    bad = [f"{p}={v!r}" for p, v in values.items() if not math.isfinite(v)]
    if bad:
        raise UserError(
            f"export: start values are not finite after initialization: {', '.join(bad)}"
        )

    def exposed(port: Port) -> Exposed:
        info = system.fmus[port.instance]
        return Exposed(
            port,
            names[port],
            info.unit(port.variable) or "",
            info.variables[port.variable].description or "",
            float(starts[port]),
        )

    driven = [
        *(r.port for r in system.scenario.references),
        *(s.port for s in system.scenario.signals),
    ]
    not_carried = tuple(dict.fromkeys(p for p in driven if p not in inputs))
    return ExportPlan(
        system,
        tuple(exposed(p) for p in inputs),
        tuple(exposed(p) for p in outputs),
        values,
        initialization,
        not_carried,
        warnings,
    )
