"""The model-side interface of a slave: the contract between a model and the FMI calls.

Co-Simulation (``base.ModelSlave.do_step`` and each slave's ``advance``) and Model Exchange
(``model_exchange.ModelExchangeMixin``) reach the model through the same methods, under the
FMI 2.0 and the FMI 3.0 runtime alike; docs/fmus.md ("The model-side interface") is the
contract:

* **Declarations.** ``continuous_state(name, nominal, description)`` in ``__init__``, after
  the ports (so their value references never move), in the order of the state vector x. The
  state is the FMI variable ``name`` (an output of that name, else a local of its own) and
  its derivative the local ``der(name)``, unit the state's per second; both are computed,
  never set. ``indicators``: the event indicators, (name, expression) in order.
  ``state_dependencies``:
  output -> the states it depends on; ``derivative_dependencies()``: state -> the states and
  inputs its derivative depends on; ``indicator_dependencies()``: indicator -> the same
  (ModelStructure).
* **What a slave implements**, all for the current inputs and parameters:
  ``state_vector()`` x as a list of floats; ``set_state_vector(x)`` (length and finiteness
  already checked); ``derivatives(modes)`` dx/dt at x; ``event_indicators(modes)``;
  ``choose_modes()`` the discrete modes at the current point; ``ended()`` why the model
  ends the simulation at an event (or None); ``compute_outputs()`` (base) with the held
  modes ``self.modes``.
* **Modes.** Each clip of a model (an actuator's position and rate limits, the autopilot's
  command limits and anti-windup switch) is a mode: ``modes=None`` takes every clip as it is
  at each evaluation (what Co-Simulation's fixed-step RK4 integrates, bit for bit as before
  Model Exchange existed); Model Exchange holds the modes chosen at the last event
  (``self.modes``), so the right-hand side is smooth between events, and the event
  indicators' zero crossings are where a held mode would switch.
* **Failures.** ``InputError`` (fmi2Error) or ``Discarded`` (fmi2Discard: a state outside
  what the model accepts, so a solver may retry with a smaller step), each with one message.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pythonfmu import Fmi2Causality, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial

from .computed_variables import StateVariable
from .model_description import unit_of

if TYPE_CHECKING:
    from .members import SlaveMembers
else:
    SlaveMembers = object


class Discarded(ValueError):
    """The model cannot evaluate at this state (an airframe leaving its altitude limits or
    below 1 m/s): fmi2Discard with one message; nothing changes."""

    fmi_status = "discard"


class ContinuousModel(SlaveMembers):
    """The interface above, for ``ModelSlave``; the slaves implement the model methods."""

    indicators: tuple = ()  # (name, expression) of each event indicator, in order
    state_dependencies: dict[str, tuple] = {}  # output -> the states it depends on

    @property
    def indicator_names(self) -> tuple:
        return tuple(name for name, _ in self.indicators)

    def _init_continuous(self) -> None:
        self.states: list[StateVariable] = []
        self.modes = None  # None: every clip as it is (Co-Simulation)
        self._continuous: set = set()  # the variables computed by _refresh_continuous
        self._continuous_dirty = True

    # ------------------------------------------------------------ declarations
    def continuous_state(self, name: str, nominal: float, description: str) -> None:
        """Declare the next state of x (see the module's docstring)."""
        state = StateVariable(name, unit_of(name), float(nominal), description)
        self.states.append(state)
        if name not in self.units:  # not an output: a local of its own
            self._computed_local(name, state.unit, f"Continuous state: {description}")
        self._computed_local(state.derivative, state.derivative_unit, f"Derivative of {name}")

    def _computed_local(self, name: str, unit: str, description: str) -> None:
        self.units[name] = unit
        self._continuous.add(name)
        self._computed.add(name)
        self._outputs[name] = 0.0
        self.register_variable(
            Real(
                name,
                causality=Fmi2Causality.local,
                description=description,
                variability=Fmi2Variability.continuous,
                initial=Fmi2Initial.calculated,
                getter=lambda _n=name: self._continuous_value(_n),
            ),
            nested=False,
        )

    def derivative_dependencies(self) -> dict[str, tuple]:
        """State -> the states and inputs its derivative depends on (default: all of them)."""
        return {s.name: self._states_and_inputs() for s in self.states}

    def indicator_dependencies(self) -> dict[str, tuple]:
        """Event indicator -> the states and inputs it depends on (default: all of them;
        FMI 3.0's ModelStructure/EventIndicator)."""
        return {name: self._states_and_inputs() for name in self.indicator_names}

    def _states_and_inputs(self) -> tuple:
        inputs = tuple(v.name for v in self.vars.values() if v.causality == Fmi2Causality.input)
        return tuple(s.name for s in self.states) + inputs

    # ------------------------------------------------------------ reading them
    def _refresh_continuous(self) -> None:
        """The state and derivative variables, for a getReal (with the held modes in Model
        Exchange, every clip as it is otherwise)."""
        x = self.state_vector()
        dx = self.derivatives(self.modes)
        for state, value, rate in zip(self.states, x, dx):
            self._outputs[state.derivative] = rate
            if state.name in self._continuous:
                self._outputs[state.name] = value
        self._continuous_dirty = False

    def _continuous_value(self, name: str) -> float:
        if self._dirty:
            self._refresh()
        if self._continuous_dirty:
            self._refresh_continuous()
        return self._outputs[name]

    # ------------------------------------------------------------ to implement
    def state_vector(self) -> list:
        raise NotImplementedError

    def set_state_vector(self, x: list) -> None:
        raise NotImplementedError

    def derivatives(self, modes) -> list:
        raise NotImplementedError

    def nominals(self) -> list:
        return [s.nominal for s in self.states]

    def event_indicators(self, modes) -> list:
        return []

    def choose_modes(self):
        return ()

    def ended(self) -> str | None:
        return None
