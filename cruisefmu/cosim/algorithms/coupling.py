"""The coupling of a system as the algorithms see it: a typed plan built once from the
checked ``System`` and its instances (``Plan``: which output slot feeds which input
slot), and ``Coupling``, which owns the value buffers and moves every value between FMUs.

Slots: every connected output once, instance by instance in call order and within an
instance in model-description order (``Plan.outputs``); every connected input once, in
call order and connection order (``Plan.inputs``). The buffers are two flat ctypes arrays
over these slots; each instance's batched fmi2SetReal and fmi2GetReal use its own run of
slots (a view into the array, no copy). So all the connected values are in one array:
what an extrapolation keeps as history, a fixed-point iteration compares, a recorder reads.

Every FMI status worse than fmi2Warning raises through the instance (``Instance.fail``,
``Instance.step_failed``: ``FmuCallError``, or ``Terminated`` when an FMU ends the run).
"""

from __future__ import annotations

from collections.abc import Callable
from ctypes import c_double, c_void_p
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .. import interrupts
from ..fmi2 import WARNING, Buffers
from ..ports import Port

if TYPE_CHECKING:
    from ..instance import Instance


@dataclass(frozen=True)
class Link:
    """One connection: the output in slot ``output`` feeds the input in slot ``input``."""

    source: Port
    target: Port
    output: int
    input: int


@dataclass(frozen=True)
class Member:
    """One instance of the system, in call order. ``inputs``: its connected inputs (one
    fmi2SetReal, in this order, slots ``first_input`` on), each fed from the output slot
    in ``sources``; ``outputs``: its outputs that a connection reads (one fmi2GetReal,
    slots ``first_output`` on); ``feedthrough``: each of those outputs -> the connected
    inputs it depends on directly (the FMU's ModelStructure)."""

    name: str
    instance: Instance  # or the subclass the algorithm instantiated
    inputs: tuple
    sources: tuple
    first_input: int
    outputs: tuple
    first_output: int
    feedthrough: dict


@dataclass(frozen=True)
class Plan:
    """The coupling of a system: ``members`` in call order, the Port of every output slot
    and input slot, and the ``links`` between them (one per connection target)."""

    members: tuple
    outputs: tuple
    inputs: tuple
    links: tuple

    def member(self, name: str) -> Member:
        return next(m for m in self.members if m.name == name)

    def output_slots(self) -> dict:
        """Port -> output slot."""
        return {p: k for k, p in enumerate(self.outputs)}


def plan_of(system, instances: dict) -> Plan:
    """The plan of a checked ``System`` whose instances (name -> instance) exist."""
    read: dict[str, set] = {}  # instance -> its outputs that a connection reads
    for wired in system.inputs_of.values():
        for _, src in wired:
            read.setdefault(src.instance, set()).add(src.variable)
    outputs: list[Port] = []
    inputs: list[Port] = []
    links: list[Link] = []
    members: list[Member] = []
    first_output: dict[str, int] = {}
    own: dict[str, tuple[str, ...]] = {}
    for name in system.order:
        first_output[name] = len(outputs)
        own[name] = tuple(v for v in system.fmus[name].outputs() if v in read.get(name, ()))
        outputs += [Port(name, v) for v in own[name]]
    slot = {p: k for k, p in enumerate(outputs)}
    for name in system.order:
        connected = system.inputs_of[name]
        names = tuple(v for v, _ in connected)
        first_input = len(inputs)
        for variable, src in connected:
            links.append(Link(src, Port(name, variable), slot[src], len(inputs)))
            inputs.append(Port(name, variable))
        feed = system.fmus[name].feedthrough()
        members.append(
            Member(
                name,
                instances[name],
                names,
                tuple(slot[s] for _, s in connected),
                first_input,
                own[name],
                first_output[name],
                {o: frozenset(feed.get(o, ())) & frozenset(names) for o in own[name]},
            )
        )
    return Plan(tuple(members), tuple(outputs), tuple(inputs), tuple(links))


def _view(array, first: int, n: int):
    """Slots ``first .. first + n`` of a ctypes double array, sharing its memory."""
    return (c_double * n).from_buffer(array, first * 8) if n else (c_double * 0)()


class Node:
    """The moves of one member: ``set_inputs`` (its connected inputs from output slots, one
    fmi2SetReal), ``do_step`` (fmi2DoStep), ``get_outputs`` (one fmi2GetReal into its
    output slots). ``no_prior_state`` is fmi2DoStep's noSetFMUStatePriorToCurrentPoint:
    true unless an algorithm will roll the FMU back to an earlier state. ``set_values``:
    its connected inputs to values an algorithm computed; ``save``/``restore``: its FMU
    state (fmi2GetFMUstate/fmi2SetFMUstate, one state kept and overwritten)."""

    __slots__ = (
        "member",
        "instance",
        "component",
        "inputs",
        "outputs",
        "sources",
        "no_prior_state",
        "_state",
        "_set",
        "_do_step",
        "_get",
    )
    _state: c_void_p | None
    _do_step: Callable[..., int] | None

    def __init__(self, member: Member, outputs, inputs):
        inst = member.instance
        self.member, self.instance, self.component = member, inst, inst.component
        self._set, self._get = inst.fast_set_real, inst.fast_get_real
        self._do_step = getattr(inst, "fast_do_step", None)  # none in a Model Exchange instance
        self.inputs = Buffers(
            [inst.vr(v) for v in member.inputs],
            _view(inputs, member.first_input, len(member.inputs)),
        )
        self.outputs = Buffers(
            [inst.vr(v) for v in member.outputs],
            _view(outputs, member.first_output, len(member.outputs)),
        )
        self.sources = member.sources
        self.no_prior_state = 1
        self._state = None

    def set_inputs(self, source) -> None:
        """fmi2SetReal of the connected inputs from ``source``, indexed by output slot: the
        output buffer, or values an algorithm computed for the slots (e.g. extrapolated)."""
        buf = self.inputs
        if buf.n:
            buf.value[:] = [source[i] for i in self.sources]
            status = self._set(self.component, buf.vr, buf.size, buf.value)
            if status > WARNING:
                self.instance.fail("fmi2SetReal", status)

    def set_values(self, values) -> None:
        """fmi2SetReal of the connected inputs to ``values``, in the order of its inputs."""
        buf = self.inputs
        if buf.n:
            buf.value[:] = values
            status = self._set(self.component, buf.vr, buf.size, buf.value)
            if status > WARNING:
                self.instance.fail("fmi2SetReal", status)

    def save(self) -> None:
        """fmi2GetFMUstate: the state to come back to."""
        if self._state is None:
            self._state = c_void_p()
        self.instance.save_state(self._state)

    def restore(self) -> None:
        """fmi2SetFMUstate to the state ``save`` took."""
        assert self._state is not None  # a restore follows a save
        self.instance.restore_state(self._state)

    def free(self) -> None:
        """fmi2FreeFMUstate of the saved state, if any (never raises)."""
        if self._state is not None:
            self.instance.free_state(self._state)
            self._state = None

    def do_step(self, time_s: c_double, step_s: c_double) -> None:
        do_step = self._do_step
        assert do_step is not None  # only a Co-Simulation member is stepped this way
        status = do_step(self.component, time_s, step_s, self.no_prior_state)
        if status > WARNING:
            self.instance.step_failed(status)

    def get_outputs(self) -> None:
        buf = self.outputs
        if buf.n:
            status = self._get(self.component, buf.vr, buf.size, buf.value)
            if status > WARNING:
                self.instance.fail("fmi2GetReal", status)


class Coupling:
    """The value buffers of a plan and the moves over them: ``outputs`` and ``inputs``, the
    flat slot arrays; ``nodes``, one ``Node`` per member in call order; ``time_s`` and
    ``step_s``, the ctypes arguments of fmi2DoStep."""

    def __init__(self, plan: Plan):
        self.plan = plan
        self.outputs = (c_double * len(plan.outputs))()
        self.inputs = (c_double * len(plan.inputs))()
        self.nodes = tuple(Node(m, self.outputs, self.inputs) for m in plan.members)
        self.time_s, self.step_s = c_double(0.0), c_double(0.0)

    def propagate(self, when: str, passes: int | None = None) -> list[str]:
        """Read every connected output, then Gauss-Seidel passes over the call order (set
        each member's inputs, read its outputs) until no connected output changes, at most
        ``passes`` (one per member plus one by default). Returns the warning naming the
        outputs still changing after that (an algebraic loop), or no warning."""
        nodes, outputs = self.nodes, self.outputs
        for node in nodes:
            node.get_outputs()
        before = list(outputs)
        passes = passes or len(nodes) + 1
        for _ in range(passes):
            interrupts.check()
            for node in nodes:
                node.set_inputs(outputs)
                node.get_outputs()
            after = list(outputs)
            if after == before:
                return []
            moving = [
                str(p) for p, x, y in zip(self.plan.outputs, before, after, strict=True) if x != y
            ]
            before = after
        return [
            f"initialization: the connected values did not settle {when} after {passes} "
            f"passes (an algebraic loop?); still changing: {', '.join(moving[:6])}"
        ]

    def values(self) -> dict:
        """Port -> value of every connected output (as last read) and input (as last set)."""
        return {
            **dict(zip(self.plan.outputs, self.outputs, strict=True)),
            **dict(zip(self.plan.inputs, self.inputs, strict=True)),
        }

    def sampler(self, ports):
        """A function returning the values of ``ports`` now: connected outputs from the
        output slots, every other variable by one fmi2GetReal per instance."""
        slots = self.plan.output_slots()
        members = {m.name: m.instance for m in self.plan.members}
        extra: dict[str, list[str]] = {}  # instance -> recorded variables not in a slot
        for p in ports:
            if p not in slots and p.variable not in extra.setdefault(p.instance, []):
                extra[p.instance].append(p.variable)
        reads, where = [], {}
        for name, variables in extra.items():
            if variables:
                inst = members[name]
                buf = Buffers([inst.vr(v) for v in variables])
                reads.append((inst, buf))
                where.update({Port(name, v): (buf.value, k) for k, v in enumerate(variables)})
        picks = [(self.outputs, slots[p]) if p in slots else where[p] for p in ports]

        def sample(time_s: float | None = None) -> list[float]:  # the values now
            for inst, buf in reads:
                inst.get_many(buf)
            return [a[i] for a, i in picks]

        return sample
