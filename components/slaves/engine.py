"""Engine FMUs: the common port contract of both engine models.

Inputs  throttle_norm (command, 0..1), airspeed_mps (true), altitude_m
Outputs thrust_N, power_available_W, propeller_efficiency_norm,
        throttle_position_norm (after the throttle actuator)
A first-order throttle actuator (components.actuators) sits between the
command and the engine; commands outside 0..1 saturate there, as a real
throttle servo does. NaN and infinite values are refused by fmi2SetReal; a negative
airspeed or an altitude outside -2..11 km makes fmi2GetReal of the outputs an error and
fmi2DoStep return fmi2Discard, each with a message naming the input.

Model Exchange: one continuous state, the throttle position (the output
``throttle_position_norm``), with the actuator's clips (the command's 0..1 and the rate
limit) held as modes between events; its four event indicators are the actuator's. The
engine model sees the position clamped to 0..1 (a solver may overshoot it by round-off).
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import TYPE_CHECKING, Any, Callable

from .. import actuators
from ..atmosphere import AtmosphereRangeError
from ..engines import EngineInputError, check_engine_altitude
from ..integrator import advance
from ..ports import ENGINE_INPUTS, ENGINE_OUTPUTS, ENGINE_TERMINALS
from .base import InputError, ModelSlave
from .fmu_state import are_actuator_modes, is_number
from .interpolation import InputInterpolationMixin

if TYPE_CHECKING:
    from ..engines import ComplexEngine, SimpleEngine

INPUT_STARTS = {"throttle_norm": 0.5, "airspeed_mps": 54.0, "altitude_m": 2438.0}
# parameter ranges of the throttle actuator (docs/fmus.md)
TIME_CONSTANT_RANGE_S = (1e-3, 10.0)
RATE_LIMIT_RANGE_PER_S = (0.0, 100.0)
STEP_RANGE_S = (1e-6, 1.0)


class EngineSlave(InputInterpolationMixin, ModelSlave):
    """Subclasses set ``engine_class``, ``params_class``, ``param_docs`` and ``param_ranges``
    (name -> (min, max), None for unbounded) of the model parameters they expose, and
    ``ordered_params``, pairs (low, high) that must keep low < high."""

    engine_class: Callable[[Any], SimpleEngine | ComplexEngine]  # set by each subclass
    params_class: type[Any]  # the engine's parameters (a dataclass), set by each subclass
    param_docs: dict = {}
    param_ranges: dict = {}
    ordered_params: tuple = ()
    feedthrough = {
        name: ("airspeed_mps", "altitude_m")
        for name in ("thrust_N", "power_available_W", "propeller_efficiency_norm")
    }
    indicators = actuators.indicator_meanings(
        "throttle",
        "throttle_norm",
        "throttle_position_norm",
        "0",
        "1",
        "throttle_time_constant_s",
        "throttle_rate_limit_per_s",
    )
    terminals = ENGINE_TERMINALS
    interpolated_inputs = tuple(name for name, _ in ENGINE_INPUTS)  # canInterpolateInputs
    state_dependencies = {
        "thrust_N": ("throttle_position_norm",),
        "power_available_W": ("throttle_position_norm",),
        "throttle_position_norm": ("throttle_position_norm",),
    }

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, doc in ENGINE_INPUTS:
            self.input(name, INPUT_STARTS[name], doc)
        defaults = self.params_class()
        for f in fields(self.params_class):
            if f.name in self.param_docs:
                self.parameter(
                    f.name,
                    getattr(defaults, f.name),
                    self.param_docs[f.name],
                    *self.param_ranges[f.name],
                )
        for low, high in self.ordered_params:
            self.ordered(low, high)
        act = actuators.THROTTLE
        self.parameter("throttle_start_norm", 0.5, "Initial throttle actuator position", 0.0, 1.0)
        self.parameter(
            "throttle_time_constant_s",
            act.time_constant_s,
            "Throttle actuator lag",
            *TIME_CONSTANT_RANGE_S,
        )
        self.parameter(
            "throttle_rate_limit_per_s",
            act.rate_limit_per_s,
            "Throttle actuator rate limit (0: the throttle does not move)",
            *RATE_LIMIT_RANGE_PER_S,
        )
        self.parameter(
            "integration_step_s", 0.01, "Largest internal RK4 step of the actuator", *STEP_RANGE_S
        )
        for name, doc in ENGINE_OUTPUTS:
            self.output(name, doc)
        self.continuous_state("throttle_position_norm", 1.0, "Throttle actuator position")
        self._engine = None
        self._engine_key = None
        self._throttle = 0.5

    def engine(self):
        """The engine model for the current parameter values (rebuilt when they change)."""
        if self.parameters_changed or self._engine is None:
            values = {name: getattr(self, name) for name in self.param_docs}
            key = tuple(sorted(values.items()))
            if key != self._engine_key:
                self._engine = self.engine_class(self.params_class(**values))
                self._engine_key = key
            self._actuator = actuators.ActuatorParams(
                self.throttle_time_constant_s, 0.0, 1.0, self.throttle_rate_limit_per_s
            )
            self.parameters_changed = False
        return self._engine

    def actuator(self) -> actuators.ActuatorParams:
        self.engine()
        return self._actuator

    def throttle_position(self) -> float:
        return self._throttle if self._running else min(max(self.throttle_start_norm, 0.0), 1.0)

    def _check(self) -> None:
        """Validate the inputs (once per setReal: they cannot change in between)."""
        if not self.inputs_changed:
            return
        if self.airspeed_mps < 0.0:
            raise InputError(f"airspeed_mps={self.airspeed_mps!r} must be >= 0")
        try:
            check_engine_altitude(self.altitude_m)
        except AtmosphereRangeError as exc:
            raise InputError(str(exc)) from None
        self.inputs_changed = False

    def compute_outputs(self):
        self._check()
        position = self.throttle_position()
        clamped = 0.0 if position < 0.0 else 1.0 if position > 1.0 else position
        try:
            out = self.engine().evaluate(clamped, self.airspeed_mps, self.altitude_m)
        except EngineInputError as exc:
            raise InputError(str(exc)) from None
        return {
            "thrust_N": out.thrust_N,
            "power_available_W": out.power_available_W,
            "propeller_efficiency_norm": out.propeller_efficiency,
            "throttle_position_norm": position,
        }

    def start(self):
        self._throttle = min(max(self.throttle_start_norm, 0.0), 1.0)
        self.engine()

    def _rhs(self, start=None):
        """f(t, x) of the throttle position with the clips as they are (Co-Simulation); in
        a step from ``start`` with input derivatives, the command's polynomial at t."""
        act, command = self.actuator(), self.throttle_norm
        inputs = self.inputs_over_step(start)
        if inputs is not None:
            return lambda t, x: act.derivative(x, inputs(t)[0])
        return lambda t, x: act.derivative(x, command)

    def advance(self, current_time, step_size):
        self._check()
        x = float(
            advance(
                self._rhs(current_time),
                current_time,
                self._throttle,
                step_size,
                self.integration_step_s,
            )
        )
        self._throttle = 0.0 if x < 0.0 else 1.0 if x > 1.0 else x

    def internal_state(self):
        return {"throttle": self._throttle}

    def check_internal_state(self, internal, variables) -> None:
        value = (
            internal.get("throttle")
            if isinstance(internal, dict) and set(internal) == {"throttle"}
            else None
        )
        # Co-Simulation clamps the position to 0..1; a Model Exchange host may set any value
        low, high = (0.0, 1.0) if self.interface == "coSimulation" else (-math.inf, math.inf)
        if not (is_number(value) and low <= value <= high):
            raise self._bad_state(
                "internal",
                internal,
                '{"throttle": a finite number' + (" in 0..1}" if low == 0.0 else "}"),
            )

    def restore_internal_state(self, state):
        self._throttle = state["throttle"]

    # ----------------------------------------------------------------- the model-side interface
    def state_vector(self) -> list:
        return [self.throttle_position()]

    def set_state_vector(self, x: list) -> None:
        self._throttle = x[0]

    def derivatives(self, modes) -> list:
        if modes is None:
            return [self._rhs()(self._time, self.throttle_position())]
        return actuators.rates(
            (self.actuator(),), (self.throttle_position(),), (self.throttle_norm,), modes
        )

    def choose_modes(self):
        return tuple(
            actuators.modes((self.actuator(),), (self.throttle_position(),), (self.throttle_norm,))
        )

    def event_indicators(self, modes) -> list:
        return actuators.indicators(
            (self.actuator(),), (self.throttle_position(),), (self.throttle_norm,), modes
        )

    def check_modes(self, modes) -> None:
        if not are_actuator_modes(modes, 1):
            raise self._bad_state(
                "modes",
                modes,
                "expected one pair of -1, 0 or 1 (the throttle's position and rate limit)",
            )

    def derivative_dependencies(self) -> dict:
        return {"throttle_position_norm": ("throttle_position_norm", "throttle_norm")}

    def indicator_dependencies(self) -> dict:
        """The position limits watch the command, the rate limits the command and the position."""
        return actuators.indicator_dependencies(
            "throttle", "throttle_norm", "throttle_position_norm"
        )
