"""Common machinery of the cruisefmu slaves (pythonfmu 0.7).

* The FMI state machines (``fmi_states`` for FMI 2.0, ``fmi3_states`` for FMI 3.0), one per
  interface: an instance follows the one of the ``fmuType`` it was instantiated for and of
  the FMI version of the runtime that made it (the runtime passes ``fmu_type`` and
  ``fmi_version``; Co-Simulation and FMI 2.0 without them). Every call checks the state; a
  call in the wrong state raises ``StateError`` naming the call (in its version's name) and
  the state, which the FMI runtime returns as fmi2Error/fmi3Error with that one-line
  message (docs/fmus.md). Calls the runtime answers in C ask ``check_call`` first. The Model
  Exchange calls: ``model_exchange.ModelExchangeMixin``; what FMI 3.0 adds (the variables
  time and the event indicators, the other value types): ``fmi3_variables``.
* A refused call changes nothing: fmi2SetReal checks every value reference and value
  (finite; parameters within their range; fixed parameters only before the end of
  initialization) before it writes any (``access.VariableAccessMixin``).
* Ports are Real variables whose FMI unit follows from the name's suffix
  (``UNIT_SUFFIXES``); parameters carry a range (``min``/``max`` in the XML):
  ``port_declarations.PortDeclarationsMixin``.
* Outputs are computed on demand from the current inputs and internal state, so they
  are valid right after initialization and reflect direct feedthrough; fmi2GetReal
  of outputs the model cannot compute is an error, never stale values with fmi2OK.
* The model-side interface both interfaces use (continuous states, derivatives, event
  indicators, modes): ``continuous.ContinuousModel``.
* The FMU state (``fmi2GetFMUstate``/serialize) holds every variable, the state
  machine's state and time, and the internal state returned by ``internal_state``;
  JSON keeps floats exact; a state is checked field by field before it is set.
* Log messages always carry a category and never contain ``%`` (a C host would treat
  it as a printf directive).
"""

from __future__ import annotations

import math
from typing import Any
from xml.etree.ElementTree import Element

from pythonfmu import Fmi2Causality, Fmi2Slave
from pythonfmu.enums import Fmi2Status

from .access import InputError, VariableAccessMixin  # noqa: F401
from .continuous import ContinuousModel, Discarded  # noqa: F401
from .fmi3_states import MACHINES3
from .fmi3_variables import Fmi3VariablesMixin
from .fmi_states import (
    CO_SIMULATION,
    INITIALIZATION_MODE,
    INSTANTIATED,
    MACHINES,
    MODEL_EXCHANGE,
    STEP_FAILED,
    TERMINATED,
    CallError,
    StateError,
)
from .fmu_state import FmuStateMixin
from .model_description import UNIT_SUFFIXES, complete, number, unit_of  # noqa: F401
from .model_description3 import fmi3_xml, terminals_xml
from .model_exchange import ModelExchangeMixin
from .port_declarations import PortDeclarationsMixin

VERSIONS = {"2.0": MACHINES, "3.0": MACHINES3}  # fmi_version -> fmu_type -> Machine

# fmi2DoStep: currentCommunicationPoint must equal the FMU's time (the end of its last step)
# within TIME_RTOL * max(1, |t|) s; the end of a step may pass a defined stopTime by as much
TIME_RTOL = 1e-9
INF = math.inf


def times_close(t: float, reference: float) -> bool:
    """|t - reference| <= TIME_RTOL * max(1, |reference|), the reference finite (False for
    a NaN or infinite t)."""
    return abs(t - reference) <= TIME_RTOL * max(1.0, abs(reference))


class InitializationError(Exception):
    """The model could not start from its parameters (fmi2ExitInitializationMode)."""


class Terminated(Exception):
    """An event of the model ends the simulation (the airframe's ground contact): the slave
    sets ``terminated`` and logs the message once. FMI 2.0: the step returns fmi2Discard
    (state stepFailed; the host reads fmi2GetBooleanStatus(fmi2Terminated)); FMI 3.0: fmi3OK
    with terminateSimulation true and lastSuccessfulTime ``time`` (the moment the model
    ended it, where the state stays; stepMode, and no further step)."""

    def __init__(self, message: str, time: float | None = None):
        super().__init__(message)
        self.time = time


class ModelSlave(
    FmuStateMixin,
    ModelExchangeMixin,
    Fmi3VariablesMixin,
    VariableAccessMixin,
    PortDeclarationsMixin,
    ContinuousModel,
    Fmi2Slave,
):
    """Base of every cruisefmu slave; subclasses declare ports in ``__init__``."""

    author = "cruisefmu"
    license = "MIT"
    log_categories = {
        **Fmi2Slave.log_categories,
        "logEvents": "Events of the model: the end of the simulation at an "
        "event (Model Exchange) or in a step (FMI 3.0 "
        "Co-Simulation)",
    }

    # output name -> input names it depends on directly; None = every input
    feedthrough: dict[str, tuple] | None = None
    # the ports grouped into terminals (FMI 3.0): (name, description, port names)
    terminals: tuple = ()

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        interface = kwargs.get("fmu_type", CO_SIMULATION)
        version = kwargs.get("fmi_version", "2.0")
        if interface not in MACHINES:
            raise CallError(
                f"fmu_type={interface!r}: expected {CO_SIMULATION!r} or {MODEL_EXCHANGE!r}"
            )
        if version not in VERSIONS:
            raise CallError(f"fmi_version={version!r}: expected one of {', '.join(VERSIONS)}")
        self.interface, self.fmi_version = interface, version
        self._machine = VERSIONS[version][interface]
        # the state fmi2DoStep/fmi3DoStep needs (None in Model Exchange: never)
        self._stepping = self._machine.started if interface == CO_SIMULATION else None
        self._init_port_declarations()
        self._dirty = True
        self._running = False  # initialization exited (successfully or not)
        self._outputs: dict[str, float] = {}
        self._computed: set = set()  # outputs, states and derivatives: never set, not in a state
        self._real_table = None
        self._readers: dict[tuple, tuple] = {}  # getReal value references -> _reader()
        self._set_vrs = None  # the value references of the last fmi2SetReal, and its plan
        self._set_plan = None
        self._derived_dirty = True
        self._failed: str | None = None  # why the initialization failed
        self._discarded = ""  # why the last step was discarded
        # True once an event of the model ended the simulation (see Terminated); a new
        # instance (fmi2Reset builds one) starts False again
        self.terminated: bool = False
        self._terminated_message = ""
        self.parameters_changed = True  # set by a setReal of a parameter; slaves may cache on it
        self.inputs_changed = True  # set by every setReal; a slave may keep what it derived
        # from its inputs (validation, errors) until then
        self._start_time, self._stop_time, self._time = 0.0, None, 0.0
        self._init_continuous()
        self._init_model_exchange()
        self._enter(INSTANTIATED)

    # ------------------------------------------------------------------ states
    def _enter(self, state: str) -> None:
        self._state = state
        self._readable = state in self._machine.readable  # flags: the hot calls test one
        self._writable = state in self._machine.writable  # attribute

    @property
    def fmi_state(self) -> str:
        """The state machine's state (fmi_states.STATES or ME_STATES)."""
        return self._state

    def _why(self) -> str:
        """Why the current state refuses calls, where it has a reason of its own (a failed
        initialization, a discarded step), in this instance's version's words."""
        why = ""
        if self._state == self._machine.failed and self._failed:
            why = f"{self._failed}; fmi2Reset or fmi2FreeInstance"
        elif self._state == STEP_FAILED and self._discarded:
            why = (
                f"the last fmi2DoStep returned fmi2Discard: {self._discarded}; "
                "fmi2SetFMUstate to an earlier state, fmi2Terminate or fmi2Reset"
            )
        return self._machine.say(why)

    def _refuse(self, key: str) -> StateError:
        """The StateError of the call the slave names ``key`` (its FMI 2.0 name) in the
        current state, in the words of this instance's FMI version."""
        return self._machine.refusal(self._machine.call(key), self._state, self._why())

    def _allow(self, key: str) -> None:
        """StateError unless the call the slave names ``key`` is allowed now."""
        if self._state not in self._machine.allowed[self._machine.call(key)]:
            raise self._refuse(key)

    def _say(self, text: str) -> str:
        """``text`` with its FMI 2.0 names in this instance's version's words."""
        return self._machine.say(text)

    def check_call(self, call: str) -> None:
        """Raise StateError unless the call ``call`` of this instance's FMI version (e.g.
        "fmi2GetRealStatus", "fmi3GetOutputDerivatives") is allowed in the current state;
        the runtime asks this before the calls it answers in C (CONTRACTS.md, rule 2)."""
        allowed = self._machine.allowed.get(call)
        if allowed is None:
            raise CallError(f"{call!r} is not an FMI {self.fmi_version} function of an instance")
        if self._state not in allowed:
            raise self._machine.refusal(call, self._state, self._why())

    # ------------------------------------------------------------ model description
    def to_xml(
        self, model_options: dict[str, Any] | None = None, model_exchange: bool = True
    ) -> Element:
        """pythonfmu's XML completed by ``model_description.complete`` (exact start values,
        ranges, units, output dependencies, InitialUnknowns, state capabilities, a GUID
        derived from the bundled code; with ``model_exchange`` the ModelExchange element,
        Derivatives and the event indicators); ``model_options``: pythonfmu's, over ours."""
        options = {
            "canGetAndSetFMUstate": True,
            "canSerializeFMUstate": True,
            **(model_options or {}),
        }
        # pythonfmu reads each start value with get_real, which the state machine refuses
        # before initialization: read the attributes directly meanwhile (an instance
        # attribute over the method)
        self.__dict__["get_real"] = lambda vrs: [getattr(self, self.vars[vr].name) for vr in vrs]
        try:
            root = super().to_xml(options)
        finally:
            del self.__dict__["get_real"]
        return complete(self, root, model_exchange)

    def to_xml3(self, model_options: dict[str, Any] | None = None) -> Element:
        """The FMI 3.0 model description (``model_description3.fmi3_xml``) of a slave made
        with fmi_version "3.0": the FMI 2.0 one in FMI 3.0's terms."""
        return fmi3_xml(self, self.to_xml(model_options, model_exchange=True))

    def terminals_xml(self) -> Element:
        """terminalsAndIcons.xml of the slave's ``terminals`` (FMI 3.0)."""
        return terminals_xml(self)

    def dependencies(self) -> dict[str, tuple]:
        """Output -> the inputs it depends on directly (direct feedthrough), in the
        order of the outputs."""
        inputs = tuple(v.name for v in self.vars.values() if v.causality == Fmi2Causality.input)
        return {
            v.name: inputs if self.feedthrough is None else tuple(self.feedthrough.get(v.name, ()))
            for v in self.vars.values()
            if v.causality == Fmi2Causality.output
        }

    # ------------------------------------------------------------ to override
    def compute_outputs(self) -> dict[str, float]:
        """Outputs from the current inputs, parameters and internal state."""
        raise NotImplementedError

    def compute_derived_outputs(self) -> dict[str, float]:
        """The ``derived_outputs``, after compute_outputs for the same inputs."""
        return {}

    def start(self) -> None:
        """Build the internal state from the parameters (end of initialization)."""

    def advance(self, current_time: float, step_size: float) -> None:
        """Integrate the internal state over one communication step."""

    def internal_state(self) -> dict[str, Any]:
        return {}

    def restore_internal_state(self, state: dict[str, Any]) -> None:
        pass

    # ------------------------------------------------------------ FMI calls
    def setup_experiment(
        self,
        start_time: float,
        stop_time: float | None = None,
        tolerance: float | None = None,
    ):
        if self._state != INSTANTIATED:
            raise self._refuse("fmi2SetupExperiment")
        self._experiment(start_time, stop_time, tolerance)

    def _experiment(
        self, start_time: float, stop_time: float | None, tolerance: float | None
    ) -> None:
        """Start and stop time (FMI 2.0's fmi2SetupExperiment, FMI 3.0's
        fmi3EnterInitializationMode), checked before they are kept."""
        if not math.isfinite(start_time):
            raise CallError(f"startTime={start_time!r}: expected a finite time")
        if stop_time is not None and not (math.isfinite(stop_time) and stop_time >= start_time):
            raise CallError(
                f"stopTime={stop_time!r}: expected a finite time >= startTime={start_time!r}"
            )
        if tolerance is not None and not (math.isfinite(tolerance) and tolerance > 0.0):
            raise CallError(f"tolerance={tolerance!r}: expected a finite number > 0")
        self._start_time, self._stop_time = float(start_time), stop_time
        self._time = self._start_time

    def enter_initialization_mode(
        self,
        start_time: float | None = None,
        stop_time: float | None = None,
        tolerance: float | None = None,
    ):
        """FMI 2.0 without arguments; FMI 3.0 with the start time (and the stop time and
        tolerance when defined) of fmi3EnterInitializationMode."""
        if self._state != INSTANTIATED:
            raise self._refuse("fmi2EnterInitializationMode")
        if start_time is not None:
            self._experiment(start_time, stop_time, tolerance)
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
            if self.interface == MODEL_EXCHANGE:
                self.modes = self.choose_modes()
        except Exception as exc:
            self._failed = self._clean(f"initialization failed: {exc}")
            self._enter(self._machine.failed)
            raise InitializationError(self._failed) from None
        self._time = self._start_time
        self._enter(self._machine.started)

    def do_step(self, current_time: float, step_size: float) -> bool:
        """True: the step is done; False: the model refused it (logged; FMI 2.0 stepFailed,
        FMI 3.0 still stepMode) or ended the simulation (``terminated``)."""
        if self._state != self._stepping:
            raise self._refuse("fmi2DoStep")
        if self.terminated:  # FMI 3.0 (FMI 2.0 is in stepFailed then): no step after the end
            raise CallError(
                self._say(
                    f"the model ended the simulation ({self._terminated_message}); fmi2Terminate, "
                    "fmi2SetFMUstate to an earlier state or fmi2Reset"
                )
            )
        if not 0.0 < step_size < INF:
            raise CallError(f"communicationStepSize={step_size!r} s: expected a finite step > 0")
        t = self._time
        if current_time != t and not times_close(current_time, t):
            raise CallError(
                f"currentCommunicationPoint={current_time!r} s, but the "
                f"FMU is at t={t!r} s (the end of its last step; tolerance "
                f"{TIME_RTOL:g} x max(1, |t|) s)"
            )
        end = current_time + step_size
        stop = self._stop_time
        if stop is not None and end > stop and not times_close(end, stop):
            raise CallError(
                self._say(
                    f"the step to t={end!r} s passes stopTime={stop!r} s (fmi2SetupExperiment)"
                )
            )
        try:
            self.advance(current_time, step_size)
        except Terminated as exc:
            self.terminated, self._terminated_message = True, self._clean(str(exc))
            self._dirty = True
            if self._machine.discarded is None:  # FMI 3.0: fmi3OK with terminateSimulation
                self._time = current_time if exc.time is None else exc.time
                self.log(self._terminated_message, Fmi2Status.ok, "logEvents")
                return False
            self._discarded = self._terminated_message
            self.log(self._terminated_message, Fmi2Status.discard, "logStatusDiscard")
            self._enter(STEP_FAILED)
            return False
        except Exception as exc:
            self._discarded = self._clean(f"{self.instance_name} at t={current_time:g} s: {exc}")
            self.log(self._discarded, Fmi2Status.discard, "logStatusDiscard")
            if self._machine.discarded is not None:
                self._enter(self._machine.discarded)
            return False
        self._time = end
        self._dirty = True
        return True

    def do_step3(self, current_time: float, step_size: float) -> tuple:
        """fmi3DoStep: (discarded, terminateSimulation, lastSuccessfulTime)."""
        done = self.do_step(current_time, step_size)
        return (not done and not self.terminated, self.terminated, self._time)

    def terminate(self):
        self._allow("fmi2Terminate")
        self._enter(TERMINATED)

    # ------------------------------------------------------------ helpers
    @staticmethod
    def _clean(msg: str) -> str:
        return msg.replace("%", " percent")

    def warn(self, msg: str) -> None:
        self.log(self._clean(msg), Fmi2Status.warning, "logStatusWarning")
