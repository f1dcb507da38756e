"""What Gauss-Seidel, Jacobi and the adaptive step share (docs/master.md, "Input
extrapolation", "Fixed-point iteration"): a *sweep* of the members over one step
[t, t + h] with their inputs from the extrapolated history of the output slots
(``extrapolation``), fixed-point iteration of the step through saved FMU states
(``max_iterations``, settled within ``rtol``/``atol``), and the record of the coupling's
error (``ErrorRecord``: the mismatch of every connection, the largest local error).

``Sweeping`` is not an algorithm of its own: ``GaussSeidel`` (``sequential``: each member
steps after the ones before it in call order, whose new outputs it interpolates) and
``Jacobi`` (every member from the values at t) set the order. With constant extrapolation
and one iteration they step exactly as before, on their own short path.
"""

from __future__ import annotations

from typing import ClassVar

from ...errors import UserError
from .base import Algorithm, number, one_of, whole
from .extrapolation import ORDERS, History
from .input_derivatives import of_members

ERROR_OPTIONS = {
    "rtol": number(1e-4, above=0.0),
    "atol": number(1e-6, above=0.0),
}
"""The relative and absolute tolerance of every error measure (the adaptive step's local
error, the settling of an iteration): a connected value y is within them when its error
is at most atol + rtol * |y|, in y's unit."""

EXTRAPOLATION = one_of("constant", *ORDERS)


def require_fmu_state(system, who: str, why: str) -> None:
    """A one-line UserError naming every FMU of ``system`` that cannot get and set its FMU
    state (canGetAndSetFMUstate), which ``who`` needs for ``why``."""
    unable = [
        f"{name} ({info.path.name})"
        for name, info in system.fmus.items()
        if not getattr(info.description.coSimulation, "canGetAndSetFMUstate", False)
    ]
    if unable:
        raise UserError(
            f"{system.scenario.path}: {who}: {', '.join(unable)} cannot get and set "
            f"{'its' if len(unable) == 1 else 'their'} FMU state "
            f"(canGetAndSetFMUstate), which {why}"
        )


def jumping_slots(system, plan, ports) -> frozenset:
    """The output slots whose value may jump when the master writes ``ports``: the outputs
    that depend directly on a written input (the FMU's ModelStructure) or are of an FMU
    whose parameter was written, and, through the connections, those that depend directly
    on an input fed by one of them. Any other connected output that moves when the values
    are propagated again is a correction of the coupling at t (Jacobi's extrapolated inputs
    taking the outputs they extrapolated), not a discontinuity."""
    slots: set = set()
    frontier = [(p.instance, p.variable) for p in ports]
    while frontier:
        name, variable = frontier.pop()
        info = system.fmus[name]
        v = info.variables.get(variable)
        every = v is None or v.causality != "input"  # a parameter: any output may jump
        member = plan.member(name)
        feed = info.feedthrough()
        for k, output in enumerate(member.outputs):
            slot = member.first_output + k
            if slot not in slots and (every or variable in feed.get(output, ())):
                slots.add(slot)
                frontier += [
                    (link.target.instance, link.target.variable)
                    for link in plan.links
                    if link.output == slot
                ]
    return frozenset(slots)


class ErrorRecord:
    """The error of the coupling. Of a step: each connected output's *deviation*, |its
    value at t + h - the polynomial of its last points there| (what an input extrapolated
    from it was given for t + h, the zero-order hold's y(t) with constant extrapolation),
    and the **local error**, max over the outputs of deviation / (atol + rtol * |output|).
    Of the run: the largest local error of the steps kept, and per connection the largest
    **extrapolation mismatch**, the deviation of its source where the input was
    extrapolated (0 where the source had stepped: the input knew its value at t + h)."""

    def __init__(self, plan, rtol: float, atol: float, links):
        self.plan, self.rtol, self.atol = plan, rtol, atol
        self.links = tuple(links)  # the connections that are extrapolated
        self.slots = tuple(link.output for link in self.links)
        self.largest = [0.0] * len(self.links)
        self.last = [0.0] * len(plan.outputs)
        self.worst = 0.0

    def step_error(self, predicted, outputs, measured=None) -> float:
        """The local error of one step over the slots ``measured`` (all by default),
        ``predicted`` each output slot's polynomial at the end of the step; the deviations
        are kept for ``accept``."""
        rtol, atol = self.rtol, self.atol
        self.last = deviation = [abs(p - y) for p, y in zip(predicted, outputs, strict=True)]
        worst = 0.0
        for k in range(len(deviation)) if measured is None else measured:
            e = deviation[k] / (atol + rtol * abs(outputs[k]))
            if e > worst:
                worst = e
        return worst

    def accept(self, error: float) -> None:
        """The last step is kept: its error and mismatches count."""
        if error > self.worst:
            self.worst = error
        last = self.last
        self.largest = [
            a if a > last[o] else last[o] for a, o in zip(self.largest, self.slots, strict=True)
        ]

    def report(self) -> dict:
        per = {str(link.target): 0.0 for link in self.plan.links}
        per.update({str(link.target): d for link, d in zip(self.links, self.largest, strict=True)})
        return {
            "largest_local_error": self.worst,
            "rtol": self.rtol,
            "atol": self.atol,
            "largest_mismatch": per,
        }


class Sweeping(Algorithm):
    """Members stepped over [t, t + h] with extrapolated inputs, iterated when asked."""

    sequential: ClassVar[bool] = True
    options = {"extrapolation": EXTRAPOLATION, "max_iterations": whole(1, 1), **ERROR_OPTIONS}

    @classmethod
    def solves_loops(cls, options) -> bool:
        return {**cls.defaults(), **options}.get("max_iterations", 1) > 1

    @classmethod
    def check(cls, system) -> None:
        if cls.solves_loops(system.scenario.algorithm.options):
            require_fmu_state(
                system,
                f"algorithm {cls.name!r} with max_iterations > 1",
                "an iteration rolls each step back through",
            )

    def setup(self, plan) -> None:
        super().setup(plan)
        # a subclass with options of its own steps as the defaults here say
        s = {**{k: o.default for k, o in Sweeping.options.items()}, **self.settings}
        self.order = ORDERS[s["extrapolation"]]
        self.max_iterations = s["max_iterations"]
        self.rtol, self.atol = s["rtol"], s["atol"]
        self.history = History(self.order)
        self.rejected = self.iterated = self.unsettled = 0
        position = {m.name: k for k, m in enumerate(plan.members)}
        self.routes = []
        backward = []
        for k, member in enumerate(plan.members):
            route = [
                (o, self.sequential and position[plan.outputs[o].instance] < k)
                for o in member.sources
            ]
            self.routes.append(route)
            backward += [
                link
                for link in plan.links[member.first_input : member.first_input + len(member.inputs)]
                if not route[link.input - member.first_input][1]
            ]
        self.errors = ErrorRecord(plan, self.rtol, self.atol, backward)
        behind = {plan.inputs[link.input].instance for link in backward}
        self.behind = (
            tuple(n for n in self.coupling.nodes if n.member.name in behind)
            if self.sequential
            else ()
        )
        self.fast = self.order == 0 and self.max_iterations == 1
        # per node: the FMU takes the polynomials (canInterpolateInputs), or None: the mean
        self.derivatives = of_members(self.system, self.coupling, self.order)
        self.taylor = any(d is not None for d in self.derivatives)
        self._jumping: dict = {}  # written ports -> the slots that may jump
        if self.max_iterations > 1:
            for node in self.coupling.nodes:
                node.no_prior_state = 0

    def propagate(self, when: str) -> list[str]:
        return self.coupling.propagate(when, None if self.max_iterations == 1 else self._passes())

    def start(self, time_s: float) -> None:
        self.history.restart(time_s, self.coupling.outputs)

    def inputs_changed(self, time_s: float, ports: tuple) -> None:
        """The master wrote inputs at ``time_s``: with a history (or an iteration) the
        connected values are propagated again, so the step starts from the outputs after
        the write, and the history of each output that jumped there (one the write reaches
        by direct feedthrough, ``jumping_slots``) begins there; the others keep their
        points, the last one corrected."""
        if not self.fast:
            self.coupling.propagate("after the inputs changed", self._passes())
            jumping = self._jumping.get(ports)
            if jumping is None:
                jumping = self._jumping[ports] = jumping_slots(self.system, self.plan, ports)
            self.history.jumped(self.coupling.outputs, jumping)

    def _passes(self) -> int:
        """Propagation passes: one per member plus one, or more when iterating."""
        return max(self.max_iterations, len(self.coupling.nodes) + 1)

    # ------------------------------------------------------------------ a step
    def do_step(self, time_s: float, step_s: float) -> None:
        self.step(time_s, step_s)
        self.errors.accept(self.last_error)
        self.iterated += self.last_iterated
        self.history.push(time_s + step_s, self.coupling.outputs)
        self.steps += 1

    def fast_error(self, before) -> None:
        """After a step of the short path (the outputs held): ``before``, the outputs at t."""
        errors = self.errors
        errors.accept(errors.step_error(before, self.coupling.outputs))

    def step(self, time_s: float, step_s: float, saved: bool = False) -> None:
        """Every member from ``time_s`` to ``time_s + step_s`` (iterated when asked, from
        the FMU states saved now or, ``saved``, already); ``last_error``: the step's local
        error, ``last_iterated``: whether it took more than one pass."""
        coupling = self.coupling
        coupling.time_s.value, coupling.step_s.value = time_s, step_s
        weights = self.history.weights(time_s, step_s, self.taylor)
        nodes = coupling.nodes
        self.last_iterated = False
        if self.max_iterations == 1:
            self._sweep(weights, False)
        else:
            if not saved:
                for node in nodes:
                    node.save()
            previous = None
            for k in range(self.max_iterations):
                if k:
                    for node in nodes:
                        node.restore()
                self._sweep(weights, k > 0)
                now = list(coupling.outputs)
                if previous is not None and self._settled(previous, now):
                    break
                previous = now
            else:
                self.unsettled += 1
            self.last_iterated = k > 0
        self.last_weights = weights
        self.last_error = self.errors.step_error(
            weights.end, coupling.outputs, self.history.measured()
        )

    def _settled(self, before, after) -> bool:
        rtol, atol = self.rtol, self.atol
        return all(abs(a - b) <= atol + rtol * abs(b) for a, b in zip(before, after, strict=True))

    def _sweep(self, w, iterating: bool) -> None:
        """One pass: each member's inputs set to the mean of their polynomials over the
        step (an input whose source has stepped, or every input in an iteration after the
        first, interpolated through the source's new output), or, for an FMU that
        interpolates its inputs, to their value and derivatives at t (``_give``),
        fmi2DoStep, then its inputs set to their values at the end of the step (the
        source's new output, or the extrapolation to t + h), so an output read then has the
        state and the inputs of t + h, and the outputs read. Gauss-Seidel: once all have
        stepped, the members with extrapolated inputs take the sources' outputs at t + h (no
        connected output of theirs depends on those directly, or the call order would
        differ; a recorded one may, as the Airframe's load factors on the thrust)."""
        coupling = self.coupling
        out, t, h = coupling.outputs, coupling.time_s, coupling.step_s
        mean, end, interpolated = w.mean, w.end, w.interpolated
        if self.sequential:
            for node, route, given in zip(
                coupling.nodes, self.routes, self.derivatives, strict=True
            ):
                if given is None:
                    node.set_values(
                        [
                            interpolated(o, out[o]) if ahead or iterating else mean[o]
                            for o, ahead in route
                        ]
                    )
                else:
                    self._give(node, given, route, w, iterating)
                node.do_step(t, h)
                node.set_values([out[o] if ahead or iterating else end[o] for o, ahead in route])
                node.get_outputs()
            for node in self.behind:  # every output at t + h known: the inputs take them
                node.set_inputs(out)
            return
        nodes = coupling.nodes
        for node, route, given in zip(nodes, self.routes, self.derivatives, strict=True):
            if given is None:
                node.set_values(
                    [interpolated(o, out[o]) if iterating else mean[o] for o, _ in route]
                )
            else:
                self._give(node, given, route, w, iterating)
        for node in nodes:
            node.do_step(t, h)
        for node, route in zip(nodes, self.routes, strict=True):
            node.set_values([out[o] if iterating else end[o] for o, _ in route])
            node.get_outputs()

    def _give(self, node, given, route, w, iterating: bool) -> None:
        """The inputs of an FMU that interpolates them: each continuous one's polynomial
        at t (its value, fmi2SetReal) and its derivatives there (one
        fmi2SetRealInputDerivatives), through the source's new output where it has stepped
        (or in an iteration); any other input the mean, as for the other FMUs."""
        out = self.coupling.outputs
        values, derivatives = [], []
        for (o, ahead), taylor in zip(route, given.mask, strict=True):
            through = ahead or iterating
            if taylor:
                y, d1, d2 = w.taylor_through(o, out[o]) if through else w.taylor(o)
                values.append(y)
                derivatives.append((d1, d2))
            else:
                values.append(w.interpolated(o, out[o]) if through else w.mean[o])
        node.set_values(values)
        given.set(derivatives)

    # ------------------------------------------------------------------ the end
    def report(self) -> dict:
        if not hasattr(self, "errors"):  # the run ended before setup (a signal while loading)
            return super().report()
        return {
            "steps": self.steps,
            "rejected": self.rejected,
            "iterated": self.iterated,
            **({"unsettled": self.unsettled} if self.max_iterations > 1 else {}),
            **self.errors.report(),
            **(
                {
                    "input_derivatives": [
                        node.member.name
                        for node, d in zip(self.coupling.nodes, self.derivatives, strict=True)
                        if d is not None
                    ]
                }
                if self.taylor
                else {}
            ),
        }

    def close(self) -> None:
        for node in getattr(getattr(self, "coupling", None), "nodes", ()):
            node.free()
