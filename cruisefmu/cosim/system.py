"""The system blueprint: FMU model descriptions, checked wiring, call order.

Kept apart from running (``cruisefmu.cosim.master``): nothing here instantiates an FMU.
Checks: every FMU file readable, FMI 2.0 or 3.0 (a system may mix them) and
Co-Simulation (``fmu_info.read_fmu``, whose names this module re-exports); every
connected or recorded variable exists with the right causality; Real (or FMI 3.0's
Float64) to Real; equal declared units; no input connected twice; parameters (inline,
from a parameter file or ``--set``) exist and are tunable or fixed (not constant, not
calculated, not an input or output); start values and ``--set`` target parameters or
unconnected inputs; references drive unconnected inputs or tunable parameters; the
scenario's initializer and algorithm accept the system. Inputs that are neither
connected, set nor driven are listed in ``System.unset_inputs``
(the CLI warns, ``--strict`` refuses).

Value layers, lowest first (docs/scenarios.md): parameter file, inline
parameters, ``--set`` parameters (all set before initialization), then in
initialization mode the initializer (e.g. the flight trim, which overwrites file
and inline values of the variables it writes, but not a ``--set`` value),
``initial.start_values`` and ``--set`` inputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..errors import UserError
from .algorithms import algorithm_class
from .fmu_info import FLOAT_TYPES as FLOAT_TYPES
from .fmu_info import FmuInfo as FmuInfo
from .fmu_info import read_fmu as read_fmu
from .fmu_info import start_value as start_value
from .fmu_info import value_type as value_type
from .fmu_info import variable_rows as variable_rows
from .records import Port, Reference, Scenario


@dataclass(frozen=True)
class System:
    scenario: Scenario
    fmus: dict  # instance -> FmuInfo
    order: tuple  # instance names in Gauss-Seidel call order
    inputs_of: dict  # instance -> list of (input variable, source Port)
    parameters: dict = field(default_factory=dict)  # instance -> {name: value}, all layers merged
    explicit: dict = field(default_factory=dict)  # Port -> value of a --set parameter
    overrides: dict = field(default_factory=dict)  # Port -> value: --set of unconnected inputs
    references: dict = field(default_factory=dict)  # Port -> events sorted by time
    connected: dict = field(default_factory=dict)  # input Port -> source Port
    driven: tuple = ()  # Ports written by references and signals during the run
    unset_inputs: tuple = ()  # (Port, start value): inputs not connected, set or driven

    def variable(self, port: Port):
        return self.fmus[port.instance].variables[port.variable]

    def variables(self) -> list[dict]:
        """Every instance's variables before a run, in instance and value-reference order:
        ``instance``, ``name`` and ``port`` (``instance.name``), ``causality``,
        ``variability``, ``type``, ``unit``, ``start`` (the FMU's), ``value`` (what the
        scenario sets before the initializer: a parameter's merged value, a start value or
        ``--set`` input; None otherwise), ``connected_from`` (an input's source port) and
        ``description``."""
        sc = self.scenario
        rows = []
        for name, info in self.fmus.items():
            for row in variable_rows(info):
                port = Port(name, row["name"])
                value = self.parameters.get(name, {}).get(row["name"])
                value = self.overrides.get(port, sc.start_values.get(port, value))
                source = self.connected.get(port)
                rows.append(
                    {
                        "instance": name,
                        "port": str(port),
                        **row,
                        "value": value,
                        "connected_from": str(source) if source is not None else None,
                    }
                )
        return rows


def require_port(fmus: dict, port: Port, where: str, causalities=None):
    """The variable ``port`` names among ``fmus`` ({instance: FmuInfo}), of one of
    ``causalities`` if given; a one-line UserError naming ``where`` otherwise."""
    if port.instance not in fmus:
        raise UserError(
            f"{where}: unknown instance {port.instance!r} (instances: {', '.join(fmus)})"
        )
    info = fmus[port.instance]
    if port.variable not in info.variables:
        raise UserError(f"{where}: {info.path.name} has no variable {port.variable!r}")
    v = info.variables[port.variable]
    if causalities and v.causality not in causalities:
        raise UserError(
            f"{where}: {port} is a{'n' if v.causality[0] in 'aeiou' else ''} "
            f"{v.causality}, expected {' or '.join(causalities)}"
        )
    return v


def check_parameter(fmus: dict, port: Port, value: float, where: str) -> None:
    v = require_port(fmus, port, where)
    if v.causality != "parameter" or v.variability not in ("fixed", "tunable"):
        raise UserError(
            f"{where}: {port} is not a tunable or fixed parameter (causality "
            f"{v.causality}, variability {v.variability})"
        )
    fmus[port.instance].check_value(port, value, where)


def _check_settable(fmus: dict, connected: dict, port: Port, where: str) -> str:
    """A start value target: a fixed/tunable parameter or an unconnected input.
    Returns the causality."""
    v = require_port(fmus, port, where)
    if v.causality == "input":
        if port in connected:
            raise UserError(
                f"{where}: {port} is connected from {connected[port]}; its value "
                f"comes from the connection"
            )
        return "input"
    if v.causality == "parameter" and v.variability in ("fixed", "tunable"):
        return "parameter"
    raise UserError(
        f"{where}: {port} is not a tunable or fixed parameter or an unconnected "
        f"input (causality {v.causality}, variability {v.variability})"
    )


def _uses(scenario: Scenario, name: str) -> dict:
    """Variable of instance ``name`` -> the causalities the scenario needs it to have."""
    need: dict[str, set] = {}
    for c in scenario.connections:
        if c.source.instance == name:
            need.setdefault(c.source.variable, set()).add("output")
        for t in c.targets:
            if t.instance == name:
                need.setdefault(t.variable, set()).add("input")
    spec = scenario.instances[name]
    for param in spec.all_parameters:
        need.setdefault(param, set()).add("parameter")
    return need


def _check_swap(scenario: Scenario, name: str, info: FmuInfo) -> None:
    """A --swap FMU must have the ports the scenario wires and the parameters it sets:
    one line naming the swap and every missing or mismatched port."""
    missing, wrong = [], []
    for var, causalities in _uses(scenario, name).items():
        v = info.variables.get(var)
        if v is None:
            missing.append(f"{var} ({'/'.join(sorted(causalities))})")
        elif v.causality not in causalities:
            wrong.append(
                f"{var} is {'an' if v.causality[0] in 'aeiou' else 'a'} {v.causality}, "
                f"expected {' or '.join(sorted(causalities))}"
            )
    if missing or wrong:
        parts = ([f"missing {', '.join(missing)}"] if missing else []) + wrong
        raise UserError(
            f"{scenario.named('swap', name)} {name}={info.path}: {info.path.name} "
            f"does not fit instance {name!r} of {scenario.path.name}: "
            f"{'; '.join(parts)}"
        )


def _order(scenario: Scenario, fmus: dict, edges: list) -> tuple:
    """Topological order of the direct-feedthrough graph (an edge A -> B: a connection from A
    into an input of B on which an output of B that a connection reads depends directly);
    declaration order breaks ties and cycles (docs/master.md)."""
    if scenario.algorithm.order:
        rest = [n for n in fmus if n not in scenario.algorithm.order]
        return tuple(scenario.algorithm.order) + tuple(rest)
    names = list(fmus)
    after: dict[str, set[str]] = {n: set() for n in names}
    for src, dst in edges:
        if src != dst:
            after[dst].add(src)
    order: list[str] = []
    while len(order) < len(names):
        ready = [n for n in names if n not in order and after[n] <= set(order)]
        if not ready:  # a cycle: fall back to declaration order for the rest
            ready = [n for n in names if n not in order][:1]
        order.append(ready[0])
    return tuple(order)


def algebraic_loop(connections, feed: dict) -> list:
    """The first cycle of direct feedthrough among the connected variables, as the list of
    Ports around it (the first repeated at the end), or [] without one. Edges: each
    connection from its output to its inputs, and inside an instance from an input to the
    outputs that depend on it directly (``feed``: instance -> FmuInfo.feedthrough())."""
    after: dict = {}
    for c in connections:
        for target in c.targets:
            after.setdefault(c.source, []).append(target)
            after.setdefault(target, []).extend(
                Port(target.instance, out)
                for out, deps in feed[target.instance].items()
                if target.variable in deps
            )
    done, on_path = set(), {}
    for root in after:
        if root in done:
            continue
        path, stack = [root], [iter(after[root])]
        on_path[root] = 0
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                node = path.pop()
                stack.pop()
                del on_path[node]
                done.add(node)
            elif nxt in on_path:
                return path[on_path[nxt] :] + [nxt]
            elif nxt not in done:
                on_path[nxt] = len(path)
                path.append(nxt)
                stack.append(iter(after.get(nxt, ())))
    return []


def check_connection(fmus: dict, source: Port, target: Port, where: str) -> None:
    """One connection: an output to an input, of one type and one unit; a one-line
    UserError naming ``where`` otherwise."""
    src = require_port(fmus, source, f"{where}: from", ("output",))
    dst = require_port(fmus, target, f"{where}: to", ("input",))
    if value_type(src) != value_type(dst):
        raise UserError(
            f"{where}: type mismatch, {source} is {src.type} but {target} is {dst.type}"
        )
    su, du = (
        fmus[source.instance].unit(source.variable),
        fmus[target.instance].unit(target.variable),
    )
    if su is not None and du is not None and su != du:
        raise UserError(f"{where}: unit mismatch, {source} is in {su!r} but {target} is in {du!r}")


def build_system(scenario: Scenario) -> System:
    where = str(scenario.path)
    fmus = {}
    for name, spec in scenario.instances.items():
        key = (
            f"{scenario.named('swap', name)} {name}=..."
            if spec.original_fmu is not None
            else f"{where}: instances.{name}.fmu"
        )
        fmus[name] = read_fmu(spec.fmu, name, key)
        if spec.original_fmu is not None:
            _check_swap(scenario, name, fmus[name])
    inputs_of: dict[str, list[tuple[str, Port]]] = {name: [] for name in fmus}
    connected: dict[Port, Port] = {}
    edges = []
    feed = {name: info.feedthrough() for name, info in fmus.items()}
    read = {c.source for c in scenario.connections}  # the outputs a connection reads
    for i, c in enumerate(scenario.connections):
        w = f"{where}: {scenario.block('connections', i)}"
        require_port(fmus, c.source, f"{w}: from", ("output",))
        for target in c.targets:
            check_connection(fmus, c.source, target, w)
            if target in connected:
                raise UserError(
                    f"{w}: to: input {target} is already connected from {connected[target]}"
                )
            connected[target] = c.source
            inputs_of[target.instance].append((target.variable, c.source))
            if any(
                target.variable in deps and Port(target.instance, out) in read
                for out, deps in feed[target.instance].items()
            ):
                edges.append((c.source.instance, target.instance))

    loop = algebraic_loop(scenario.connections, feed)
    alg = scenario.algorithm
    if loop and not (alg.iterate_loops or algorithm_class(alg.method).solves_loops(alg.options)):
        raise UserError(
            f"{where}: connections: an algebraic loop of direct feedthrough, "
            f"{' -> '.join(map(str, loop))} (each output depends directly on the "
            "input before it, ModelStructure); break it, set algorithm."
            "max_iterations > 1 to iterate every step (gauss-seidel, jacobi), or "
            "algorithm.iterate_loops = true to iterate it at initialization only"
        )

    parameters, explicit, overrides = {}, {}, {}
    for name, spec in scenario.instances.items():
        if spec.parameter_file is not None:
            for param, value in spec.file_parameters.items():
                check_parameter(
                    fmus, Port(name, param), value, f"{spec.parameter_file}: parameters.{param}"
                )
        for param, value in spec.parameters.items():
            check_parameter(
                fmus, Port(name, param), value, f"{where}: instances.{name}.parameters.{param}"
            )
        parameters[name] = dict(spec.all_parameters)
    for port, value in scenario.settings.items():
        kind = _check_settable(fmus, connected, port, f"{scenario.named('set')} {port}")
        fmus[port.instance].check_value(port, value, f"{scenario.named('set')} {port}")
        if kind == "parameter":
            parameters[port.instance][port.variable] = value
            explicit[port] = value
        else:
            overrides[port] = value
    for port, value in scenario.start_values.items():
        _check_settable(fmus, connected, port, f"{where}: initial.start_values.{port}")
        fmus[port.instance].check_value(port, value, f"{where}: initial.start_values.{port}")

    events: dict[Port, list[Reference]] = {}
    for i, ref in enumerate(scenario.references):
        label = f"{where}: {scenario.block('references', i)}"
        _check_driven(fmus, connected, ref.port, f"{label}: variable")
        if ref.in_degrees and fmus[ref.port.instance].unit(ref.port.variable) not in (
            "rad",
            "rad/s",
        ):
            raise UserError(
                f"{label}: delta_deg/value_deg need a variable in "
                f"rad, {ref.port} is in {fmus[ref.port.instance].unit(ref.port.variable)!r}"
            )
        events.setdefault(ref.port, []).append(ref)
    references = {p: tuple(sorted(evs, key=lambda e: e.time_s)) for p, evs in events.items()}
    for signal in scenario.signals:
        named = f"{scenario.named('signals')} {signal.port}"
        _check_driven(fmus, connected, signal.port, named)
        if signal.port in references:
            raise UserError(
                f"{named}: the input is already driven by the "
                f"scenario's references; one driver per input"
            )
    driven = tuple(dict.fromkeys([*references, *(s.port for s in scenario.signals)]))
    record_key = scenario.change_names.get("record", f"{where}: record.variables")
    for port in scenario.record:
        require_port(
            fmus,
            port,
            f"{record_key} {str(port)!r}" if "record" in scenario.change_names else record_key,
        )
    system = System(
        scenario,
        fmus,
        _order(scenario, fmus, edges),
        inputs_of,
        parameters,
        explicit,
        overrides,
        references,
        connected,
        driven,
    )
    if scenario.initializer is not None:
        scenario.initializer.check(system)
    algorithm_class(scenario.algorithm.method).check(system)
    written = set(connected) | set(overrides) | set(scenario.start_values) | set(driven)
    if scenario.initializer is not None:
        written |= set(getattr(scenario.initializer, "writes", lambda s: ())(system))
    unset = tuple(
        (Port(name, v), _start(info.variables[v]))
        for name, info in fmus.items()
        for v in info.inputs()
        if Port(name, v) not in written
    )
    return replace(system, unset_inputs=unset)


def _start(variable):
    """A variable's declared start value as a number where it is one."""
    try:
        return float(variable.start)
    except (TypeError, ValueError):
        return variable.start


def _check_driven(fmus: dict, connected: dict, port: Port, where: str) -> None:
    """A reference or signal target: an unconnected input or a tunable parameter."""
    v = require_port(fmus, port, where, ("input", "parameter"))
    if v.causality == "parameter" and v.variability != "tunable":
        raise UserError(
            f"{where}: {port} is a {v.variability} parameter; references drive "
            f"unconnected inputs or tunable parameters"
        )
    if port in connected:
        raise UserError(
            f"{where}: {port} is connected from {connected[port]}; references "
            f"drive unconnected inputs only"
        )
