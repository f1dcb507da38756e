"""Model Exchange: every instance whose FMU offers Model Exchange, integrated together as one
ODE by SUNDIALS CVODE, error-controlled with the scenario's ``rtol`` and ``atol``
(docs/master.md, "The model-exchange algorithm").

* The state vector is the Model Exchange members' states, member after member in call
  order; each state's absolute tolerance is ``atol`` times its nominal
  (fmi2GetNominalsOfContinuousStates).
* Every evaluation of the right-hand side (and of the event indicators) sets the time and
  the states of every member, then evaluates the connections in call order (the plan's order,
  from the declared direct feedthrough): each member's connected inputs from the outputs so
  far, then its outputs; members fed from later in the order (or from themselves) get their
  inputs again at the end; then each member's derivatives (or indicators).
* Events: a state event where an event indicator changes sign (CVODE's root finding); a
  time event at a communication point where the master wrote inputs or parameters (a
  reference step, a signal, a timed event: ``inputs_changed``), where a member asked for one
  (fmi2CompletedIntegratorStep) or where a Co-Simulation member's outputs changed; and at the
  earliest nextEventTime a member gave at its last event (inside a step). At an
  event every member enters event mode, the event iteration runs (fmi2NewDiscreteStates of
  every member, then the connections, until no member needs more and no connected value
  changes) and CVODE starts again from there. A member that asks to end the simulation
  (terminateSimulation) ends the run at that time (``Terminated``).
* A Co-Simulation member (an FMU without Model Exchange) is stepped at each communication
  point t with its inputs at t (fmi2DoStep(t, h)); its outputs, read at t, are held over
  [t, t + h], and those it gives at t + h act from there, a time event when they changed.
"""

from __future__ import annotations

import ctypes
import math
from ctypes import c_double, c_size_t, c_void_p
from typing import Any

from ...errors import UserError
from ..fmi2 import DISCARD, WARNING
from ..instance import SimulationError, Terminated
from .base import Algorithm, number
from .cvode import Cvode, Recoverable, SolverError
from .me_instance import CONTINUOUS, ModelExchangeInstance, ModelExchangeInstance3

MAX_EVENT_ITERATIONS = 20


def _address(pointer) -> int:
    return ctypes.cast(pointer, c_void_p).value or 0


class ModelExchange(Algorithm):
    name = "model-exchange"
    options = {"rtol": number(1e-6, above=0.0), "atol": number(1e-6, above=0.0)}
    # the solver: Cvode's interface (advance, reinit, statistics, free, x, time); the
    # comparison of docs/decisions.md puts scipy's methods behind it (benchmarks/)
    solver_class = Cvode

    @staticmethod
    def integrates(info) -> bool:
        """Whether the FMU's equations join the ODE: it offers Model Exchange (FMI 2.0 or
        3.0)."""
        return info.description.modelExchange is not None

    @classmethod
    def check(cls, system) -> None:
        if not any(cls.integrates(info) for info in system.fmus.values()):
            fmus = ", ".join(f"{n} ({i.path.name})" for n, i in system.fmus.items())
            raise UserError(
                f'{system.scenario.path}: algorithm.method = "model-exchange": no '
                f"instance's FMU offers Model Exchange ({fmus}); use gauss-seidel or "
                "jacobi"
            )

    def __init__(self, system, options=None):
        super().__init__(system, options)
        self.me, self.cs, self.nx, self.nz = [], [], 0, 0
        self.solver: Any = None  # a solver_class from the initial event on
        self.counts = {"state_events": 0, "time_events": 0, "event_iterations": 0}
        self.totals: dict = {}
        self._pending = False
        self._placed = None  # (t, the states' bytes) of the last _place
        self.next_event_s = math.inf  # the earliest nextEventTime a member gave

    def instantiate(self, name: str, pool=None):
        """A Model Exchange instance where the FMU offers it (never pooled; of its FMI
        version), else the base's Co-Simulation instance."""
        info = self.system.fmus[name]
        if not self.integrates(info):
            return super().instantiate(name, pool)
        if info.description.fmiVersion.startswith("3."):
            return ModelExchangeInstance3(name, self.system)
        return ModelExchangeInstance(name, self.system)

    # ------------------------------------------------------------------ setup
    def setup(self, plan) -> None:
        super().setup(plan)
        nodes = self.coupling.nodes
        self.me = [n for n in nodes if n.instance.interface == "modelExchange"]
        self.cs = [n for n in nodes if n.instance.interface != "modelExchange"]
        self.state_at, self.indicator_at = [], []
        for node in self.me:
            self.state_at.append(self.nx)
            self.indicator_at.append(self.nz)
            self.nx, self.nz = self.nx + node.instance.nx, self.nz + node.instance.nz
        order = {m.name: k for k, m in enumerate(plan.members)}
        fed_back = {
            link.target.instance
            for link in plan.links
            if order[link.source.instance] >= order[link.target.instance]
        }
        self.again = [n for n in self.me if n.member.name in fed_back]
        self.x = (c_double * max(self.nx, 1))()
        self.nominal = (c_double * max(self.nx, 1))()

    # ------------------------------------------------------------------ the ODE
    def _place(self, t: float, x_address: int) -> None:
        """Time and states into every member, then the connections; nothing when they are
        those of the last call (CVODE evaluates the indicators at tout, then the step ends
        there) and nothing else happened since (``_placed`` is cleared at events and steps)."""
        key = (t, ctypes.string_at(x_address, 8 * self.nx))
        if key == self._placed:
            return
        self._placed = key
        time = c_double(t)
        for node, k in zip(self.me, self.state_at, strict=True):
            inst = node.instance
            status = inst.fast_set_time(node.component, time)
            if status > WARNING:
                inst.fail("fmi2SetTime", status)
            if inst.nx:
                status = inst.fast_set_states(
                    node.component, c_void_p(x_address + 8 * k), c_size_t(inst.nx)
                )
                if status > WARNING:
                    inst.fail("fmi2SetContinuousStates", status)
        self._connect()

    def _connect(self) -> None:
        """The connections in call order: each Model Exchange member's inputs, then its
        outputs (a Co-Simulation member's outputs are held); the fed-back inputs again."""
        outputs = self.coupling.outputs
        for node in self.me:
            node.set_inputs(outputs)
            node.get_outputs()
        for node in self.again:
            node.set_inputs(outputs)

    def _evaluate(self, t, x, out, at: list, fast: str, count: str, call: str) -> None:
        self._place(t, _address(x))
        base = _address(out)
        for node, k in zip(self.me, at, strict=True):
            inst = node.instance
            n = getattr(inst, count)
            if n:
                status = getattr(inst, fast)(node.component, c_void_p(base + 8 * k), c_size_t(n))
                if status == DISCARD:  # the solver tries a smaller step (FMI 2.0, 2.1.3)
                    raise Recoverable(f"instance {inst.name!r}: {call}: {inst.last_text()}")
                if status > WARNING:
                    inst.fail(call, status)

    def _rhs(self, t, x, dx) -> None:
        self._evaluate(t, x, dx, self.state_at, "fast_derivatives", "nx", "fmi2GetDerivatives")

    def _roots(self, t, x, z) -> None:
        self._evaluate(
            t, x, z, self.indicator_at, "fast_indicators", "nz", "fmi2GetEventIndicators"
        )

    # ------------------------------------------------------------------ events
    def _event(self, t: float) -> None:
        """Every member in event mode, the event iteration, continuous-time mode again; the
        solver starts (again) at t from the members' states."""
        self._placed = None
        for node in self.me:
            node.instance.enter_event_mode()
        outputs = self.coupling.outputs
        for _ in range(MAX_EVENT_ITERATIONS):
            self.counts["event_iterations"] += 1
            needed = False
            for node in self.me:
                info = node.instance.new_discrete_states()
                if info.terminateSimulation:
                    inst = node.instance
                    raise Terminated(
                        inst.name,
                        inst.last_text() or "the FMU ended the simulation (terminateSimulation)",
                        time_s=t,
                    )
                needed |= bool(info.newDiscreteStatesNeeded)
            before = list(outputs)
            self._connect()
            if not needed and list(outputs) == before:
                break
        else:
            raise SimulationError(
                f"model-exchange: the event iteration at t={t:g} s did not "
                f"settle after {MAX_EVENT_ITERATIONS} rounds"
            )
        self.next_event_s = min(
            [
                n.instance.info_buffer.nextEventTime
                for n in self.me
                if n.instance.info_buffer.nextEventTimeDefined
                and n.instance.info_buffer.nextEventTime > t
            ],
            default=math.inf,
        )
        for node, k in zip(self.me, self.state_at, strict=True):
            inst = node.instance
            inst.enter_continuous_time_mode()
            if inst.nx:
                inst.states(self.x, k)
                inst.nominals(self.nominal, k)
        atol = [self.settings["atol"] * abs(self.nominal[i]) for i in range(self.nx)]
        if self.solver is None:
            self.solver = self.solver_class(
                self.nx, self.nz, self._rhs, self._roots, t, self.x, self.settings["rtol"], atol
            )
        else:
            self._add_statistics()
            self.solver.reinit(t, self.x, atol)

    def _add_statistics(self) -> None:
        for key, value in self.solver.statistics().items():  # CVODE's restart at 0
            self.totals[key] = self.totals.get(key, 0) + value

    # ------------------------------------------------------------------ the run
    def start(self, time_s: float) -> None:
        """The initial event: the members' modes, then CVODE from the initial states."""
        self._event(time_s)

    def inputs_changed(self, time_s: float, ports: tuple) -> None:
        self._pending = True

    def do_step(self, time_s: float, step_s: float) -> None:
        coupling, end = self.coupling, time_s + step_s
        self._placed = None  # the master may have written inputs since
        if self._pending or any(n.instance.mode != CONTINUOUS for n in self.me):
            self._pending = False  # the members are at time_s since the last step
            self.counts["time_events"] += 1
            self._event(time_s)
        if self.cs:  # stepped at the communication point; their outputs held over the step
            coupling.time_s.value, coupling.step_s.value = time_s, step_s
            for node in self.cs:
                node.set_inputs(coupling.outputs)
                node.do_step(coupling.time_s, coupling.step_s)
        while True:  # to the end of the step, stopping at each state and time event
            t, roots = self._advance(min(end, self.next_event_s))
            if not roots and t != self.next_event_s:
                break
            self.counts["state_events" if roots else "time_events"] += 1
            self._place(t, _address(self.solver.x))
            self._event(t)
            if t >= end:
                break
        self._place(end, _address(self.solver.x))
        for node in self.me:
            enter, ended = node.instance.completed_integrator_step()
            if ended:
                raise Terminated(node.instance.name, node.instance.last_text(), time_s=end)
            self._pending |= enter
        if self.cs:
            before = list(coupling.outputs)
            for node in self.cs:
                node.get_outputs()
            self._pending |= list(coupling.outputs) != before
        self.steps += 1

    def _advance(self, end: float):
        try:
            return self.solver.advance(end)
        except Recoverable as exc:  # discarded again and again: CVODE gave up
            raise SimulationError(
                f"model-exchange: near t={self.solver.time:g} s CVODE "
                f"could not go on: {exc} (fmi2Discard)"
            ) from None
        except SolverError as exc:
            raise SimulationError(f"model-exchange: {exc}") from None

    # ------------------------------------------------------------------ what it did
    def statistics(self) -> dict:
        """CVODE's counters over the whole run."""
        totals = dict(self.totals)
        if self.solver is not None:
            for key, value in self.solver.statistics().items():
                totals[key] = totals.get(key, 0) + value
        return totals

    def report(self) -> dict:
        """For run.json and ``Result.algorithm_report``: the solver and its tolerances, its
        steps, the right-hand sides evaluated (the Jacobians' finite differences included),
        the events, and the members stepped as Co-Simulation."""
        totals = self.statistics()
        return {
            "steps": self.steps,
            "solver": self.solver_class.description,
            "rtol": self.settings["rtol"],
            "atol": self.settings["atol"],
            "states": self.nx,
            "event_indicators": self.nz,
            "solver_steps": totals.get("steps", 0),
            "rhs_evaluations": totals.get("rhs_evaluations", 0)
            + totals.get("jacobian_rhs_evaluations", 0),
            "jacobian_evaluations": totals.get("jacobian_evaluations", 0),
            "root_evaluations": totals.get("root_evaluations", 0),
            "error_test_failures": totals.get("error_test_failures", 0),
            "events": {"state": self.counts["state_events"], "time": self.counts["time_events"]},
            "event_iterations": self.counts["event_iterations"],
            "cosimulation_members": [n.member.name for n in self.cs],
        }

    def close(self) -> None:
        if self.solver is not None:
            self._add_statistics()
            self.solver.free()
            self.solver = None
