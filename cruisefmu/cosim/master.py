"""Fixed-step co-simulation master on fmpy's FMU2Slave.

Call order, per communication step [t, t + h] (see docs/master.md):

1. apply the reference events due at t to their (unconnected) inputs, each
   input written only when its level changes;
2. Gauss-Seidel: for each instance in ``System.order`` (a topological order of
   the direct-feedthrough graph): set all its connected inputs in one
   fmi2SetReal from the latest outputs, fmi2DoStep(t, h), read its connected
   outputs in one fmi2GetReal.  Jacobi: every instance takes inputs from time t;
3. record every ``record_stride`` steps: a sample at t + h holds the values at
   the end of the step, before the events of t + h (a step event at t_e first
   shows in the sample at t_e + h); recorded variables that are not connected
   outputs are read then, one fmi2GetReal per instance.

Initialization: instantiate, fmi2SetupExperiment, set parameters (parameter
file, then inline, then ``--set``), enter initialization mode, set the start
values (the trim computed by ``trim_start_values`` where the scenario asks
for one, except variables given by ``--set``; then ``initial.start_values``
and ``--set`` inputs), propagate outputs through the connections in call
order, exit, and propagate once more before t = start is recorded.
``initial_values(system)`` runs just this part (used by the SSP export).
"""
from __future__ import annotations

import ctypes
import math
from collections import deque
import shutil
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Real, fmi2ValueReference)

from components import airframe as af

from ..errors import UserError
from .scenario import Port, Scenario, reference_level
from .system import System, build_system
from ..flight.trim import TrimError, throttle_for_thrust, trim_airframe

STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")


class SimulationError(Exception):
    """An FMU failed during the run; the message has the instance, time and FMU log."""


class _Buffers:
    """Preallocated ctypes arrays for one batched fmi2SetReal/fmi2GetReal."""

    def __init__(self, vrs):
        self.n = len(vrs)
        self.size = ctypes.c_size_t(self.n)
        self.vr = (fmi2ValueReference * self.n)(*vrs)
        self.value = (fmi2Real * self.n)()


def _fast(function):
    """The FMI function behind an fmpy ctypes wrapper as a bare PYFUNCTYPE: no argument
    conversion and no release of the GIL around the call (a pythonfmu FMU takes the GIL
    straight back). About 0.7 us less per call (docs/benchmarks.md); arguments must be
    ctypes objects of the right C types."""
    return ctypes.PYFUNCTYPE(ctypes.c_int)(ctypes.cast(function, ctypes.c_void_p).value)


class Instance:
    """One instantiated FMU with its wiring resolved to value references."""

    # loggingOn: pythonfmu drops an FMU's messages unless logging is on (no measurable cost)
    def __init__(self, name: str, system: System, log_all: bool = True):
        info = system.fmus[name]
        self.name, self.info = name, info
        self.messages: deque[str] = deque(maxlen=200)
        try:
            self.unzipdir = extract(str(info.path))
        except Exception as exc:
            raise SimulationError(f"instance {name!r}: cannot unpack {info.path.name}: {exc}") from None
        md = info.description
        try:
            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                                 modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        except Exception as exc:  # e.g. no binary for this platform
            self.cleanup()
            raise SimulationError(f"instance {name!r}: cannot load {info.path.name}: "
                                  f"{' '.join(str(exc).split())}") from None
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        libc = ctypes.CDLL(None)
        libc.calloc.restype = ctypes.c_void_p
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(libc.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(libc.free)
        try:
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=log_all)
        except Exception as exc:
            self.cleanup()
            raise SimulationError(f"instance {name!r}: instantiation of {info.path.name} failed: "
                                  f"{self.last_message() or exc}") from None
        self.fatal = False
        self._set_real, self._get_real = self._raw("fmi2SetReal"), self._raw("fmi2GetReal")
        self._do_step = self._raw("fmi2DoStep")
        self.fast_set_real, self.fast_get_real = _fast(self._set_real), _fast(self._get_real)
        self.fast_do_step = _fast(self._do_step)
        self.component = ctypes.c_void_p(self.fmu.component)
        self.wire(system)

    def wire(self, system: System) -> None:
        """Resolve this instance's connections in ``system`` to value references.

        ``outputs`` are the outputs some connection reads: the master gets them after
        every doStep (others are read only when recorded, see ``Master.snapshot``)."""
        info = self.info
        self.inputs = system.inputs_of[self.name]
        self._sources = [(src.instance, src.variable) for _, src in self.inputs]
        self.in_buf = _Buffers([info.variables[v].valueReference for v, _ in self.inputs])
        read = {src.variable for inputs in system.inputs_of.values() for _, src in inputs
                if src.instance == self.name}
        self.outputs = [v for v in info.outputs() if v in read]
        self.index = {v: i for i, v in enumerate(self.outputs)}
        self.out_buf = _Buffers([info.variables[v].valueReference for v in self.outputs])
        self._gather = None

    def resolve(self, instances: dict) -> None:
        """Point each input at the output buffer slot of its source (after all are wired)."""
        self._gather = [(instances[i].out_buf.value, instances[i].index[v]) for i, v in self._sources]

    @property
    def values(self) -> dict[str, float]:
        """The connected outputs as last read (name -> value)."""
        return dict(zip(self.outputs, self.out_buf.value))

    def _log(self, env, instance, status, category, message):
        text = (message or b"").decode("utf-8", "replace").strip()
        cat = (category or b"").decode("utf-8", "replace")
        self.messages.append(f"[{STATUS[status] if 0 <= status < 6 else status}] {cat}: {text}")

    def last_message(self) -> str:
        return " ".join(self.messages[-1].split()) if self.messages else ""

    def vr(self, variable: str) -> int:
        return self.info.variables[variable].valueReference

    def set(self, variable: str, value: float) -> None:
        buf = (fmi2Real * 1)(float(value))
        self._check("fmi2SetReal", self._set_real(self.fmu.component,
                                                  (fmi2ValueReference * 1)(self.vr(variable)), 1, buf))

    def get(self, variable: str) -> float:
        buf = (fmi2Real * 1)()
        self._check("fmi2GetReal", self._get_real(self.fmu.component,
                                                  (fmi2ValueReference * 1)(self.vr(variable)), 1, buf))
        return buf[0]

    def _raw(self, name: str):
        """The bare ctypes function (fmpy's wrapper logs and checks on every call)."""
        return self.fmu._functions[name]

    def _check(self, name: str, status: int) -> None:
        if status > 1:  # worse than fmi2Warning
            if status >= 4:
                self.fatal = True
            raise FMICallException(function=name, status=status)

    def set_inputs(self) -> None:
        buf = self.in_buf
        if buf.n:
            buf.value[:] = [a[i] for a, i in self._gather]
            self._check("fmi2SetReal", self.fast_set_real(self.component, buf.vr, buf.size, buf.value))

    def read_outputs(self) -> None:
        self.get_many(self.out_buf)

    def get_many(self, buf: _Buffers) -> None:
        """fmi2GetReal of the variables of ``buf`` into buf.value."""
        if buf.n:
            self._check("fmi2GetReal", self.fast_get_real(self.component, buf.vr, buf.size, buf.value))

    def step_plan(self) -> tuple:
        """What Master.step needs of this instance, flattened for its inner loop."""
        i, o = self.in_buf, self.out_buf
        return (self, self.component, self.fast_set_real, i.vr, i.size, i.value, i.n, self._gather,
                self.fast_do_step, self.fast_get_real, o.vr, o.size, o.value, o.n)

    def cleanup(self) -> None:
        shutil.rmtree(self.unzipdir, ignore_errors=True)

    def free(self) -> None:
        if self.fatal:  # FMI 2.0: no call after fmi2Fatal (pythonfmu would corrupt the heap)
            self.cleanup()
            return
        for call in (self.fmu.terminate, self.fmu.freeInstance):
            try:
                call()
            except Exception:
                pass
        self.cleanup()


@dataclass
class RunState:
    """What the master reports while and after running."""
    status: str = "running"
    message: str = ""
    time_s: float = 0.0
    steps: int = 0
    start_values: dict = field(default_factory=dict)
    trim: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    fmu_log: dict = field(default_factory=dict)  # instance -> last log messages


def trim_start_values(system: System, instances: dict) -> tuple[dict, dict]:
    """Trim with the flight model core; the engine's thrust comes from its own FMU
    (instantiated, parameters set, in initialization mode).

    Returns ({Port: start value}, trim record): the airframe's start state and
    elevator (also as the command when airframe.elevator_cmd_rad is unconnected),
    the engine's throttle, and the autopilot's trim and references. Connected
    inputs are left out (their value comes from the connection)."""
    spec = system.scenario.trim
    airframe_params = system.parameters[spec.airframe]
    params = af.AirframeParams(mass_kg=airframe_params.get("mass_kg", af.AirframeParams().mass_kg))
    a = trim_airframe(params, spec.airspeed_mps, spec.altitude_m, spec.flight_path_rad)
    engine = instances[spec.engine]
    engine.set("airspeed_mps", spec.airspeed_mps)
    engine.set("altitude_m", spec.altitude_m)
    has_start = "throttle_start_norm" in engine.info.variables

    def thrust(throttle: float) -> float:
        engine.set("throttle_norm", throttle)
        if has_start:
            engine.set("throttle_start_norm", throttle)
        return engine.get("thrust_N")

    full = thrust(1.0)
    throttle = throttle_for_thrust(a.thrust_N, full, spec.airspeed_mps, spec.altitude_m,
                                   spec.flight_path_rad)
    if abs(thrust(throttle) - a.thrust_N) > 1e-6 * max(1.0, a.thrust_N):  # nonlinear engine
        from scipy.optimize import brentq
        throttle = brentq(lambda d: thrust(d) - a.thrust_N, 0.0, 1.0, xtol=1e-14)
    theta = a.alpha_rad + spec.flight_path_rad
    values = {
        Port(spec.airframe, "airspeed_start_mps"): spec.airspeed_mps,
        Port(spec.airframe, "alpha_start_rad"): a.alpha_rad,
        Port(spec.airframe, "theta_start_rad"): theta,
        Port(spec.airframe, "altitude_start_m"): spec.altitude_m,
        Port(spec.airframe, "elevator_start_rad"): a.elevator_rad,
        Port(spec.engine, "throttle_norm"): throttle,
    }
    if has_start:
        values[Port(spec.engine, "throttle_start_norm")] = throttle
    values[Port(spec.airframe, "elevator_cmd_rad")] = a.elevator_rad
    if spec.autopilot is not None:
        ap = spec.autopilot
        values.update({Port(ap, "airspeed_trim_mps"): spec.airspeed_mps,
                       Port(ap, "alpha_trim_rad"): a.alpha_rad, Port(ap, "theta_trim_rad"): theta,
                       Port(ap, "elevator_trim_rad"): a.elevator_rad,
                       Port(ap, "throttle_trim_norm"): throttle,
                       Port(ap, "airspeed_ref_mps"): spec.airspeed_mps,
                       Port(ap, "flight_path_ref_rad"): spec.flight_path_rad})
    trim = {"airspeed_mps": spec.airspeed_mps, "altitude_m": spec.altitude_m,
            "flight_path_deg": math.degrees(spec.flight_path_rad),
            "alpha_deg": math.degrees(a.alpha_rad), "theta_deg": math.degrees(theta),
            "elevator_deg": math.degrees(a.elevator_rad), "throttle_norm": throttle,
            "thrust_N": a.thrust_N, "residual": a.residual}
    kept = {p: v for p, v in values.items()
            if p.variable in instances[p.instance].info.variables and p not in system.connected}
    return kept, trim



class InstancePool:
    """FMU instances kept across runs in one process (a sweep worker): a run takes
    an idle instance of the same FMU file (same SHA-256) and instance name, which
    was terminated and fmi2Reset when the previous run ended. A reset costs under
    1 ms against 10 to 20 ms for a fresh instantiation (docs/benchmarks.md)."""

    def __init__(self):
        self._idle: dict[tuple, list] = {}

    def acquire(self, name: str, system: System) -> Instance:
        key = (name, system.fmus[name].sha256)
        idle = self._idle.get(key)
        if idle:
            inst = idle.pop()
            inst.info = system.fmus[name]
            inst.messages.clear()
            inst.wire(system)
            return inst
        return Instance(name, system)

    def release(self, inst: Instance) -> None:
        try:
            inst.fmu.terminate()
            inst.fmu.reset()
        except Exception:  # an instance that cannot be reset is not kept
            inst.free()
            return
        self._idle.setdefault((inst.name, inst.info.sha256), []).append(inst)

    def close(self) -> None:
        for idle in self._idle.values():
            for inst in idle:
                inst.free()
        self._idle.clear()


class Master:
    """Runs a System; ``run`` yields nothing, it calls ``record(t, values)`` per sample."""

    def __init__(self, system: System, pool: InstancePool | None = None):
        self.system = system
        self.pool = pool
        self.scenario: Scenario = system.scenario
        self.instances: dict[str, Instance] = {}
        self.state = RunState()
        self.start_values: dict[Port, float] = {}

    # ------------------------------------------------------------------ setup
    def instantiate(self) -> None:
        for name in self.system.order:
            self.instances[name] = (self.pool.acquire(name, self.system) if self.pool is not None
                                    else Instance(name, self.system))
        for inst in self.instances.values():
            inst.resolve(self.instances)
        self._plan = [self.instances[n].step_plan() for n in self.system.order]
        self._time, self._step = ctypes.c_double(0.0), ctypes.c_double(0.0)
        self._record_plan = None

    def _call(self, inst: Instance, what: str, fn, *args):
        try:
            return fn(*args)
        except FMICallException as exc:
            if exc.status >= 4:
                inst.fatal = True
            raise SimulationError(
                f"instance {inst.name!r} at t={self.state.time_s:g} s: {what} returned "
                f"{STATUS[exc.status] if 0 <= exc.status < 6 else exc.status}"
                f"{': ' + inst.last_message() if inst.messages else ''}") from None

    def initialize(self) -> None:
        sc = self.scenario
        alg = sc.algorithm
        self.state.time_s = alg.start_time_s
        for name, inst in self.instances.items():
            self._call(inst, "fmi2SetupExperiment", inst.fmu.setupExperiment, None, alg.start_time_s)
            for param, value in self.system.parameters[name].items():
                self._call(inst, f"setting {name}.{param}", inst.set, param, value)
        for name, inst in self.instances.items():
            self._call(inst, "fmi2EnterInitializationMode", inst.fmu.enterInitializationMode)
        start_values = {}
        if sc.trim is not None:
            engine = self.instances[sc.trim.engine]
            try:
                values, self.state.trim = trim_start_values(self.system, self.instances)
            except FMICallException as exc:
                raise SimulationError(
                    f"instance {engine.name!r}: the trim's thrust query returned "
                    f"{STATUS[exc.status] if 0 <= exc.status < 6 else exc.status}"
                    f"{': ' + engine.last_message() if engine.messages else ''}") from None
            # a --set value beats the trim's (the trim may have written the
            # variable while searching, so it is set again)
            start_values = {p: self.system.explicit.get(p, v) for p, v in values.items()}
        start_values.update(sc.start_values)
        start_values.update(self.system.overrides)
        for port, value in start_values.items():
            inst = self.instances[port.instance]
            self._call(inst, f"setting {port}", inst.set, port.variable, value)
        self.start_values = start_values
        self.state.start_values = {str(p): v for p, v in start_values.items()}
        self._propagate()
        for inst in self.instances.values():
            self._call(inst, "fmi2ExitInitializationMode", inst.fmu.exitInitializationMode)
        self._propagate()
        self.initial_inputs = {port: self.instances[port.instance].get(port.variable)
                               for port in self.system.references}
        self._levels = {}  # reference port -> level last set
        self._active_references = list(self.system.references.items())

    def _propagate(self) -> None:
        for inst in self.instances.values():
            self._call(inst, "fmi2GetReal", inst.read_outputs)
        for _ in range(2):  # twice: inputs of early instances may come from later ones
            for name in self.system.order:
                inst = self.instances[name]
                self._call(inst, "fmi2SetReal", inst.set_inputs)
                self._call(inst, "fmi2GetReal", inst.read_outputs)

    # ------------------------------------------------------------------ stepping
    def apply_events(self, t: float) -> None:
        """Set each reference-driven input to its level at t (only when the level changed:
        nothing else writes these unconnected inputs)."""
        last = self._levels
        for port, events in self._active_references:
            level = reference_level(events, t, self.initial_inputs[port])
            if level is not None and level != last.get(port):
                inst = self.instances[port.instance]
                self._call(inst, f"setting {port}", inst.set, port.variable, level)
                last[port] = level
            if port in last and t > events[-1].time_s + events[-1].duration_s + 1e-9:
                # past the last event: the level stays; stop evaluating this input
                self._active_references = [a for a in self._active_references if a[0] != port]

    def step(self, t: float, h: float) -> None:
        """One communication step [t, t + h]: the call order of the module docstring.

        The inner loop calls the bare FMI functions with preallocated ctypes buffers and
        checks each status itself; a status worse than fmi2Warning raises SimulationError."""
        time_, step = self._time, self._step
        time_.value, step.value = t, h
        if self.scenario.algorithm.method == "jacobi":
            for inst, c, set_real, ivr, isize, ival, n_in, gather, *_ in self._plan:
                if n_in:
                    ival[:] = [a[i] for a, i in gather]
                    status = set_real(c, ivr, isize, ival)
                    if status > 1:
                        self._failed(inst, "fmi2SetReal", status)
            for inst, c, *_, do_step, get_real, ovr, osize, oval, n_out in self._plan:
                status = do_step(c, time_, step, 1)
                if status > 1:
                    self._failed(inst, "fmi2DoStep", status)
            for inst, c, *_, do_step, get_real, ovr, osize, oval, n_out in self._plan:
                if n_out:
                    status = get_real(c, ovr, osize, oval)
                    if status > 1:
                        self._failed(inst, "fmi2GetReal", status)
            return
        for (inst, c, set_real, ivr, isize, ival, n_in, gather, do_step, get_real, ovr, osize, oval,
             n_out) in self._plan:
            if n_in:
                ival[:] = [a[i] for a, i in gather]
                status = set_real(c, ivr, isize, ival)
                if status > 1:
                    self._failed(inst, "fmi2SetReal", status)
            status = do_step(c, time_, step, 1)
            if status > 1:
                self._failed(inst, "fmi2DoStep", status)
            if n_out:
                status = get_real(c, ovr, osize, oval)
                if status > 1:
                    self._failed(inst, "fmi2GetReal", status)

    def _failed(self, inst: Instance, what: str, status: int):
        if status >= 4:
            inst.fatal = True
        raise SimulationError(
            f"instance {inst.name!r} at t={self.state.time_s:g} s: {what} returned "
            f"{STATUS[status] if 0 <= status < 6 else status}"
            f"{': ' + inst.last_message() if inst.messages else ''}")

    def snapshot(self, ports) -> list[float]:
        """Values of ``ports`` now: connected outputs from the last read, every other
        variable by one fmi2GetReal per instance (prepared on the first call)."""
        plan = self._record_plan
        if plan is None or plan[0] is not ports:
            plan = self._record_plan = (ports, *self._prepare_record(ports))
        _, reads, slots = plan
        for inst, buf in reads:
            self._call(inst, "fmi2GetReal", inst.get_many, buf)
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
            buf = _Buffers([inst.vr(v) for v in variables])
            reads.append((inst, buf))
            where.update({(name, v): (buf.value, k) for k, v in enumerate(variables)})
        slots = []
        for p in ports:
            inst = self.instances[p.instance]
            slots.append((inst.out_buf.value, inst.index[p.variable]) if p.variable in inst.index
                         else where[(p.instance, p.variable)])
        return reads, slots

    def run(self, record, progress=None) -> RunState:
        """Initialize and step to the stop time, calling record(t, row) every stride."""
        alg = self.scenario.algorithm
        started = wallclock.perf_counter()
        try:
            self.instantiate()
            self.initialize()
            ports = record_ports(self.system)
            t = alg.start_time_s
            self.state.time_s = t
            # a sample at t shows the end of the step ending at t, before t's events
            record(t, self.snapshot(ports))
            for k in range(alg.steps):
                t = alg.start_time_s + k * alg.step_s
                self.state.time_s = t
                self.apply_events(t)
                self.step(t, alg.step_s)
                self.state.steps = k + 1
                self.state.time_s = alg.start_time_s + (k + 1) * alg.step_s
                if (k + 1) % alg.record_stride == 0 or k + 1 == alg.steps:
                    record(self.state.time_s, self.snapshot(ports))
                if progress is not None:
                    progress(1)
            self.state.status = "completed"
        except (SimulationError, TrimError, UserError) as exc:
            self.state.status, self.state.message = "failed", str(exc)
        except KeyboardInterrupt:
            self.state.status = "interrupted"
            self.state.message = f"interrupted by the user at t={self.state.time_s:g} s"
        except Exception as exc:  # an unexpected error still ends with a record of it
            self.state.status = "failed"
            self.state.message = (f"internal error at t={self.state.time_s:g} s: "
                                  f"{type(exc).__name__}: {' '.join(str(exc).split())}")
        finally:
            self.state.wall_time_s = wallclock.perf_counter() - started
            self.close()
        return self.state

    def close(self) -> None:
        for name, inst in self.instances.items():
            if inst.messages:
                self.state.fmu_log[name] = list(inst.messages)[-20:]
            if self.pool is not None and self.state.status == "completed":
                self.pool.release(inst)
            else:
                inst.free()
        self.instances = {}


def initial_values(system: System) -> tuple[dict, dict]:
    """The start values the master would set (trim included) and the trim record,
    by instantiating and initializing the system without stepping it."""
    master = Master(system)
    try:
        master.instantiate()
        master.initialize()
        return dict(master.start_values), dict(master.state.trim)
    finally:
        master.close()


def record_ports(system: System) -> list[Port]:
    """Recorded variables: the scenario's list, or every output of every instance."""
    if system.scenario.record:
        return list(system.scenario.record)
    return [Port(name, v) for name in system.fmus for v in system.fmus[name].outputs()]


def units(system: System, ports) -> list[str]:
    return [system.fmus[p.instance].unit(p.variable) or "" for p in ports]
