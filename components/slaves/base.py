"""Common machinery of the cruisefmu slaves (pythonfmu 0.7).

* The FMI 2.0 state machine (``fmi_states``): every call checks the state; a call in
  the wrong state raises ``StateError`` naming the call and the state, which the FMI
  runtime returns as fmi2Error with that one-line message (docs/fmus.md). Calls the
  runtime answers in C ask ``check_call`` first.
* A refused call changes nothing: fmi2SetReal checks every value reference and value
  (finite; parameters within their range; fixed parameters only before the end of
  initialization) before it writes any.
* Ports are Real variables whose FMI unit follows from the name's suffix
  (``UNIT_SUFFIXES``); parameters carry a range (``min``/``max`` in the XML).
* Outputs are computed on demand from the current inputs and internal state, so they
  are valid right after initialization and reflect direct feedthrough; fmi2GetReal
  of outputs the model cannot compute is an error, never stale values with fmi2OK.
* The FMU state (``fmi2GetFMUstate``/serialize) holds every variable, the state
  machine's state and time, and the internal state returned by ``internal_state``;
  JSON keeps floats exact.
* Log messages always carry a category and never contain ``%`` (a C host would treat
  it as a printf directive).
"""
from __future__ import annotations

import math
from collections import ChainMap
from operator import itemgetter
from typing import Any, Callable, Dict, Mapping, Optional, Tuple
from xml.etree.ElementTree import Element

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from .fmu_state import FmuStateMixin
from .model_description import UNIT_SUFFIXES, complete, number, unit_of  # noqa: F401
from .fmi_states import (ALLOWED, ERROR, INITIALIZATION_MODE, INSTANTIATED, READABLE,
                         STEP_COMPLETE, STEP_FAILED, TERMINATED, WRITABLE, CallError,
                         StateError, refusal)

# fmi2DoStep: currentCommunicationPoint must equal the FMU's time (the end of its last step)
# within TIME_RTOL * max(1, |t|) s; the end of a step may pass a defined stopTime by as much
TIME_RTOL = 1e-9
INF = math.inf


def times_close(t: float, reference: float) -> bool:
    """|t - reference| <= TIME_RTOL * max(1, |reference|), the reference finite (False for
    a NaN or infinite t)."""
    return abs(t - reference) <= TIME_RTOL * max(1.0, abs(reference))


class InputError(ValueError):
    """An input or parameter value the model cannot accept: fmi2Error from the call that
    sets it or reads outputs computed from it, fmi2Discard from fmi2DoStep."""


class InitializationError(Exception):
    """The model could not start from its parameters (fmi2ExitInitializationMode)."""


class Terminated(Exception):
    """An event of the model ends the simulation (the airframe's ground contact): the slave
    sets ``terminated`` (the host reads it with fmi2GetBooleanStatus(fmi2Terminated)), logs
    the message once and the step returns fmi2Discard (state stepFailed)."""


class ModelSlave(FmuStateMixin, Fmi2Slave):
    """Base of every cruisefmu slave; subclasses declare ports in ``__init__``."""

    author = "cruisefmu"
    license = "MIT"

    # output name -> input names it depends on directly; None = every input
    feedthrough: Optional[Dict[str, tuple]] = None

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.units: Dict[str, Optional[str]] = {}
        # parameter -> (min, max), None where unbounded (every value must be finite)
        self.ranges: Dict[str, Tuple[Optional[float], Optional[float]]] = {}
        self._ordered: list = []  # (low, high) parameter pairs that must keep low < high
        self._dirty = True
        self._running = False  # initialization exited (successfully or not)
        self._outputs: Dict[str, float] = {}
        self._real_table = None
        self._readers: Dict[tuple, tuple] = {}  # getReal value references -> _reader()
        self._set_vrs = None  # the value references of the last fmi2SetReal, and its plan
        self._set_plan = None
        self._derived_dirty = True
        self._failed: Optional[str] = None  # why the initialization failed
        self._discarded = ""  # why the last step was discarded
        # True once an event of the model ended the simulation (see Terminated); a new
        # instance (fmi2Reset builds one) starts False again
        self.terminated: bool = False
        self._terminated_message = ""
        self.parameters_changed = True  # set by a setReal of a parameter; slaves may cache on it
        self.inputs_changed = True  # set by every setReal; a slave may keep what it derived
        # from its inputs (validation, errors) until then
        self._start_time, self._stop_time, self._time = 0.0, None, 0.0
        self._enter(INSTANTIATED)

    # ------------------------------------------------------------------ states
    def _enter(self, state: str) -> None:
        self._state = state
        self._readable = state in READABLE  # flags: the hot calls test one attribute
        self._writable = state in WRITABLE

    @property
    def fmi_state(self) -> str:
        """The state machine's state (fmi_states.STATES)."""
        return self._state

    def _refuse(self, call: str) -> StateError:
        why = ""
        if self._state == ERROR and self._failed:
            why = f"{self._failed}; fmi2Reset or fmi2FreeInstance"
        elif self._state == STEP_FAILED and self._discarded:
            why = (f"the last fmi2DoStep returned fmi2Discard: {self._discarded}; "
                   "fmi2SetFMUstate to an earlier state, fmi2Terminate or fmi2Reset")
        return refusal(call, self._state, why)

    def check_call(self, call: str) -> None:
        """Raise StateError unless the FMI 2.0 call ``call`` (e.g. "fmi2GetRealStatus") is
        allowed in the current state; the runtime asks this before the calls it answers
        in C (CONTRACTS.md, rule 2)."""
        allowed = ALLOWED.get(call)
        if allowed is None:
            raise CallError(f"{call!r} is not an FMI 2.0 Co-Simulation function")
        if self._state not in allowed:
            raise self._refuse(call)

    # ------------------------------------------------------------------ ports
    def _add(self, name: str, value: float, causality, description: str, variability=None,
             initial=None, getter: Optional[Callable[[], float]] = None, unit="suffix",
             low: Optional[float] = None, high: Optional[float] = None) -> None:
        value = float(value)
        setattr(self, name, value)
        self.units[name] = unit_of(name) if unit == "suffix" else unit
        if causality == Fmi2Causality.parameter:
            self.ranges[name] = (None if low is None else float(low),
                                 None if high is None else float(high))
            self._check_range(name, value)

        def setter(v, _name=name):  # pythonfmu's path; fmi2SetReal writes the dict directly
            setattr(self, _name, float(v))
            self._dirty = self.inputs_changed = self.parameters_changed = True

        self.register_variable(Real(name, causality=causality, description=description,
                                    variability=variability, initial=initial,
                                    getter=getter, setter=setter), nested=False)

    def parameter(self, name: str, value: float, description: str, low: Optional[float] = None,
                  high: Optional[float] = None) -> None:
        """A fixed parameter in [low, high] (None: unbounded, but finite)."""
        self._add(name, value, Fmi2Causality.parameter, description, Fmi2Variability.fixed,
                  Fmi2Initial.exact, low=low, high=high)

    def tunable(self, name: str, value: float, description: str, unit="suffix",
                low: Optional[float] = None, high: Optional[float] = None) -> None:
        """A tunable parameter in [low, high]: settable between steps, used from then on."""
        self._add(name, value, Fmi2Causality.parameter, description, Fmi2Variability.tunable,
                  Fmi2Initial.exact, unit=unit, low=low, high=high)

    def input(self, name: str, value: float, description: str) -> None:
        self._add(name, value, Fmi2Causality.input, description, Fmi2Variability.continuous)

    def output(self, name: str, description: str) -> None:
        self._outputs[name] = 0.0
        self.units[name] = unit_of(name)
        self.register_variable(Real(name, causality=Fmi2Causality.output, description=description,
                                    variability=Fmi2Variability.continuous,
                                    getter=lambda _n=name: self._output(_n)), nested=False)

    def ordered(self, low: str, high: str) -> None:
        """Parameters ``low`` < ``high`` (a pair of limits), checked with the others
        (``check_parameters``)."""
        self._ordered.append((low, high))

    # ------------------------------------------------------------------ parameter checks
    def range_text(self, name: str) -> str:
        """'[1, 10000] kg', '>= 0 W', 'any finite value'."""
        low, high = self.ranges.get(name, (None, None))
        unit = self.units.get(name)
        unit = f" {unit}" if unit and unit != "1" else ""
        if low is not None and high is not None:
            return f"[{number(low)}, {number(high)}]{unit}"
        if low is not None:
            return f">= {number(low)}{unit}"
        if high is not None:
            return f"<= {number(high)}{unit}"
        return "any finite value"

    def _check_range(self, name: str, value: float) -> None:
        low, high = self.ranges[name]
        if (low is not None and not value >= low) or (high is not None and not value <= high):
            raise InputError(f"{name}={value!r} is outside its range {self.range_text(name)}")

    def check_parameters(self, values: Mapping[str, float]) -> None:
        """Raise InputError for parameter values that do not fit together (``values``: name
        -> value of every variable). Subclasses add their own relations to these pairs."""
        for low, high in self._ordered:
            if not values[low] < values[high]:
                raise InputError(f"{low}={values[low]!r} must be below {high}={values[high]!r}")

    # ------------------------------------------------------------ fast FMI access
    # Outputs named in ``derived_outputs`` are computed by ``compute_derived_outputs``
    # only when a getReal asks for one of them (the airframe's load factors need a
    # force evaluation that its other outputs do not).
    derived_outputs: tuple = ()

    def _reader(self, vrs) -> tuple:
        """(read, outputs, derived) for this list of value references: ``read()`` returns
        their values as a list; ``outputs``/``derived`` tell whether an output / a derived
        output is among them. Built once per distinct list (the master asks for the same
        few at every step)."""
        table = self._real_table
        if table is None:
            derived = set(self.derived_outputs)
            table = self._real_table = {
                vr: (v.name, 0 if v.causality != Fmi2Causality.output else
                     2 if v.name in derived else 1)
                for vr, v in self.vars.items() if isinstance(v, Real)}
        entries = [table[vr] for vr in vrs]  # KeyError: not a Real
        names = [name for name, _ in entries]
        kinds = {kind > 0 for _, kind in entries}
        if len(names) == 1:
            read_one = itemgetter(names[0])
            source = self._outputs if entries[0][1] else self.__dict__
            read = lambda: [read_one(source)]  # noqa: E731
        elif len(kinds) == 1:  # all outputs or all other variables: one C-level getter
            read_many = itemgetter(*names)
            source = self._outputs if kinds == {True} else self.__dict__
            read = lambda: list(read_many(source))  # noqa: E731
        else:
            outputs, d = self._outputs, self.__dict__
            read = lambda: [outputs[n] if k else d[n] for n, k in entries]  # noqa: E731
        return (read, any(kind > 0 for _, kind in entries),
                any(kind == 2 for _, kind in entries))

    def get_real(self, vrs):
        """pythonfmu's get_real without a Python call per variable: outputs are
        refreshed once, then read from the cache."""
        if not self._readable:
            raise self._refuse("fmi2GetReal")
        key = tuple(vrs)
        reader = self._readers.get(key)
        if reader is None:
            try:
                reader = self._reader(vrs)
            except KeyError:
                return super().get_real(vrs)  # not a Real: pythonfmu's own error
            if len(self._readers) < 64:
                self._readers[key] = reader
        read, outputs, derived = reader
        if outputs and self._dirty:
            self._refresh()
        if derived and self._derived_dirty:
            self._refresh_derived()
        return read()

    def _plan(self, vrs) -> tuple:
        """(names, first fixed parameter or None, range checks [(position, name)], whether
        parameters are among them) of an fmi2SetReal of these value references; CallError
        for one that cannot be set at all (nothing is written then)."""
        names, fixed, checks = [], None, []
        for i, vr in enumerate(vrs):
            var = self.vars.get(vr) if isinstance(vr, int) else None
            if var is None:
                raise CallError(f"valueReference {vr!r} is not a variable of "
                                f"{self.modelName}")
            if not isinstance(var, Real):
                raise CallError(f"{var.name} (valueReference {vr}) is not a Real")
            if var.causality == Fmi2Causality.output:
                raise CallError(f"{var.name} (valueReference {vr}) is an output: "
                                "outputs cannot be set")
            names.append(var.name)
            if var.causality == Fmi2Causality.parameter:
                checks.append((i, var.name))
                if fixed is None and var.variability == Fmi2Variability.fixed:
                    fixed = var.name
        return names, fixed, checks, bool(checks)

    def set_real(self, vrs, values):
        """Write every value or none (CallError/InputError name the first refused one)."""
        if not self._writable:
            raise self._refuse("fmi2SetReal")
        if vrs == self._set_vrs:
            names, fixed, checks, parameters = self._set_plan
        else:
            plan = self._plan(vrs)
            self._set_vrs, self._set_plan = list(vrs), plan
            names, fixed, checks, parameters = plan
        if len(values) != len(names):
            raise CallError(f"{len(values)} values for {len(names)} value references")
        if fixed is not None and self._running:
            raise CallError(f"{fixed} is a fixed parameter: it can be set only before "
                            f"fmi2ExitInitializationMode (state {self._state})")
        total = sum(values)
        if total - total != 0.0:  # a NaN or inf among them (or an overflow of huge values)
            for name, value in zip(names, values):
                if not math.isfinite(value):
                    raise InputError(f"{name}={value!r} is not a finite number")
        if parameters:
            for i, name in checks:
                self._check_range(name, values[i])
            if self._running:  # tunable parameters between steps: checked with the others
                self.check_parameters(ChainMap(dict(zip(names, values)), self.__dict__))
        # the C side passes Python floats; plain attributes, so the instance dict is updated
        self.__dict__.update(zip(names, values))
        self._dirty = self.inputs_changed = True
        if parameters:
            self.parameters_changed = True

    # no Integer, Boolean or String variables: pythonfmu's errors, after the state check
    def get_integer(self, vrs):
        self.check_call("fmi2GetInteger")
        return super().get_integer(vrs)

    def get_boolean(self, vrs):
        self.check_call("fmi2GetBoolean")
        return super().get_boolean(vrs)

    def get_string(self, vrs):
        self.check_call("fmi2GetString")
        return super().get_string(vrs)

    def set_integer(self, vrs, values):
        self.check_call("fmi2SetInteger")
        return super().set_integer(vrs, values)

    def set_boolean(self, vrs, values):
        self.check_call("fmi2SetBoolean")
        return super().set_boolean(vrs, values)

    def set_string(self, vrs, values):
        self.check_call("fmi2SetString")
        return super().set_string(vrs, values)

    def _refresh(self) -> None:
        try:
            outputs = self.compute_outputs()
        except Exception as exc:  # noqa: BLE001 - no outputs for these values: say why
            raise InputError(f"no outputs for the current values: {exc}") from None
        self._outputs.update(outputs)
        self._dirty = False
        self._derived_dirty = True

    def _refresh_derived(self) -> None:
        try:
            outputs = self.compute_derived_outputs()
        except Exception as exc:  # noqa: BLE001
            raise InputError(f"no outputs for the current values: {exc}") from None
        self._outputs.update(outputs)
        self._derived_dirty = False

    def _output(self, name: str) -> float:
        if self._dirty:
            self._refresh()
        if self._derived_dirty and name in self.derived_outputs:
            self._refresh_derived()
        return self._outputs[name]

    # ------------------------------------------------------------ model description
    def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
        """pythonfmu's XML completed by ``model_description.complete`` (exact start values,
        ranges, units, output dependencies, InitialUnknowns, state capabilities, a GUID
        derived from the bundled code)."""
        options = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True, **model_options}
        # pythonfmu reads each start value with get_real, which the state machine refuses
        # before initialization: read the attributes directly meanwhile
        self.get_real = lambda vrs: [getattr(self, self.vars[vr].name) for vr in vrs]
        try:
            root = super().to_xml(options)
        finally:
            del self.get_real
        return complete(self, root)

    def dependencies(self) -> Dict[str, tuple]:
        """Output -> the inputs it depends on directly (direct feedthrough), in the
        order of the outputs."""
        inputs = tuple(v.name for v in self.vars.values() if v.causality == Fmi2Causality.input)
        return {v.name: inputs if self.feedthrough is None else tuple(self.feedthrough.get(v.name, ()))
                for v in self.vars.values() if v.causality == Fmi2Causality.output}

    # ------------------------------------------------------------ to override
    def compute_outputs(self) -> Dict[str, float]:
        """Outputs from the current inputs, parameters and internal state."""
        raise NotImplementedError

    def compute_derived_outputs(self) -> Dict[str, float]:
        """The ``derived_outputs``, after compute_outputs for the same inputs."""
        return {}

    def start(self) -> None:
        """Build the internal state from the parameters (end of initialization)."""

    def advance(self, current_time: float, step_size: float) -> None:
        """Integrate the internal state over one communication step."""

    def internal_state(self) -> Dict[str, Any]:
        return {}

    def restore_internal_state(self, state: Dict[str, Any]) -> None:
        pass

    # ------------------------------------------------------------ FMI calls
    def setup_experiment(self, start_time: float, stop_time: Optional[float] = None,
                         tolerance: Optional[float] = None):
        if self._state != INSTANTIATED:
            raise self._refuse("fmi2SetupExperiment")
        if not math.isfinite(start_time):
            raise CallError(f"startTime={start_time!r}: expected a finite time")
        if stop_time is not None and not (math.isfinite(stop_time) and stop_time >= start_time):
            raise CallError(f"stopTime={stop_time!r}: expected a finite time "
                            f">= startTime={start_time!r}")
        if tolerance is not None and not (math.isfinite(tolerance) and tolerance > 0.0):
            raise CallError(f"tolerance={tolerance!r}: expected a finite "
                            "number > 0")
        self._start_time, self._stop_time = float(start_time), stop_time
        self._time = self._start_time

    def enter_initialization_mode(self):
        if self._state != INSTANTIATED:
            raise self._refuse("fmi2EnterInitializationMode")
        self._enter(INITIALIZATION_MODE)

    def exit_initialization_mode(self):
        if self._state != INITIALIZATION_MODE:
            raise self._refuse("fmi2ExitInitializationMode")
        self._running = True
        self._dirty = True
        try:
            for name in self.ranges:  # set through fmi2SetReal, they are; in process, maybe not
                self._check_range(name, self.__dict__[name])
            self.check_parameters(self.__dict__)
            self.start()
        except Exception as exc:  # noqa: BLE001 - any failure of the model's start
            self._failed = self._clean(f"initialization failed: {exc}")
            self._enter(ERROR)
            raise InitializationError(self._failed) from None
        self._time = self._start_time
        self._enter(STEP_COMPLETE)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._state != STEP_COMPLETE:
            raise self._refuse("fmi2DoStep")
        if not 0.0 < step_size < INF:
            raise CallError(f"communicationStepSize={step_size!r} s: expected a "
                            "finite step > 0")
        t = self._time
        if current_time != t and not times_close(current_time, t):
            raise CallError(f"currentCommunicationPoint={current_time!r} s, but the "
                            f"FMU is at t={t!r} s (the end of its last step; tolerance "
                            f"{TIME_RTOL:g} x max(1, |t|) s)")
        end = current_time + step_size
        stop = self._stop_time
        if stop is not None and end > stop and not times_close(end, stop):
            raise CallError(f"the step to t={end!r} s passes stopTime={stop!r} s "
                            "(fmi2SetupExperiment)")
        try:
            self.advance(current_time, step_size)
        except Terminated as exc:
            self.terminated, self._terminated_message = True, self._clean(str(exc))
            self._discarded = self._terminated_message
            self.log(self._terminated_message, Fmi2Status.discard, "logStatusDiscard")
            self._dirty = True
            self._enter(STEP_FAILED)
            return False
        except Exception as exc:  # noqa: BLE001 - the model refused the step: discard
            self._discarded = self._clean(f"{self.instance_name} at t={current_time:g} s: {exc}")
            self.log(self._discarded, Fmi2Status.discard, "logStatusDiscard")
            self._enter(STEP_FAILED)
            return False
        self._time = end
        self._dirty = True
        return True

    def terminate(self):
        if self._state not in (STEP_COMPLETE, STEP_FAILED):
            raise self._refuse("fmi2Terminate")
        self._enter(TERMINATED)

    # ------------------------------------------------------------ helpers
    @staticmethod
    def _clean(msg: str) -> str:
        return msg.replace("%", " percent")

    def warn(self, msg: str) -> None:
        self.log(self._clean(msg), Fmi2Status.warning, "logStatusWarning")
