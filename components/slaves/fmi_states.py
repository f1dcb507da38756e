"""The FMI 2.0 state machines of the two interfaces (FMI 2.0.4: Co-Simulation section 4.2.4,
Model Exchange section 3.2.3, the tables of calls per state).

An instance follows the machine of the interface it was instantiated for (``fmuType`` of
fmi2Instantiate: ``CO_SIMULATION`` or ``MODEL_EXCHANGE``). States, with the standard's names:

* ``instantiated``: after fmi2Instantiate (and fmi2Reset);
* ``initializationMode``: between fmi2EnterInitializationMode and fmi2ExitInitializationMode;
* Co-Simulation: ``stepComplete`` after a successful initialization or fmi2DoStep;
  ``stepFailed``: the last fmi2DoStep returned fmi2Discard (the model refused the step, or
  ended the simulation: fmi2Terminated);
* Model Exchange: ``eventMode`` after the initialization and fmi2EnterEventMode (discrete
  modes are updated by fmi2NewDiscreteStates); ``continuousTimeMode`` after
  fmi2EnterContinuousTimeMode (the host integrates the states, the modes are held);
* ``terminated``: after fmi2Terminate;
* ``error``: the model failed (its initialization did).

``stepInProgress`` and ``stepCanceled`` never occur: steps are synchronous; nor does
``fatal``.

``ALLOWED`` (Co-Simulation) and ``ME_ALLOWED`` (Model Exchange) map every FMI 2.0 call that
reaches an instance to the states in which the standard allows it; the calls of the other
interface are never allowed. One departure, documented in docs/fmus.md: a call refused with
fmi2Error because of its arguments or the state changes nothing, the state included (the
standard would only allow fmi2Reset, fmi2FreeInstance or fmi2SetFMUstate afterwards).
"""

from __future__ import annotations

import re

CO_SIMULATION, MODEL_EXCHANGE = "coSimulation", "modelExchange"  # the XML elements' names

INSTANTIATED = "instantiated"
INITIALIZATION_MODE = "initializationMode"
STEP_COMPLETE = "stepComplete"
STEP_FAILED = "stepFailed"
EVENT_MODE = "eventMode"
CONTINUOUS_TIME_MODE = "continuousTimeMode"
TERMINATED = "terminated"
ERROR = "error"
STATES = (INSTANTIATED, INITIALIZATION_MODE, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR)
ME_STATES = (INSTANTIATED, INITIALIZATION_MODE, EVENT_MODE, CONTINUOUS_TIME_MODE, TERMINATED, ERROR)

# the calls of one interface only (the rest are common to both)
CS_CALLS = (
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
)
ME_CALLS = (
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetEventIndicators",
    "fmi2GetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetNominalsOfContinuousStates",
)
NEVER: frozenset[str] = frozenset()


def _common(states: tuple, readable: frozenset, writable: frozenset, running: frozenset) -> dict:
    """The rows both interfaces share, for that interface's states."""
    every = frozenset(states)
    return {
        "fmi2SetDebugLogging": every,
        "fmi2SetupExperiment": frozenset({INSTANTIATED}),
        "fmi2EnterInitializationMode": frozenset({INSTANTIATED}),
        "fmi2ExitInitializationMode": frozenset({INITIALIZATION_MODE}),
        "fmi2Terminate": running,
        "fmi2Reset": every,
        "fmi2FreeInstance": every,
        **{f"fmi2Get{t}": readable for t in ("Real", "Integer", "Boolean", "String")},
        "fmi2SetReal": writable,
        **{
            f"fmi2Set{t}": writable - {CONTINUOUS_TIME_MODE}
            for t in ("Integer", "Boolean", "String")
        },
        **{
            call: every
            for call in (
                "fmi2GetFMUstate",
                "fmi2SetFMUstate",
                "fmi2FreeFMUstate",
                "fmi2SerializedFMUstateSize",
                "fmi2SerializeFMUstate",
                "fmi2DeSerializeFMUstate",
            )
        },
        "fmi2GetDirectionalDerivative": readable,
    }


# fmi2Get<type>: outputs are computed from initialization mode on; in stepFailed they are
# those of the last successful time, in terminated and error the last ones computed
READABLE = frozenset({INITIALIZATION_MODE, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR})
# fmi2Set<type>: which variables, per state, is the slave's business (variability)
WRITABLE = frozenset({INSTANTIATED, INITIALIZATION_MODE, STEP_COMPLETE})
# fmi2Get<type>Status: after a step
STATUS = frozenset({STEP_COMPLETE, STEP_FAILED, TERMINATED})

ALLOWED = {
    **_common(STATES, READABLE, WRITABLE, frozenset({STEP_COMPLETE, STEP_FAILED})),
    "fmi2SetRealInputDerivatives": WRITABLE,
    "fmi2GetRealOutputDerivatives": frozenset({STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR}),
    "fmi2DoStep": frozenset({STEP_COMPLETE}),
    "fmi2CancelStep": NEVER,  # only in stepInProgress, which never occurs
    **{f"fmi2Get{t}Status": STATUS for t in ("", "Real", "Integer", "Boolean", "String")},
    **{call: NEVER for call in ME_CALLS},
}

# Model Exchange: fmi2SetReal takes continuous inputs only in continuousTimeMode (the
# slave checks which variables); the getters work from initialization mode on
ME_READABLE = frozenset({INITIALIZATION_MODE, EVENT_MODE, CONTINUOUS_TIME_MODE, TERMINATED, ERROR})
ME_WRITABLE = frozenset({INSTANTIATED, INITIALIZATION_MODE, EVENT_MODE, CONTINUOUS_TIME_MODE})
ME_RUNNING = frozenset({EVENT_MODE, CONTINUOUS_TIME_MODE})

ME_ALLOWED = {
    **_common(ME_STATES, ME_READABLE, ME_WRITABLE, ME_RUNNING),
    "fmi2EnterEventMode": ME_RUNNING,
    "fmi2NewDiscreteStates": frozenset({EVENT_MODE}),
    "fmi2EnterContinuousTimeMode": frozenset({EVENT_MODE}),
    "fmi2CompletedIntegratorStep": frozenset({CONTINUOUS_TIME_MODE}),
    "fmi2SetTime": ME_RUNNING,
    "fmi2SetContinuousStates": frozenset({CONTINUOUS_TIME_MODE}),
    "fmi2GetEventIndicators": ME_READABLE,
    "fmi2GetContinuousStates": ME_READABLE,
    "fmi2GetDerivatives": ME_READABLE - {INITIALIZATION_MODE},
    "fmi2GetNominalsOfContinuousStates": ME_READABLE - {INITIALIZATION_MODE} | {INSTANTIATED},
    **{call: NEVER for call in CS_CALLS},
}


class Machine:
    """One interface's state machine: its states, its table, the states in which the
    getters and fmi2SetReal work, and what a host can do next in each state.

    The slave names a call by its FMI 2.0 name (``fmi2DoStep``), the key; ``call(key)`` is
    this machine's own name of it (``fmi3DoStep`` in FMI 3.0, ``fmi3_states.NAMES``) and
    ``say(text)`` a message with every FMI 2.0 name in it so translated. ``never`` gives
    the reason of the calls a state never allows (FMI 3.0: the event mode in
    Co-Simulation, clocks...); ``failed`` is the state a failed initialization leaves
    (error in FMI 2.0, terminated in FMI 3.0), ``discarded`` the state a discarded step
    leaves (stepFailed in FMI 2.0; None: FMI 3.0 stays in stepMode)."""

    def __init__(
        self,
        interface: str,
        states: tuple,
        allowed: dict,
        readable: frozenset,
        writable: frozenset,
        own: tuple,
        next_steps: dict,
        version: str = "2.0",
        other: tuple = (),
        names: dict | None = None,
        never: dict | None = None,
        chooser: str = "fmi2Instantiate's fmuType chooses the interface",
        failed: str = ERROR,
        discarded: str | None = STEP_FAILED,
    ):
        self.interface, self.states, self.allowed = interface, states, allowed
        self.readable, self.writable, self.own, self.next_steps = (
            readable,
            writable,
            own,
            next_steps,
        )
        self.version, self.other, self.names = version, other, names or {}
        self.never, self.chooser = never or {}, chooser
        self.failed, self.discarded = failed, discarded
        self.started = states[2]  # after a successful initialization: stepComplete or
        # stepMode (Co-Simulation), eventMode (Model Exchange)

    def call(self, key: str) -> str:
        """This machine's name of the call the slave names ``key`` (its FMI 2.0 name)."""
        return self.names.get(key, key)

    def say(self, text: str) -> str:
        """``text`` with every FMI 2.0 function and status name in this version's words."""
        if not self.names:
            return text
        return re.sub(r"fmi2[A-Za-z]+", lambda m: self.names.get(m.group(), m.group()), text)

    def rows(self) -> list:
        """The calls of this interface (the common ones, then its own), as docs/fmus.md
        tabulates them."""
        return [call for call in self.allowed if call not in self.other]

    def refusal(self, call: str, state: str, why: str = "") -> StateError:
        """The StateError for ``call`` in ``state``: names both, the states that allow the
        call and what the host can do."""
        allowed = sorted(self.allowed.get(call, ()), key=self.states.index)
        if allowed:
            where = f"allowed in {', '.join(allowed)}"
        elif call in self.other:
            kind = "Co-Simulation" if self.interface == MODEL_EXCHANGE else "Model Exchange"
            mine = "Model Exchange" if self.interface == MODEL_EXCHANGE else "Co-Simulation"
            where = f"a {kind} function; this instance was instantiated for {mine}"
            why = why or self.chooser
        elif call in self.never:
            where = f"never allowed here: {self.never[call]}"
        else:
            where = "never allowed here"
        return StateError(
            f"{call} is not allowed in state {state} ({where}; {why or self.next_steps[state]})"
        )


_NEXT = {
    INSTANTIATED: "call fmi2SetupExperiment and fmi2EnterInitializationMode first",
    INITIALIZATION_MODE: "call fmi2ExitInitializationMode first",
    TERMINATED: "after fmi2Terminate only the getters, fmi2Reset and fmi2FreeInstance remain",
    ERROR: "the FMU failed; fmi2Reset or fmi2FreeInstance",
}
CO_SIMULATION_MACHINE = Machine(
    CO_SIMULATION,
    STATES,
    ALLOWED,
    READABLE,
    WRITABLE,
    CS_CALLS,
    {
        **_NEXT,
        STEP_COMPLETE: "the FMU is initialized and stepping",
        STEP_FAILED: "the last fmi2DoStep returned fmi2Discard; fmi2SetFMUstate to an earlier "
        "state, fmi2Terminate or fmi2Reset",
    },
    other=ME_CALLS,
)
MODEL_EXCHANGE_MACHINE = Machine(
    MODEL_EXCHANGE,
    ME_STATES,
    ME_ALLOWED,
    ME_READABLE,
    ME_WRITABLE,
    ME_CALLS,
    {
        **_NEXT,
        EVENT_MODE: "call fmi2NewDiscreteStates until it needs no new discrete states, "
        "then fmi2EnterContinuousTimeMode",
        CONTINUOUS_TIME_MODE: "the FMU is initialized and integrating; fmi2EnterEventMode at an "
        "event",
    },
    other=CS_CALLS,
)
MACHINES = {CO_SIMULATION: CO_SIMULATION_MACHINE, MODEL_EXCHANGE: MODEL_EXCHANGE_MACHINE}
# what a host can do next, per Co-Simulation state (the end of a refusal message)
NEXT = CO_SIMULATION_MACHINE.next_steps


class StateError(Exception):
    """A call the state machine does not allow in the current state (fmi2Error; nothing
    changes)."""


class CallError(ValueError):
    """A call whose arguments the FMU refuses: a value reference, a variable that cannot be
    set now, an illegal step (fmi2Error; nothing changes)."""


def refusal(call: str, state: str, why: str = "") -> StateError:
    """``CO_SIMULATION_MACHINE.refusal``: the StateError of a Co-Simulation instance."""
    return CO_SIMULATION_MACHINE.refusal(call, state, why)
