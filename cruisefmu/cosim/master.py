"""The co-simulation master: runs a checked ``System`` of FMI 2.0 Co-Simulation FMUs.

``Master(system)`` is an execution (libcosim's idea): ``initialize()``, then
``step()`` one communication step at a time or ``simulate_until(t)``, reading and
writing variables in between with ``get``/``set``; or ``run()`` all at once with
observers. It knows no aircraft: start values beyond the scenario's own come
from the scenario's initializer plug-in (``cruisefmu.cosim.initializers``).

Per communication step [t, t + h] (docs/master.md):

1. timed events due at t, then input signals (references, functions of time), each
   input written only when its value changes;
2. the algorithm's ``do_step`` (``cruisefmu.cosim.algorithms``: Gauss-Seidel in
   ``System.order``, or Jacobi);
3. observers: ``stepped`` after every step, ``sample`` every ``record_stride`` steps
   with the values at t + h (a step event at t_e first shows in the sample at t_e + h).

Initialization: instantiate, fmi2SetupExperiment, parameters (parameter file, inline,
``--set``), fmi2EnterInitializationMode, the initializer's start values (except
``--set`` parameters), ``initial.start_values`` and ``--set`` inputs, propagation of
the connected values, fmi2ExitInitializationMode, propagation again. Propagation
repeats Gauss-Seidel passes of set-inputs/get-outputs until no connected value
changes, at most one pass per instance plus one; values still moving after that are
reported in ``RunState.warnings``.
"""
from __future__ import annotations

import math
import time as wallclock
from contextlib import contextmanager
from dataclasses import dataclass, field

from ..errors import UserError
from .algorithms import ALGORITHMS
from .events import ReferenceSignal, SignalDriver
from .instance import Buffers, FmuCallError, Instance, InstancePool, SimulationError, Terminated
from .observers import Observer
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
        self._events = sorted(events, key=lambda e: e.time_s)
        alg = system.scenario.algorithm
        self.step_s = alg.step_s
        self.time_s = alg.start_time_s
        self._steps = 0
        self._initialized = False

    # ------------------------------------------------------------------ setup
    def instantiate(self) -> None:
        for name in self.system.order:
            self.instances[name] = (self.pool.acquire(name, self.system) if self.pool is not None
                                    else Instance(name, self.system))
        for inst in self.instances.values():
            inst.resolve(self.instances)
        self.algorithm = ALGORITHMS[self.scenario.algorithm.method]()
        self.algorithm.setup([self.instances[n] for n in self.system.order])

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
        with self._calls(what):
            return fn(*args)

    def initialize(self) -> None:
        """Instantiate (if not yet), initialize, and propagate: the system at its start time."""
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
        initial = {port: self.instances[port.instance].get(port.variable)
                   for port in system.driven}
        signals = [ReferenceSignal(p, evs) for p, evs in system.references.items()]
        signals += list(sc.signals)
        self._driver = SignalDriver(signals, initial, self._write)
        self._initialized = True

    def _propagate(self, when: str) -> None:
        """Gauss-Seidel passes of set-inputs/get-outputs until the connected values
        settle; at most one pass per instance plus one."""
        insts = [self.instances[n] for n in self.system.order]
        with self._calls():
            for inst in insts:
                inst.read_outputs()
        before = [list(inst.out_buf.value) for inst in insts]
        passes = len(insts) + 1
        for _ in range(passes):
            with self._calls():
                for inst in insts:
                    inst.set_inputs()
                    inst.read_outputs()
            after = [list(inst.out_buf.value) for inst in insts]
            if after == before:
                return
            moving = [f"{inst.name}.{v}" for inst, old, new in zip(insts, before, after)
                      for v, x, y in zip(inst.outputs, old, new) if x != y]
            before = after
        self.state.warnings.append(
            f"initialization: the connected values did not settle {when} after {passes} "
            f"passes (an algebraic loop?); still changing: {', '.join(moving[:6])}")

    # ------------------------------------------------------------------ access
    def _port(self, port) -> Port:
        if isinstance(port, str):
            port = parse_port(port, "variable")
        if port.instance not in self.instances:
            raise UserError(f"{port}: no instance {port.instance!r} "
                            f"(instances: {', '.join(self.system.fmus)})")
        if port.variable not in self.instances[port.instance].info.variables:
            raise UserError(f"{port}: {self.system.fmus[port.instance].path.name} has no "
                            f"variable {port.variable!r}")
        return port

    def get(self, port) -> float:
        """The value of ``"instance.variable"`` (or a Port) now."""
        port = self._port(port)
        inst = self.instances[port.instance]
        return self._call(f"reading {port}", inst.get, port.variable)

    def set(self, port, value: float) -> None:
        """Write an unconnected input or a tunable parameter between steps: one-line
        UserErrors for anything else (an output, a fixed parameter after initialization, a
        connected input), a value that is not finite or outside the FMU's declared range."""
        port = self._port(port)
        v = self.system.variable(port)
        if v.causality == "output":
            raise UserError(f"{port} is an output: its value comes from the FMU; set an "
                            "unconnected input or a tunable parameter")
        if v.causality == "parameter" and v.variability == "fixed" and self._initialized:
            raise UserError(f"{port} is a fixed parameter: set it before initialization "
                            "(--set, set=)")
        if not (v.causality == "input" or (v.causality == "parameter"
                                           and v.variability in ("fixed", "tunable"))):
            raise UserError(f"{port} is a{'n' if v.causality[0] in 'aeiou' else ''} "
                            f"{v.causality} ({v.variability}): expected an unconnected input or "
                            "a tunable parameter")
        if port in self.system.connected:
            raise UserError(f"{port} is connected from {self.system.connected[port]}; its value "
                            f"comes from the connection")
        if not math.isfinite(value):
            raise UserError(f"{port}={value!r}: expected a finite number")
        self.system.fmus[port.instance].check_value(port, float(value), f"setting {port}")
        self._write(port, float(value))

    def _write(self, port: Port, value: float) -> None:
        inst = self.instances[port.instance]
        self._call(f"setting {port}", inst.set, port.variable, value)

    # ------------------------------------------------------------------ stepping
    def step(self) -> float:
        """One communication step from the current time; returns the new time."""
        if not self._initialized:
            raise RuntimeError("Master.step before initialize()")
        t = self.time_s
        events = self._events
        while events and events[0].time_s <= t + 1e-9:
            events.pop(0).action(self)
        try:  # no context manager on the hot path
            self._driver.apply(t)
            self.algorithm.do_step(t, self.step_s)
        except FmuCallError as exc:
            exc.time_s = t
            raise
        self._steps += 1
        self.state.steps = self._steps
        self.time_s = self.state.time_s = self.scenario.algorithm.start_time_s + self._steps * self.step_s
        return self.time_s

    def simulate_until(self, t_s: float) -> float:
        """Step until the time reaches ``t_s`` (to the nearest communication point)."""
        while self.time_s < t_s - 1e-9 * max(1.0, abs(t_s)):
            self.step()
        return self.time_s

    def snapshot(self, ports) -> list[float]:
        """Values of ``ports`` now: connected outputs from the last read, every other
        variable by one fmi2GetReal per instance (prepared on the first call)."""
        plan = getattr(self, "_record_plan", None)
        if plan is None or plan[0] is not ports:
            plan = self._record_plan = (ports, *self._prepare_record(ports))
        _, reads, slots = plan
        with self._calls():
            for inst, buf in reads:
                inst.get_many(buf)
        return [a[i] for a, i in slots]

    def _prepare_record(self, ports) -> tuple[list, list]:
        extra: dict[str, list[str]] = {}  # instance -> recorded variables not read per step
        for p in ports:
            if p.variable not in self.instances[p.instance].index:
                variables = extra.setdefault(p.instance, [])
                if p.variable not in variables:
                    variables.append(p.variable)
        reads, where = [], {}
        for name, variables in extra.items():
            inst = self.instances[name]
            buf = Buffers([inst.vr(v) for v in variables])
            reads.append((inst, buf))
            where.update({(name, v): (buf.value, k) for k, v in enumerate(variables)})
        slots = []
        for p in ports:
            inst = self.instances[p.instance]
            slots.append((inst.out_buf.value, inst.index[p.variable]) if p.variable in inst.index
                         else where[(p.instance, p.variable)])
        return reads, slots

    def run(self, observers=()) -> RunState:
        """Initialize and step to the stop time; each observer's ``sample`` gets the
        recorded variables every stride (``cruisefmu.cosim.observers``). Whatever happens,
        the state says how it ended and the instances are freed (or returned to the pool)."""
        observers = list(observers)
        stepped = [o.stepped for o in observers if type(o).stepped is not Observer.stepped]
        alg = self.scenario.algorithm
        started = wallclock.perf_counter()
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
            for k in range(steps):
                t = self.step()
                for f in stepped:
                    f(t)
                if (k + 1) % stride == 0 or k + 1 == steps:
                    row = self.snapshot(ports)
                    for sample in samples:
                        sample(t, row)
            self.state.status = "completed"
        except Terminated as exc:
            self.state.status = "terminated"
            self.state.message = f"{exc} (instance {exc.instance!r})"
            self._record_last(observers)
        except (SimulationError, UserError) as exc:
            self.state.status, self.state.message = "failed", str(exc)
        except KeyboardInterrupt:
            self.state.status = "interrupted"
            self.state.message = f"interrupted by the user at t={self.time_s:g} s"
        except Exception as exc:  # an unexpected error still ends with a record of it
            self.state.status = "failed"
            self.state.message = (f"internal error at t={self.time_s:g} s: "
                                  f"{type(exc).__name__}: {' '.join(str(exc).split())}")
        finally:
            self.state.wall_time_s = wallclock.perf_counter() - started
            for o in observers:
                o.finished(self.state)
            self.close()
        return self.state

    def _record_last(self, observers) -> None:
        """After a termination: one more sample, at the time the FMUs stopped."""
        try:
            row = self.snapshot(self._record_plan[0])
        except Exception:
            return
        for o in observers:
            o.sample(self.time_s, row)

    def close(self) -> None:
        for name, inst in self.instances.items():
            if inst.messages:
                self.state.fmu_log[name] = list(inst.messages)[-20:]
            if self.pool is not None and self.state.status in ("completed", "terminated"):
                self.pool.release(inst)
            else:
                inst.free()
        self.instances = {}
        self._initialized = False

    def __enter__(self) -> "Master":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def initial_values(system: System) -> tuple[dict, dict]:
    """The start values the master would set (the initializer's included) and the
    initializer's record, by initializing the system without stepping it."""
    master = Master(system)
    try:
        master.initialize()
        return dict(master.start_values), dict(master.state.initialization)
    finally:
        master.close()


def record_ports(system: System) -> list[Port]:
    """Recorded variables: the scenario's list, or every output of every instance."""
    if system.scenario.record:
        return list(system.scenario.record)
    return [Port(name, v) for name in system.fmus for v in system.fmus[name].outputs()]


def units(system: System, ports) -> list[str]:
    return [system.fmus[p.instance].unit(p.variable) or "" for p in ports]

