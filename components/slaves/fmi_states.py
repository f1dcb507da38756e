"""The FMI 2.0 Co-Simulation state machine (FMI 2.0.4, section 4.2.4, table of calls per state).

States, with the standard's names:

* ``instantiated``: after fmi2Instantiate (and fmi2Reset);
* ``initializationMode``: between fmi2EnterInitializationMode and fmi2ExitInitializationMode;
* ``stepComplete``: after a successful initialization or fmi2DoStep;
* ``stepFailed``: the last fmi2DoStep returned fmi2Discard (the model refused the step, or
  ended the simulation: fmi2Terminated);
* ``terminated``: after fmi2Terminate;
* ``error``: the model failed (its initialization did).

``stepInProgress`` and ``stepCanceled`` never occur: steps are synchronous.

``ALLOWED`` maps every FMI 2.0 Co-Simulation call that reaches an instance to the states in
which the standard allows it. One departure, documented in docs/fmus.md: a call refused with
fmi2Error because of its arguments or the state changes nothing, the state included (the
standard would only allow fmi2Reset, fmi2FreeInstance or fmi2SetFMUstate afterwards).
"""
from __future__ import annotations

INSTANTIATED = "instantiated"
INITIALIZATION_MODE = "initializationMode"
STEP_COMPLETE = "stepComplete"
STEP_FAILED = "stepFailed"
TERMINATED = "terminated"
ERROR = "error"
STATES = (INSTANTIATED, INITIALIZATION_MODE, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR)

ANY = frozenset(STATES)
# fmi2Get<type>: outputs are computed from initialization mode on; in stepFailed they are
# those of the last successful time, in terminated and error the last ones computed
READABLE = frozenset({INITIALIZATION_MODE, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR})
# fmi2Set<type>: which variables, per state, is the slave's business (variability)
WRITABLE = frozenset({INSTANTIATED, INITIALIZATION_MODE, STEP_COMPLETE})
# fmi2Get<type>Status: after a step
STATUS = frozenset({STEP_COMPLETE, STEP_FAILED, TERMINATED})

ALLOWED = {
    "fmi2SetDebugLogging": ANY,
    "fmi2SetupExperiment": frozenset({INSTANTIATED}),
    "fmi2EnterInitializationMode": frozenset({INSTANTIATED}),
    "fmi2ExitInitializationMode": frozenset({INITIALIZATION_MODE}),
    "fmi2Terminate": frozenset({STEP_COMPLETE, STEP_FAILED}),
    "fmi2Reset": ANY,
    "fmi2FreeInstance": ANY,
    **{f"fmi2Get{t}": READABLE for t in ("Real", "Integer", "Boolean", "String")},
    **{f"fmi2Set{t}": WRITABLE for t in ("Real", "Integer", "Boolean", "String")},
    **{call: ANY for call in ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
                              "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
                              "fmi2DeSerializeFMUstate")},
    "fmi2GetDirectionalDerivative": READABLE,
    "fmi2SetRealInputDerivatives": WRITABLE,
    "fmi2GetRealOutputDerivatives": frozenset({STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR}),
    "fmi2DoStep": frozenset({STEP_COMPLETE}),
    "fmi2CancelStep": frozenset(),  # only in stepInProgress, which never occurs
    **{f"fmi2Get{t}Status": STATUS for t in ("", "Real", "Integer", "Boolean", "String")},
}

# what a host can do next, per state (the end of a refusal message)
NEXT = {
    INSTANTIATED: "call fmi2SetupExperiment and fmi2EnterInitializationMode first",
    INITIALIZATION_MODE: "call fmi2ExitInitializationMode first",
    STEP_COMPLETE: "the FMU is initialized and stepping",
    STEP_FAILED: "the last fmi2DoStep returned fmi2Discard; fmi2SetFMUstate to an earlier "
                 "state, fmi2Terminate or fmi2Reset",
    TERMINATED: "after fmi2Terminate only the getters, fmi2Reset and fmi2FreeInstance remain",
    ERROR: "the FMU failed; fmi2Reset or fmi2FreeInstance",
}


class StateError(Exception):
    """A call the state machine does not allow in the current state (fmi2Error; nothing
    changes)."""


class CallError(ValueError):
    """A call whose arguments the FMU refuses: a value reference, a variable that cannot be
    set now, an illegal step (fmi2Error; nothing changes)."""


def refusal(call: str, state: str, why: str = "") -> StateError:
    """The StateError for ``call`` in ``state``: names both, the states that allow the call
    and what the host can do."""
    allowed = sorted(ALLOWED.get(call, ()), key=STATES.index)
    where = f"allowed in {', '.join(allowed)}" if allowed else "never allowed here"
    return StateError(f"{call} is not allowed in state {state} ({where}; {why or NEXT[state]})")
