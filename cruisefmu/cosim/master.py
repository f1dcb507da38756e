"""The co-simulation master: runs a checked ``System`` of FMI 2.0 Co-Simulation FMUs.

``Master(system)`` is an execution (libcosim's idea): ``initialize()``, then
``step()`` one communication step at a time or ``simulate_until(t)``, reading and
writing variables in between with ``get``/``set``; or ``run()`` all at once with
observers. It knows no aircraft: start values beyond the scenario's own come
from the scenario's initializer plug-in (``cruisefmu.cosim.initializers``).

Per communication step [t, t + h] (docs/master.md):

1. timed events due at t, then input signals (references, functions of time), each
   input written only when its value changes;
2. the algorithm (``cruisefmu.cosim.algorithms``, the scenario's ``algorithm.method``):
   ``inputs_changed(t, ports)`` if the master wrote inputs since the last step, then
   ``do_step(t, h)``, which moves every value between the FMUs and advances them to t + h;
3. observers: ``stepped`` after every step, ``sample`` every ``record_stride`` steps
   with the values at t + h (a step event at t_e first shows in the sample at t_e + h),
   read through the algorithm's ``sampler`` (or, for an algorithm that records at its own
   step times, ``step_times``, at each of those).

An algorithm that steps across communication points (``looks_ahead``, the adaptive step)
is told before each step how far it may go (``lookahead``): to the next time the master
writes an input (a reference's next event, every point of a ramp or a function signal, a
timed event) or the end of what it was asked to run (the stop time, ``simulate_until``'s
time, one step for ``step()``), so its FMUs are at exactly that time when the master
writes; the samples in between are its sampler's (interpolated).

The master keeps time, events, signals, observers and the run; the algorithm owns the
coupling (its plan, its value buffers) and says what it did (``RunState.algorithm_report``).

Initialization: instantiate (the algorithm's ``instantiate``), the algorithm's ``setup``
with the plan of the coupling, fmi2SetupExperiment, parameters (parameter file, inline,
``--set``), fmi2EnterInitializationMode, the initializer's start values (except ``--set``
parameters), ``initial.start_values`` and ``--set`` inputs, the algorithm's
``propagate``, fmi2ExitInitializationMode, ``propagate`` again, the algorithm's
``start``. Its warnings (values that do not settle) go to ``RunState.warnings``.

Signals: while the master has FMUs loaded, SIGINT and SIGTERM are recorded, not acted
on, during FMU calls and steps (``cruisefmu.cosim.interrupts``), so an FMU running in
this interpreter never sees a ``KeyboardInterrupt``; the master stops at its next check
(between communication steps and between initialization calls) with status
``interrupted``, and the signal is acted on once the run is finished (``Interrupted``).

Errors: a run that fails in an FMU (``SimulationError``) or that an FMU ends
(``Terminated``) returns its state; anything else (bad input found during the run, an
exception in the caller's own signal function or event action, a results file that
cannot be written) is recorded in the state as ``failed``, the observers finish (the
rows so far are kept), and the exception propagates with its traceback.
"""

from __future__ import annotations

import math
import signal
import time as wallclock
from contextlib import contextmanager
from dataclasses import dataclass, field

from ..errors import UserError
from . import interrupts
from .algorithms import algorithm_class
from .algorithms.coupling import plan_of
from .events import ReferenceSignal, Signal, SignalDriver
from .events import check_event as check_event
from .instance import FmuCallError, Instance, InstancePool, SimulationError, Terminated
from .observers import Observer
from .observers import record_ports as record_ports
from .observers import units as units
from .records import Port, parse_port
from .system import System


@dataclass
class RunState:
    """What the master reports while and after running. ``status``: ``running``,
    ``completed``, ``terminated`` (an FMU ended the run, ``message`` says why),
    ``failed`` or ``interrupted``."""

    status: str = "running"
    message: str = ""
    time_s: float = 0.0
    steps: int = 0
    start_values: dict = field(default_factory=dict)
    initialization: dict = field(default_factory=dict)  # the initializer's record
    warnings: list = field(default_factory=list)
    wall_time_s: float = 0.0
    fmu_log: dict = field(default_factory=dict)  # instance -> last log messages
    algorithm_report: dict = field(default_factory=dict)  # the algorithm's report()


class Master:
    """Runs one ``System``. ``pool`` reuses FMU instances across runs; ``events`` are
    ``TimedEvent``s (an action with the master at a time)."""

    def __init__(self, system: System, pool: InstancePool | None = None, events=()):
        self.system = system
        self.pool = pool
        self.scenario = system.scenario
        self.instances: dict[str, Instance] = {}
        self.state = RunState()
        self.start_values: dict[Port, float] = {}
        alg = system.scenario.algorithm
        self._events = sorted((check_event(e, alg) for e in events), key=lambda e: e.time_s)
        self.step_s = alg.step_s
        self.time_s = alg.start_time_s
        self.algorithm = algorithm_class(alg.method)(system, alg.options)
        self._steps = 0
        self._written: list[Port] = []  # inputs written since the last step
        self._until = math.inf  # the end of what the caller asked to run (lookahead)
        self._initialized = False
        self._signals = interrupts.Handler()

    # ------------------------------------------------------------------ setup
    def instantiate(self) -> None:
        self._signals.acquire()  # from the first FMU loaded to close()
        for name in self.system.order:
            with interrupts.section():
                self.instances[name] = self.algorithm.instantiate(name, self.pool)
            interrupts.check()
        self.algorithm.setup(plan_of(self.system, self.instances))

    @contextmanager
    def _calls(self, what: str | None = None, context: str = ""):
        """FMU calls inside: a failure says the master's time, and ``what`` the call was
        for (e.g. "setting airframe.mass_kg") instead of the bare FMI name."""
        try:
            yield
        except FmuCallError as exc:
            exc.time_s = self.time_s
            if what is not None:
                exc.call = what
            exc.context = exc.context or context
            raise

    def _call(self, what: str, fn, *args):
        """One FMU call in initialization or by hand; a signal recorded meanwhile stops here."""
        with self._calls(what):
            value = fn(*args)
        interrupts.check()
        return value

    def initialize(self) -> None:
        """Instantiate (if not yet), initialize, and propagate: the system at its start time."""
        with interrupts.section():
            self._initialize()

    def _initialize(self) -> None:
        if not self.instances:
            self.instantiate()
        sc, system = self.scenario, self.system
        start = sc.algorithm.start_time_s
        self.time_s = self.state.time_s = start
        for name, inst in self.instances.items():
            self._call("fmi2SetupExperiment", inst.setup_experiment, start)
            for param, value in system.parameters[name].items():
                self._call(f"setting {name}.{param}", inst.set, param, value)
        for inst in self.instances.values():
            self._call("fmi2EnterInitializationMode", inst.enter_initialization_mode)
        start_values = {}
        if sc.initializer is not None:
            with self._calls(context=f"initializer {sc.initializer.key!r}"):
                values, self.state.initialization = sc.initializer.start_values(self)
            interrupts.check()
            # a --set parameter beats the initializer (which may have written the
            # variable while searching, so it is set again)
            start_values = {p: system.explicit.get(p, v) for p, v in values.items()}
        start_values.update(sc.start_values)
        start_values.update(system.overrides)
        for port, value in start_values.items():
            inst = self.instances[port.instance]
            self._call(f"setting {port}", inst.set, port.variable, value)
        self.start_values = start_values
        self.state.start_values = {str(p): v for p, v in start_values.items()}
        self._propagate("in initialization mode")
        for inst in self.instances.values():
            self._call("fmi2ExitInitializationMode", inst.exit_initialization_mode)
        self._propagate("after initialization")
        initial = {port: self.instances[port.instance].get(port.variable) for port in system.driven}
        signals: list[Signal] = [ReferenceSignal(p, evs) for p, evs in system.references.items()]
        signals += list(sc.signals)
        self._driver = SignalDriver(signals, initial, self._write)
        with self._calls():
            self.algorithm.start(start)
        self._written.clear()
        self._initialized = True

    def _propagate(self, when: str) -> None:
        """The algorithm moves the connected values until they settle."""
        with self._calls():
            self.state.warnings += self.algorithm.propagate(when)

    # ------------------------------------------------------------------ access
    def _port(self, port) -> Port:
        if isinstance(port, str):
            port = parse_port(port, "variable")
        if port.instance not in self.instances:
            raise UserError(
                f"{port}: no instance {port.instance!r} (instances: {', '.join(self.system.fmus)})"
            )
        if port.variable not in self.instances[port.instance].info.variables:
            raise UserError(
                f"{port}: {self.system.fmus[port.instance].path.name} has no "
                f"variable {port.variable!r}"
            )
        return port

    def get(self, port) -> float:
        """The value of ``"instance.variable"`` (or a Port) now."""
        port = self._port(port)
        inst = self.instances[port.instance]
        with interrupts.section(), self._calls(f"reading {port}"):
            return inst.get(port.variable)

    def set(self, port, value: float) -> None:
        """Write an unconnected input or a tunable parameter between steps: one-line
        UserErrors for anything else (an output, a fixed parameter after initialization, a
        connected input), a value that is not finite or outside the FMU's declared range."""
        port = self._port(port)
        v = self.system.variable(port)
        if v.causality == "output":
            raise UserError(
                f"{port} is an output: its value comes from the FMU; set an "
                "unconnected input or a tunable parameter"
            )
        if v.causality == "parameter" and v.variability == "fixed" and self._initialized:
            raise UserError(
                f"{port} is a fixed parameter: set it before initialization (--set, set=)"
            )
        if not (
            v.causality == "input"
            or (v.causality == "parameter" and v.variability in ("fixed", "tunable"))
        ):
            raise UserError(
                f"{port} is a{'n' if v.causality[0] in 'aeiou' else ''} "
                f"{v.causality} ({v.variability}): expected an unconnected input or "
                "a tunable parameter"
            )
        if port in self.system.connected:
            raise UserError(
                f"{port} is connected from {self.system.connected[port]}; its value "
                f"comes from the connection"
            )
        if not math.isfinite(value):
            raise UserError(f"{port}={value!r}: expected a finite number")
        self.system.fmus[port.instance].check_value(port, float(value), f"setting {port}")
        with interrupts.section():
            self._write(port, float(value))

    def _write(self, port: Port, value: float) -> None:
        """Also inside a step (signals, events): no interrupt check, the step completes."""
        inst = self.instances[port.instance]
        with self._calls(f"setting {port}"):
            inst.set(port.variable, value)
        self._written.append(port)

    # ------------------------------------------------------------------ stepping
    @property
    def stop_time_s(self) -> float:
        return self.scenario.algorithm.stop_time_s

    def step(self) -> float:
        """One communication step from the current time; returns the new time. A step
        past the stop time is a UserError."""
        if not self._initialized:
            raise RuntimeError("Master.step before initialize()")
        if self._steps >= self.scenario.algorithm.steps:
            raise UserError(
                f"step(): the system is at its stop time, t={self.time_s:g} s "
                f"(stop_time_s={self.stop_time_s:g}); nothing is stepped"
            )
        self._until = self.time_s + self.step_s  # a caller may set inputs after it
        with interrupts.section():
            return self._step()

    def _step(self) -> float:
        t = self.time_s
        events = self._events
        while events and events[0].time_s <= t + 1e-9:
            events.pop(0).action(self)
        try:  # no context manager on the hot path
            self._driver.apply(t)
            if self._written:
                self.algorithm.inputs_changed(t, tuple(dict.fromkeys(self._written)))
                self._written.clear()
            if self.algorithm.looks_ahead:
                self.algorithm.lookahead(self._horizon(t))
            self.algorithm.do_step(t, self.step_s)
        except FmuCallError as exc:
            exc.time_s = t
            raise
        except Terminated as exc:  # an algorithm that knows when in the step it ended says so
            if exc.time_s is not None:
                self.time_s = self.state.time_s = exc.time_s
            raise
        self._steps += 1
        self.state.steps = self._steps
        self.time_s = self.state.time_s = (
            self.scenario.algorithm.start_time_s + self._steps * self.step_s
        )
        return self.time_s

    def _horizon(self, t: float) -> float:
        """The first time after ``t`` at which the master writes an input or stops."""
        events = self._events
        until = min(
            self._until,
            self.stop_time_s,
            self._driver.next_change(t, self.step_s),
            events[0].time_s if events else math.inf,
        )
        # to the communication point (the grid's own rounding), never before the next one
        k = max(
            self._steps + 1, round((until - self.scenario.algorithm.start_time_s) / self.step_s)
        )
        return self.scenario.algorithm.start_time_s + k * self.step_s

    def simulate_until(self, t_s: float) -> float:
        """Step until the time reaches ``t_s`` (to the nearest communication point); a
        time past the stop time, or not a finite number, is a UserError (nothing stepped)."""
        if not self._initialized:
            raise RuntimeError("Master.simulate_until before initialize()")
        stop = self.stop_time_s
        if not (isinstance(t_s, (int, float)) and math.isfinite(t_s)):
            raise UserError(f"simulate_until({t_s!r}): expected a time in s")
        if t_s > stop + 1e-9 * max(1.0, abs(stop)):
            raise UserError(
                f"simulate_until({t_s:g}): past the stop time, stop_time_s={stop:g} "
                f"(the system is at t={self.time_s:g} s); give a later stop_time="
            )
        self._until = t_s
        with interrupts.section():
            while self.time_s < t_s - 1e-9 * max(1.0, abs(t_s)):
                interrupts.check()
                self._step()
        return self.time_s

    def snapshot(self, ports, time_s: float | None = None) -> list[float]:
        """Values of ``ports`` now (or at ``time_s``, a time the algorithm has passed),
        through the algorithm's ``sampler`` (prepared on the first call): connected outputs
        as it moved them, every other variable read."""
        plan = getattr(self, "_record_plan", None)
        if plan is None or plan[0] is not ports:
            plan = self._record_plan = (ports, self.algorithm.sampler(ports))
        with self._calls():
            return plan[1](self.time_s if time_s is None else time_s)

    def run(self, observers=()) -> RunState:
        """Initialize and step to the stop time; each observer's ``sample`` gets the
        recorded variables every stride (``cruisefmu.cosim.observers``). Whatever happens,
        the state says how it ended, the observers finish and the instances are freed (or
        returned to the pool). An FMU failure or termination, and SIGINT/SIGTERM, end the
        run with its state; any other exception propagates after that (module docstring)."""
        observers = list(observers)
        stepped = [o.stepped for o in observers if type(o).stepped is not Observer.stepped]
        alg = self.scenario.algorithm
        started = wallclock.perf_counter()
        error: BaseException | None = None
        with interrupts.section():
            try:
                self.initialize()
                ports = record_ports(self.system)
                names = units(self.system, ports)
                for o in observers:
                    o.started(ports, names)
                samples = [o.sample for o in observers]
                row = self.snapshot(ports)
                for sample in samples:
                    sample(self.time_s, row)
                stride, steps = alg.record_stride, alg.steps
                pending = interrupts.pending
                own = self.algorithm.step_times  # None: the grid (every stride)
                self._until = self.stop_time_s
                for k in range(steps):
                    if pending() is not None:
                        interrupts.check()
                    t = self._step()
                    for f in stepped:
                        f(t)
                    if own is not None:
                        for ts in own(t):
                            row = self.snapshot(ports, ts)
                            for sample in samples:
                                sample(ts, row)
                    elif (k + 1) % stride == 0 or k + 1 == steps:
                        row = self.snapshot(ports)
                        for sample in samples:
                            sample(t, row)
                interrupts.check()  # a signal during the last step: not completed
                self.state.status = "completed"
            except Terminated as exc:
                self.state.status = "terminated"
                self.state.message = f"{exc} (instance {exc.instance!r})"
                self._record_last(observers)
            except SimulationError as exc:
                self.state.status, self.state.message = "failed", str(exc)
            except KeyboardInterrupt as exc:  # interrupts.Interrupted, or one raised in a callback
                signum = getattr(exc, "signum", signal.SIGINT)
                self.state.status = "interrupted"
                self.state.message = (
                    f"interrupted by {signal.Signals(signum).name} at t={self.time_s:g} s"
                )
                if not isinstance(exc, interrupts.Interrupted):
                    error = exc
            except BaseException as exc:  # propagated after the run is wound up
                self.state.status = "failed"
                self.state.message = _describe(exc, self.time_s)
                error = exc
            finally:
                self.state.wall_time_s = wallclock.perf_counter() - started
                self.state.algorithm_report = self.algorithm.report()
                failure = self._finish(observers)
                self.close()
            if error is None and failure is not None:
                error = failure
            if error is not None:
                raise error
        return self.state

    def _finish(self, observers):
        """Every observer's ``finished``; the first exception one raised (recorded in the
        state unless the run already failed), or None."""
        first = None
        for o in observers:
            try:
                o.finished(self.state)
            except Exception as exc:
                if first is None:
                    first = exc
                    if self.state.status in ("completed", "terminated", "interrupted"):
                        self.state.status = "failed"
                        self.state.message = _describe(exc, self.time_s)
        return first

    def _record_last(self, observers) -> None:
        """After a termination: one more sample, at the time the FMUs stopped."""
        try:
            row = self.snapshot(self._record_plan[0])
        except Exception:
            return
        for o in observers:
            o.sample(self.time_s, row)

    def close(self) -> None:
        """The algorithm closes (its report goes to the state), then every instance is
        freed or returned to the pool."""
        with interrupts.section():
            if self.instances:
                self.state.algorithm_report = self.algorithm.report()
                self.algorithm.close()
            for name, inst in self.instances.items():
                if inst.messages:
                    self.state.fmu_log[name] = list(inst.messages)[-20:]
                if self.pool is not None and self.state.status in ("completed", "terminated"):
                    self.pool.release(inst)
                else:
                    inst.free()
            self.instances = {}
            self._initialized = False
            self._signals.release()

    def __enter__(self) -> Master:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _describe(exc: BaseException, time_s: float) -> str:
    """One line for run.json: what stopped the run and when (the traceback is the caller's)."""
    text = " ".join(str(exc).split())
    if isinstance(exc, OSError) and exc.strerror:
        text = f"{exc.filename + ': ' if exc.filename else ''}{exc.strerror}"
    if isinstance(exc, (UserError, OSError)):
        return f"{text} (at t={time_s:g} s)" if text else f"{type(exc).__name__} at t={time_s:g} s"
    return f"{type(exc).__name__} at t={time_s:g} s" + (f": {text}" if text else "")


def initial_values(system: System) -> tuple[dict, dict]:
    """The start values the master would set (the initializer's included) and the
    initializer's record, by initializing the system without stepping it."""
    master = Master(system)
    try:
        master.initialize()
        return dict(master.start_values), dict(master.state.initialization)
    finally:
        master.close()
