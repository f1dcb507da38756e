"""The FMI 3.0 state machines of the two interfaces (FMI 3.0.2: the common states of section
2.3, Model Exchange section 3.2, Co-Simulation section 4.2), on ``fmi_states.Machine``.

The slave names every call by its FMI 2.0 name; ``NAMES`` gives the FMI 3.0 one (the
getters and setters of Real are those of Float64, fmi2NewDiscreteStates is
fmi3UpdateDiscreteStates, fmi2SetupExperiment's arguments come with
fmi3EnterInitializationMode). States, with the standard's names:

* ``instantiated``, ``initializationMode``, ``terminated`` as in FMI 2.0; a failed
  initialization leaves the FMU in ``terminated`` (FMI 3.0: a function that returns
  fmi3Error in the super state FMU State Settable moves the FMU there), where only the
  getters, fmi3Reset and fmi3FreeInstance remain;
* Co-Simulation: ``stepMode`` after the initialization. The event mode is not used
  (``hasEventMode="false"``: fmi3InstantiateCoSimulation with eventModeUsed true fails),
  so fmi3EnterEventMode, fmi3UpdateDiscreteStates and fmi3EnterStepMode are never allowed.
  A discarded fmi3DoStep leaves the FMU in ``stepMode`` at the time it was (fmi3Discard:
  "the FMU is in the same state as before the call"; a host may retry with another step);
* Model Exchange: ``eventMode`` after the initialization and fmi3EnterEventMode,
  ``continuousTimeMode`` after fmi3EnterContinuousTimeMode.

``ALLOWED3`` (Co-Simulation) and ``ME_ALLOWED3`` (Model Exchange) map every FMI 3.0 function
of an instance to the states the standard allows it in; the features these FMUs do not have
(clocks, structural parameters, Scheduled Execution) are never allowed, with the reason in
the message (``NEVER_WHY``). Calls refused with fmi3Error change nothing, the state included
(as in FMI 2.0, docs/fmus.md).
"""

from __future__ import annotations

from .fmi_states import (
    CO_SIMULATION,
    CONTINUOUS_TIME_MODE,
    EVENT_MODE,
    INITIALIZATION_MODE,
    INSTANTIATED,
    MODEL_EXCHANGE,
    NEVER,
    TERMINATED,
    Machine,
)

STEP_MODE = "stepMode"
CS_STATES3 = (INSTANTIATED, INITIALIZATION_MODE, STEP_MODE, TERMINATED)
ME_STATES3 = (INSTANTIATED, INITIALIZATION_MODE, EVENT_MODE, CONTINUOUS_TIME_MODE, TERMINATED)

TYPES = (
    "Float32",
    "Float64",
    "Int8",
    "UInt8",
    "Int16",
    "UInt16",
    "Int32",
    "UInt32",
    "Int64",
    "UInt64",
    "Boolean",
    "String",
    "Binary",
)
CLOCK_CALLS = (
    "fmi3GetClock",
    "fmi3SetClock",
    "fmi3GetIntervalDecimal",
    "fmi3GetIntervalFraction",
    "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction",
    "fmi3SetIntervalDecimal",
    "fmi3SetIntervalFraction",
    "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction",
)
CS_CALLS3 = ("fmi3EnterStepMode", "fmi3GetOutputDerivatives", "fmi3DoStep")
ME_CALLS3 = (
    "fmi3EnterContinuousTimeMode",
    "fmi3CompletedIntegratorStep",
    "fmi3SetTime",
    "fmi3SetContinuousStates",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators",
    "fmi3GetContinuousStates",
    "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfContinuousStates",
)

NO_EVENT_MODE = "the event mode is not used in Co-Simulation: hasEventMode is false"
NEVER_WHY = {
    **{call: "this FMU has no clocks" for call in CLOCK_CALLS},
    "fmi3EnterConfigurationMode": "this FMU has no structural parameters",
    "fmi3ExitConfigurationMode": "this FMU has no structural parameters",
    "fmi3ActivateModelPartition": "a Scheduled Execution function; this FMU offers "
    "Co-Simulation and Model Exchange",
}
CS_NEVER_WHY = {
    **NEVER_WHY,
    **{
        call: NO_EVENT_MODE
        for call in (
            "fmi3EnterEventMode",
            "fmi3UpdateDiscreteStates",
            "fmi3EvaluateDiscreteStates",
            "fmi3EnterStepMode",
        )
    },
}

# the FMI 3.0 name of each call the slave names by its FMI 2.0 name, and of the statuses
NAMES = {
    "fmi2SetDebugLogging": "fmi3SetDebugLogging",
    "fmi2SetupExperiment": "fmi3EnterInitializationMode",
    "fmi2EnterInitializationMode": "fmi3EnterInitializationMode",
    "fmi2ExitInitializationMode": "fmi3ExitInitializationMode",
    "fmi2Terminate": "fmi3Terminate",
    "fmi2Reset": "fmi3Reset",
    "fmi2FreeInstance": "fmi3FreeInstance",
    "fmi2GetReal": "fmi3GetFloat64",
    "fmi2SetReal": "fmi3SetFloat64",
    "fmi2GetInteger": "fmi3GetInt32",
    "fmi2SetInteger": "fmi3SetInt32",
    "fmi2GetBoolean": "fmi3GetBoolean",
    "fmi2SetBoolean": "fmi3SetBoolean",
    "fmi2GetString": "fmi3GetString",
    "fmi2SetString": "fmi3SetString",
    "fmi2GetFMUstate": "fmi3GetFMUState",
    "fmi2SetFMUstate": "fmi3SetFMUState",
    "fmi2FreeFMUstate": "fmi3FreeFMUState",
    "fmi2SerializedFMUstateSize": "fmi3SerializedFMUStateSize",
    "fmi2SerializeFMUstate": "fmi3SerializeFMUState",
    "fmi2DeSerializeFMUstate": "fmi3DeserializeFMUState",
    "fmi2GetDirectionalDerivative": "fmi3GetDirectionalDerivative",
    "fmi2GetRealOutputDerivatives": "fmi3GetOutputDerivatives",
    "fmi2DoStep": "fmi3DoStep",
    "fmi2EnterEventMode": "fmi3EnterEventMode",
    "fmi2NewDiscreteStates": "fmi3UpdateDiscreteStates",
    "fmi2EnterContinuousTimeMode": "fmi3EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep": "fmi3CompletedIntegratorStep",
    "fmi2SetTime": "fmi3SetTime",
    "fmi2SetContinuousStates": "fmi3SetContinuousStates",
    "fmi2GetEventIndicators": "fmi3GetEventIndicators",
    "fmi2GetContinuousStates": "fmi3GetContinuousStates",
    "fmi2GetDerivatives": "fmi3GetContinuousStateDerivatives",
    "fmi2GetNominalsOfContinuousStates": "fmi3GetNominalsOfContinuousStates",
    **{f"fmi2{s}": f"fmi3{s}" for s in ("OK", "Warning", "Discard", "Error", "Fatal")},
}


def _table(states: tuple, running: frozenset, writable: frozenset, own: dict, never: dict) -> dict:
    """Every FMI 3.0 function of an instance -> the states that allow it."""
    every = frozenset(states)
    initialized = frozenset({INITIALIZATION_MODE, *running, TERMINATED})
    return {
        "fmi3SetDebugLogging": every,
        "fmi3EnterInitializationMode": frozenset({INSTANTIATED}),
        "fmi3ExitInitializationMode": frozenset({INITIALIZATION_MODE}),
        "fmi3EnterEventMode": frozenset({CONTINUOUS_TIME_MODE}) & every,
        "fmi3UpdateDiscreteStates": frozenset({EVENT_MODE}) & every,
        "fmi3EvaluateDiscreteStates": frozenset({EVENT_MODE}) & every,
        "fmi3Terminate": running,
        "fmi3Reset": every,
        "fmi3FreeInstance": every,
        # fmi3Get{VariableType}: in every state (start values in instantiated)
        **{f"fmi3Get{t}": every for t in TYPES},
        # fmi3Set{VariableType}: which variables, per state, is the slave's business
        # (variability); in continuousTimeMode continuous Float64 inputs only
        "fmi3SetFloat64": writable,
        **{f"fmi3Set{t}": writable - {CONTINUOUS_TIME_MODE} for t in TYPES if t != "Float64"},
        **{
            call: every
            for call in (
                "fmi3GetFMUState",
                "fmi3SetFMUState",
                "fmi3FreeFMUState",
                "fmi3SerializedFMUStateSize",
                "fmi3SerializeFMUState",
                "fmi3DeserializeFMUState",
            )
        },
        "fmi3GetDirectionalDerivative": initialized,
        "fmi3GetAdjointDerivative": initialized,
        "fmi3GetNumberOfVariableDependencies": initialized,
        "fmi3GetVariableDependencies": initialized,
        **own,
        **{call: NEVER for call in never},
    }


CS_RUNNING3 = frozenset({STEP_MODE})
CS_WRITABLE3 = frozenset({INSTANTIATED, INITIALIZATION_MODE, STEP_MODE})
ALLOWED3 = _table(
    CS_STATES3,
    CS_RUNNING3,
    CS_WRITABLE3,
    {
        "fmi3GetOutputDerivatives": frozenset({STEP_MODE, TERMINATED}),
        "fmi3DoStep": CS_RUNNING3,
        **{call: NEVER for call in ME_CALLS3},
    },
    CS_NEVER_WHY,
)

ME_RUNNING3 = frozenset({EVENT_MODE, CONTINUOUS_TIME_MODE})
ME_WRITABLE3 = frozenset({INSTANTIATED, INITIALIZATION_MODE, EVENT_MODE, CONTINUOUS_TIME_MODE})
_EVALUATED = frozenset({INITIALIZATION_MODE, EVENT_MODE, CONTINUOUS_TIME_MODE, TERMINATED})
ME_ALLOWED3 = _table(
    ME_STATES3,
    ME_RUNNING3,
    ME_WRITABLE3,
    {
        "fmi3EnterContinuousTimeMode": frozenset({EVENT_MODE}),
        "fmi3CompletedIntegratorStep": frozenset({CONTINUOUS_TIME_MODE}),
        "fmi3SetTime": frozenset({CONTINUOUS_TIME_MODE}),
        "fmi3SetContinuousStates": frozenset({CONTINUOUS_TIME_MODE}),
        "fmi3GetContinuousStateDerivatives": _EVALUATED,
        "fmi3GetEventIndicators": _EVALUATED,
        "fmi3GetContinuousStates": _EVALUATED,
        "fmi3GetNominalsOfContinuousStates": _EVALUATED,
        "fmi3GetNumberOfEventIndicators": frozenset(ME_STATES3),
        "fmi3GetNumberOfContinuousStates": frozenset(ME_STATES3),
        **{call: NEVER for call in CS_CALLS3},
    },
    NEVER_WHY,
)

_NEXT3 = {
    INSTANTIATED: "call fmi3EnterInitializationMode first",
    INITIALIZATION_MODE: "call fmi3ExitInitializationMode first",
    TERMINATED: "after fmi3Terminate, or a failed call, only the getters, fmi3Reset and "
    "fmi3FreeInstance remain",
}
CHOOSER = "fmi3InstantiateCoSimulation or fmi3InstantiateModelExchange chooses the interface"
CO_SIMULATION_MACHINE3 = Machine(
    CO_SIMULATION,
    CS_STATES3,
    ALLOWED3,
    frozenset(CS_STATES3),
    CS_WRITABLE3,
    CS_CALLS3,
    {**_NEXT3, STEP_MODE: "the FMU is initialized and stepping"},
    version="3.0",
    other=ME_CALLS3,
    names=NAMES,
    never=CS_NEVER_WHY,
    chooser=CHOOSER,
    failed=TERMINATED,
    discarded=None,
)
MODEL_EXCHANGE_MACHINE3 = Machine(
    MODEL_EXCHANGE,
    ME_STATES3,
    ME_ALLOWED3,
    frozenset(ME_STATES3),
    ME_WRITABLE3,
    ME_CALLS3,
    {
        **_NEXT3,
        EVENT_MODE: "call fmi3UpdateDiscreteStates until it needs no update of the "
        "discrete states, then fmi3EnterContinuousTimeMode",
        CONTINUOUS_TIME_MODE: "the FMU is initialized and integrating; fmi3EnterEventMode at an "
        "event",
    },
    version="3.0",
    other=CS_CALLS3,
    names=NAMES,
    never=NEVER_WHY,
    chooser=CHOOSER,
    failed=TERMINATED,
    discarded=None,
)
MACHINES3 = {CO_SIMULATION: CO_SIMULATION_MACHINE3, MODEL_EXCHANGE: MODEL_EXCHANGE_MACHINE3}
