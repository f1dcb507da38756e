"""The FMI 2.0 Model Exchange calls of a slave (``ModelSlave``), on the model-side interface
(``continuous.ContinuousModel``) and the Model Exchange state machine (``fmi_states``).

The runtime calls one method per FMI function (cruisefmu/native/fmi2_me.c):

    fmi2SetTime                       set_time(t)
    fmi2SetContinuousStates           set_continuous_states(x)
    fmi2GetContinuousStates           get_continuous_states(nx) -> list
    fmi2GetDerivatives                get_derivatives(nx) -> list
    fmi2GetNominalsOfContinuousStates get_nominals_of_continuous_states(nx) -> list
    fmi2GetEventIndicators            get_event_indicators(ni) -> list
    fmi2EnterEventMode                enter_event_mode()
    fmi2NewDiscreteStates             new_discrete_states() -> (newDiscreteStatesNeeded,
                                      terminateSimulation, nominalsOfContinuousStatesChanged,
                                      valuesOfContinuousStatesChanged, nextEventTimeDefined,
                                      nextEventTime)
    fmi2EnterContinuousTimeMode       enter_continuous_time_mode()
    fmi2CompletedIntegratorStep       completed_integrator_step(noSetFMUStatePriorToCurrentPoint)
                                      -> (enterEventMode, terminateSimulation)

fmi3UpdateDiscreteStates calls new_discrete_states (the same six values), the other FMI 3.0
functions the methods of their FMI 2.0 counterparts (fmi3GetContinuousStateDerivatives
get_derivatives), and get_number_of_continuous_states, get_number_of_event_indicators and
evaluate_discrete_states answer FMI 3.0's own. Every method checks the state first;
a refused call raises StateError or CallError and changes nothing. The modes are chosen at
the end of the initialization and at each fmi2NewDiscreteStates and held in between; the
model has no time events (nextEventTimeDefined is false), never changes its states at an
event, and ends the simulation only at an event (``ended``: the airframe's ground contact).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pythonfmu.enums import Fmi2Status

from .fmi_states import CONTINUOUS_TIME_MODE, EVENT_MODE, CallError

if TYPE_CHECKING:
    from .members import SlaveMembers
else:
    SlaveMembers = object


class ModelExchangeMixin(SlaveMembers):
    """The calls above, for ``ModelSlave``."""

    def _init_model_exchange(self) -> None:
        self._reported_nominals = None  # the nominals a host last learned of

    def _count(self, n, what: str, expected: int) -> None:
        if not (isinstance(n, int) and n == expected):
            raise CallError(
                f"{what}={n!r}, but {self.modelName} has {expected} "
                f"{'continuous states' if what == 'nx' else 'event indicators'}"
            )

    def set_time(self, time: float) -> None:
        self._allow("fmi2SetTime")
        if not math.isfinite(time):
            raise CallError(f"time={time!r} s: expected a finite time")
        self._time = float(time)

    def set_continuous_states(self, x) -> None:
        self._allow("fmi2SetContinuousStates")
        self._count(len(x), "nx", len(self.states))
        values = [float(v) for v in x]
        for state, value in zip(self.states, values):
            if not math.isfinite(value):
                raise CallError(
                    self._say(
                        f"{state.name}={value!r} (fmi2SetContinuousStates) is not a finite number"
                    )
                )
        self.set_state_vector(values)
        self._dirty = True

    def get_continuous_states(self, nx: int) -> list:
        self._allow("fmi2GetContinuousStates")
        self._count(nx, "nx", len(self.states))
        return [float(v) for v in self.state_vector()]

    def get_derivatives(self, nx: int) -> list:
        self._allow("fmi2GetDerivatives")
        self._count(nx, "nx", len(self.states))
        return self.derivatives(self.modes if self.modes is not None else self.choose_modes())

    def get_nominals_of_continuous_states(self, nx: int) -> list:
        self._allow("fmi2GetNominalsOfContinuousStates")
        self._count(nx, "nx", len(self.states))
        nominals = self.nominals()
        self._reported_nominals = nominals
        return nominals

    def get_event_indicators(self, ni: int) -> list:
        self._allow("fmi2GetEventIndicators")
        self._count(ni, "ni", len(self.indicator_names))
        return self.event_indicators(self.modes if self.modes is not None else self.choose_modes())

    def enter_event_mode(self) -> None:
        self._allow("fmi2EnterEventMode")
        self._enter(EVENT_MODE)

    def new_discrete_states(self) -> tuple:
        """Choose the modes at the current point; end the simulation if the model says so."""
        self._allow("fmi2NewDiscreteStates")
        self.modes = self.choose_modes()
        self._dirty = True
        if not self.terminated:
            reason = self.ended()
            if reason is not None:
                self.terminated, self._terminated_message = True, self._clean(reason)
                self.log(self._terminated_message, Fmi2Status.ok, "logEvents")
        nominals = self.nominals()
        changed = self._reported_nominals is not None and nominals != self._reported_nominals
        self._reported_nominals = nominals
        return (False, self.terminated, changed, False, False, 0.0)

    def enter_continuous_time_mode(self) -> None:
        self._allow("fmi2EnterContinuousTimeMode")
        if self.terminated:
            raise CallError(
                self._say(
                    f"the model ended the simulation ({self._terminated_message}); fmi2Terminate, "
                    "fmi2SetFMUstate to an earlier state or fmi2Reset"
                )
            )
        self._enter(CONTINUOUS_TIME_MODE)

    def completed_integrator_step(self, no_set_fmu_state_prior: bool = True) -> tuple:
        self._allow("fmi2CompletedIntegratorStep")
        return (False, self.terminated)

    # ------------------------------------------------------------ FMI 3.0 only
    def get_number_of_continuous_states(self) -> tuple:
        """fmi3GetNumberOfContinuousStates: (nContinuousStates,)."""
        self.check_call("fmi3GetNumberOfContinuousStates")
        return (len(self.states),)

    def get_number_of_event_indicators(self) -> tuple:
        """fmi3GetNumberOfEventIndicators: (nEventIndicators,)."""
        self.check_call("fmi3GetNumberOfEventIndicators")
        return (len(self.indicator_names),)

    def evaluate_discrete_states(self) -> None:
        """fmi3EvaluateDiscreteStates: nothing to evaluate (providesEvaluateDiscreteStates is
        false, so the standard has the call ignored)."""
        self.check_call("fmi3EvaluateDiscreteStates")
