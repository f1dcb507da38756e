"""Airframe FMU: ANCE 6-DOF rigid body (Eqs 14-23) with surface actuators inside.

Inputs  thrust_N, elevator_cmd_rad, aileron_cmd_rad, rudder_cmd_rad
Outputs air data, body rates, attitude, flight-path angle, altitude, position,
        load factors and the actual surface positions.
The 12 rigid-body states and 3 actuator states are integrated together with
RK4, inputs held over the communication step, internal step no longer than
``integration_step_s``. The start state is a wings-level condition given by
the *_start parameters (``cruisefmu`` writes a trim there).

Altitude: the atmosphere (components.atmosphere) covers -2 km .. 84.852 km; the
parameters ``altitude_min_m``/``altitude_max_m`` narrow the range the airframe may fly
in (leaving it is an error, fmi2Discard). ``ground_altitude_m`` (default 0 m) is the
ground: when the altitude descends through it (by more than ``GROUND_TOLERANCE_M``,
so a level trim at ground level does not touch it by round-off) the step stops at the
crossing, located within the RK4 substep by bisection on the substep length; the state
is frozen there, one message ``ground contact at t=<time> s ...`` is logged (category
logStatusDiscard), ``terminated`` is set (fmi2GetBooleanStatus(fmi2Terminated)) and
the step returns fmi2Discard (state stepFailed: the host terminates, resets or restores an
earlier FMU state). Parameter ranges and relations: docs/fmus.md.

Model Exchange: the same 15 states (``STATES``, the rigid body's ``af.STATE_NAMES`` and the
three surfaces) with the actuators' clips held as modes between events; four event
indicators per actuator and one for the ground (``indicators``): crossing
``ground_altitude_m - GROUND_TOLERANCE_M`` downwards is an event at which the model ends the
simulation (terminateSimulation, the same message); leaving the altitude limits or falling
below 1 m/s makes fmi2GetDerivatives return fmi2Discard.
"""

from __future__ import annotations

import math

from .. import actuators
from .. import airframe as af
from ..atmosphere import ALTITUDE_MAX_M, ALTITUDE_MIN_M
from ..integrator import advance, rk4_step_list
from ..ports import (
    AIRFRAME_INPUTS,
    AIRFRAME_OUTPUTS,
    AIRFRAME_TERMINALS,
    CRUISE_AIRSPEED_MPS,
    SURFACES,
)
from .base import Discarded, InputError, ModelSlave, Terminated
from .fmu_state import are_actuator_modes, is_number
from .interpolation import InputInterpolationMixin

DEFAULT_ACTUATORS = {
    "elevator": actuators.ELEVATOR,
    "aileron": actuators.AILERON,
    "rudder": actuators.RUDDER,
}
GROUND_TOLERANCE_M = 1e-6  # a descent this far below the ground is contact, not round-off
HALF_PI = 0.5 * math.pi
# parameter ranges (docs/fmus.md): physical (positive) and finite, wide enough for studies
MASS_RANGE_KG = (1.0, 10000.0)
STEP_RANGE_S = (1e-6, 1.0)
TIME_CONSTANT_RANGE_S = (1e-3, 10.0)
RATE_LIMIT_RANGE_RADPS = (0.0, 100.0)
POSITION_NOMINAL_M = 1000.0  # the nominal of the positions (the others: below)
# the continuous states (Model Exchange), in the order of x: (name, nominal, description)
STATES = tuple(
    zip(
        af.STATE_NAMES + tuple(f"{s}_rad" for s in SURFACES),
        (CRUISE_AIRSPEED_MPS,) * 3 + (1.0,) * 6 + (POSITION_NOMINAL_M,) * 3 + (1.0,) * 3,
        (
            "Body x velocity",
            "Body y velocity",
            "Body z velocity",
            "Roll rate",
            "Pitch rate",
            "Yaw rate",
            "Bank angle",
            "Pitch angle",
            "Heading",
            "North position",
            "East position",
            "Down position (minus the altitude)",
            "Elevator position",
            "Aileron position",
            "Rudder position",
        ),
    )
)
VELOCITY = ("u_mps", "v_mps", "w_mps")
FORCES = VELOCITY + (
    "p_radps",
    "q_radps",
    "r_radps",
    "down_m",
    "elevator_rad",
    "aileron_rad",
    "rudder_rad",
)  # what the aerodynamic forces and moments depend on


class Airframe(InputInterpolationMixin, ModelSlave):
    description = "ANCE UAV 6-DOF rigid-body airframe with first-order surface actuators"
    feedthrough = {"load_factor_x": ("thrust_N",), "load_factor_z": ("thrust_N",)}
    derived_outputs = ("load_factor_x", "load_factor_y", "load_factor_z")  # need the forces
    indicators = tuple(
        m
        for s in SURFACES
        for m in actuators.indicator_meanings(
            s,
            f"{s}_cmd_rad",
            f"{s}_rad",
            f"{s}_min_rad",
            f"{s}_max_rad",
            f"{s}_time_constant_s",
            f"{s}_rate_limit_radps",
        )
    ) + (
        (
            "ground_contact",
            f"altitude_m - (ground_altitude_m - "
            f"{GROUND_TOLERANCE_M:g} m): ends the simulation "
            "downwards",
        ),
    )
    terminals = AIRFRAME_TERMINALS
    interpolated_inputs = tuple(name for name, _ in AIRFRAME_INPUTS)  # canInterpolateInputs
    state_dependencies = {
        "airspeed_mps": VELOCITY,
        "alpha_rad": ("u_mps", "w_mps"),
        "beta_rad": VELOCITY,
        **{
            f"{n}": (n,)
            for n in (
                "p_radps",
                "q_radps",
                "r_radps",
                "phi_rad",
                "theta_rad",
                "psi_rad",
                "north_m",
                "east_m",
                "elevator_rad",
                "aileron_rad",
                "rudder_rad",
            )
        },
        "flight_path_rad": VELOCITY + ("phi_rad", "theta_rad"),
        "altitude_m": ("down_m",),
        **{f"load_factor_{k}": FORCES + ("phi_rad", "theta_rad") for k in "xyz"},
    }

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, doc in AIRFRAME_INPUTS:
            self.input(name, 0.0, doc)
        starts = [
            ("airspeed_start_mps", 54.0, "Initial true airspeed", 1.0, 300.0),
            ("alpha_start_rad", 0.0, "Initial angle of attack", -HALF_PI, HALF_PI),
            ("beta_start_rad", 0.0, "Initial sideslip angle", -HALF_PI, HALF_PI),
            ("theta_start_rad", 0.0, "Initial pitch angle", -HALF_PI, HALF_PI),
            ("phi_start_rad", 0.0, "Initial bank angle", -math.pi, math.pi),
            ("psi_start_rad", 0.0, "Initial heading", -2.0 * math.pi, 2.0 * math.pi),
            ("altitude_start_m", 2438.0, "Initial altitude", ALTITUDE_MIN_M, ALTITUDE_MAX_M),
        ]
        starts += [
            (f"{s}_start_rad", 0.0, f"Initial {s} position", -HALF_PI, HALF_PI) for s in SURFACES
        ]
        for name, value, doc, low, high in starts:
            self.parameter(name, value, doc, low, high)
        p = af.AirframeParams()
        self.parameter("mass_kg", p.mass_kg, "Mass (Table 1)", *MASS_RANGE_KG)
        self.parameter("integration_step_s", 0.01, "Largest internal RK4 step", *STEP_RANGE_S)
        self.parameter(
            "ground_altitude_m",
            0.0,
            "Ground level: descending through it ends the "
            "simulation (ground contact, fmi2Terminated)",
            ALTITUDE_MIN_M,
            ALTITUDE_MAX_M,
        )
        self.parameter(
            "altitude_min_m",
            ALTITUDE_MIN_M,
            "Lowest altitude the airframe may fly at (the atmosphere model's lower end by default)",
            ALTITUDE_MIN_M,
            ALTITUDE_MAX_M,
        )
        self.parameter(
            "altitude_max_m",
            ALTITUDE_MAX_M,
            "Highest altitude the airframe may fly at "
            "(the atmosphere model's upper end by default)",
            ALTITUDE_MIN_M,
            ALTITUDE_MAX_M,
        )
        self.ordered("altitude_min_m", "altitude_max_m")
        for s, act in DEFAULT_ACTUATORS.items():
            self.parameter(
                f"{s}_time_constant_s",
                act.time_constant_s,
                f"{s} actuator lag",
                *TIME_CONSTANT_RANGE_S,
            )
            self.parameter(
                f"{s}_min_rad", act.position_min, f"{s} lower position limit", -HALF_PI, HALF_PI
            )
            self.parameter(
                f"{s}_max_rad", act.position_max, f"{s} upper position limit", -HALF_PI, HALF_PI
            )
            self.parameter(
                f"{s}_rate_limit_radps",
                act.rate_limit_per_s,
                f"{s} rate limit (0: the surface does not move)",
                *RATE_LIMIT_RANGE_RADPS,
            )
            self.ordered(f"{s}_min_rad", f"{s}_max_rad")
        for name, doc in AIRFRAME_OUTPUTS:
            self.output(name, doc)
        for name, nominal, doc in STATES:
            self.continuous_state(name, nominal, doc)
        self._x = None
        self._model = None

    # ----------------------------------------------------------------- model
    def params(self) -> af.AirframeParams:
        return af.AirframeParams(mass_kg=self.mass_kg)

    def surface_actuators(self):
        return [
            actuators.ActuatorParams(
                getattr(self, f"{s}_time_constant_s"),
                getattr(self, f"{s}_min_rad"),
                getattr(self, f"{s}_max_rad"),
                getattr(self, f"{s}_rate_limit_radps"),
            )
            for s in SURFACES
        ]

    def initial_state(self) -> list:
        rb = af.state_from_flight(
            self.airspeed_start_mps,
            self.alpha_start_rad,
            self.theta_start_rad,
            self.altitude_start_m,
            self.beta_start_rad,
            self.phi_start_rad,
            self.psi_start_rad,
        )
        return rb + [getattr(self, f"{s}_start_rad") for s in SURFACES]

    def check_parameters(self, v) -> None:
        """The pairs of limits, then the altitudes and surface positions within them."""
        super().check_parameters(v)
        low, high, ground = v["altitude_min_m"], v["altitude_max_m"], v["ground_altitude_m"]
        if not low <= ground <= high:
            raise InputError(
                f"ground_altitude_m={ground!r} is outside altitude_min_m.."
                f"altitude_max_m ({low:g}..{high:g} m)"
            )
        start = v["altitude_start_m"]
        if start < ground:
            raise InputError(f"altitude_start_m={start!r} is below ground_altitude_m={ground!r}")
        if start > high:
            raise InputError(f"altitude_start_m={start!r} is above altitude_max_m={high!r}")
        for s in SURFACES:
            position, lo, hi = v[f"{s}_start_rad"], v[f"{s}_min_rad"], v[f"{s}_max_rad"]
            if not lo <= position <= hi:
                raise InputError(
                    f"{s}_start_rad={position!r} is outside {s}_min_rad..{s}_max_rad "
                    f"({lo!r}..{hi!r} rad)"
                )

    def state(self) -> list:
        if not self._running:
            return self.initial_state()
        if self._x is None:
            raise InputError("no state: the initialization failed")
        return self._x

    def compute_outputs(self):
        x = self.state()
        vt, alpha, beta = af.velocity_angles(x)  # no density: the dynamic pressure is not an output
        return {
            "airspeed_mps": vt,
            "alpha_rad": alpha,
            "beta_rad": beta,
            "p_radps": x[af.P],
            "q_radps": x[af.Q],
            "r_radps": x[af.R],
            "phi_rad": x[af.PHI],
            "theta_rad": x[af.THETA],
            "psi_rad": x[af.PSI],
            "flight_path_rad": af.flight_path_angle(x),
            "altitude_m": -x[af.DOWN],
            "north_m": x[af.NORTH],
            "east_m": x[af.EAST],
            "elevator_rad": x[12],
            "aileron_rad": x[13],
            "rudder_rad": x[14],
        }

    def compute_derived_outputs(self):
        x = self.state()
        params = self.params() if self._model is None else self._model[0]
        forces, _ = af.forces_and_moments(x, self.thrust_N, x[12], x[13], x[14], params)
        nx, ny, nz = af.load_factors(x, forces, self.thrust_N, params)
        return {"load_factor_x": nx, "load_factor_y": ny, "load_factor_z": nz}

    def start(self):
        self._x = self.initial_state()
        self._model = None

    def _parts(self) -> tuple:
        """(AirframeParams, the surface actuators), rebuilt when parameters changed."""
        if self.parameters_changed or self._model is None:
            self._model = (self.params(), self.surface_actuators())
            self.parameters_changed = False
        return self._model

    def _commands(self) -> tuple:
        return (self.elevator_cmd_rad, self.aileron_cmd_rad, self.rudder_cmd_rad)

    def _rhs(self, modes, start=None):
        """f(t, x) of the 15 states for the current inputs: the function both interfaces
        integrate (Co-Simulation with modes None); in a step from ``start`` with input
        derivatives, the inputs' polynomials at t."""
        params, acts = self._parts()
        thrust, commands = self.thrust_N, self._commands()
        inputs = self.inputs_over_step(start)
        if inputs is not None:  # thrust_N, then the commands (AIRFRAME_INPUTS)

            def varying(t, x):
                u = inputs(t)
                return af.derivatives_list(x, u[0], u[1:], params, acts, modes)

            return varying

        def f(t, x):
            return af.derivatives_list(x, thrust, commands, params, acts, modes)

        return f

    def advance(self, current_time, step_size):
        f = self._rhs(None, current_time)
        x = advance(f, current_time, self._x, step_size, self.integration_step_s)
        total = sum(x)
        if not total - total == 0.0 and not all(map(math.isfinite, x)):
            raise InputError("the state became non-finite")
        altitude = -x[af.DOWN]
        if altitude < self.ground_altitude_m - GROUND_TOLERANCE_M:
            self._ground_contact(f, current_time, step_size)
        if not self.altitude_min_m <= altitude <= self.altitude_max_m:
            raise InputError(
                f"altitude_m={altitude:.6g} left altitude_min_m..altitude_max_m "
                f"({self.altitude_min_m:g}..{self.altitude_max_m:g} m)"
            )
        if not math.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2) > 1.0:
            raise InputError("airspeed fell below 1 m/s")
        self._x = x

    def _ground_contact(self, f, current_time: float, step_size: float) -> None:
        """Redo the step substep by substep (the same RK4 substeps as ``advance``), find
        the substep in which the altitude falls below the contact level, bisect its length
        to the crossing, freeze the state there and raise Terminated."""
        level = self.ground_altitude_m - GROUND_TOLERANCE_M
        n = max(1, math.ceil(step_size / self.integration_step_s - 1e-9))
        h = step_size / n
        x = self._x
        assert x is not None  # the step started from it (advance)
        for i in range(n):
            t = current_time + i * h
            x_next = rk4_step_list(f, t, x, h)
            if -x_next[af.DOWN] < level:
                lo, hi = 0.0, h  # altitude >= level after lo, < level after hi
                for _ in range(60):
                    mid = 0.5 * (lo + hi)
                    if -rk4_step_list(f, t, x, mid)[af.DOWN] < level:
                        hi = mid
                    else:
                        lo = mid
                self._contact(rk4_step_list(f, t, x, lo) if lo > 0.0 else x, t + lo)
            x = x_next
        self._contact(x, current_time + step_size)  # pragma: no cover (the same substeps)

    def _contact(self, x: list, t_contact: float):
        self._x = x
        raise Terminated(self._contact_message(x, t_contact), t_contact)

    def _contact_message(self, x: list, t_contact: float) -> str:
        vt = af.velocity_angles(x)[0]
        sink = -math.sin(af.flight_path_angle(x)) * vt + 0.0  # no -0
        return (
            f"ground contact at t={t_contact:.6g} s (ground_altitude_m="
            f"{self.ground_altitude_m:g} m, sink rate {sink:.3g} m/s, airspeed {vt:.3g} m/s)"
        )

    def internal_state(self):
        return {"x": None if self._x is None else [float(v) for v in self._x]}

    def check_internal_state(self, internal, variables) -> None:
        x = internal.get("x", ()) if isinstance(internal, dict) and set(internal) == {"x"} else ()
        if not (
            x is None or (isinstance(x, list) and len(x) == len(STATES) and all(map(is_number, x)))
        ):
            raise self._bad_state(
                "internal", internal, f'expected {{"x": null or {len(STATES)} finite numbers}}'
            )

    def restore_internal_state(self, state):
        self._x = None if state["x"] is None else [float(v) for v in state["x"]]

    # ----------------------------------------------------------------- the model-side interface
    def state_vector(self) -> list:
        return self.state()

    def set_state_vector(self, x: list) -> None:
        self._x = x

    def derivatives(self, modes) -> list:
        """dx/dt; fmi2Discard outside the altitude limits and below 1 m/s."""
        x = self.state()
        altitude = -x[af.DOWN]
        if not self.altitude_min_m <= altitude <= self.altitude_max_m:
            raise Discarded(
                f"altitude_m={altitude:.6g} is outside altitude_min_m..altitude_max_m "
                f"({self.altitude_min_m:g}..{self.altitude_max_m:g} m)"
            )
        if not math.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2) > 1.0:
            raise Discarded("airspeed is below 1 m/s")
        return self._rhs(modes)(self._time, x)

    def choose_modes(self):
        x = self.state()
        return tuple(actuators.modes(self._parts()[1], x[12:15], self._commands()))

    def event_indicators(self, modes) -> list:
        x = self.state()
        return actuators.indicators(self._parts()[1], x[12:15], self._commands(), modes) + [
            -x[af.DOWN] - (self.ground_altitude_m - GROUND_TOLERANCE_M)
        ]

    def ended(self):
        x = self.state()
        if -x[af.DOWN] < self.ground_altitude_m:
            return self._contact_message(x, self._time)
        return None

    def check_modes(self, modes) -> None:
        if not are_actuator_modes(modes, len(SURFACES)):
            raise self._bad_state(
                "modes",
                modes,
                f"expected {len(SURFACES)} pairs of -1, 0 "
                "or 1 (position and rate limit of each surface)",
            )

    def derivative_dependencies(self) -> dict:
        """The structure of Eqs 14-17 and the actuators (ModelStructure/Derivatives)."""
        angles = ("phi_rad", "theta_rad")
        rates = ("p_radps", "q_radps", "r_radps")
        navigation = VELOCITY + angles
        deps = {
            "u_mps": FORCES + ("theta_rad", "thrust_N"),
            "v_mps": FORCES + angles,
            "w_mps": FORCES + angles + ("thrust_N",),
            "p_radps": FORCES,
            "q_radps": FORCES + ("thrust_N",),
            "r_radps": FORCES,
            "phi_rad": rates + angles,
            "theta_rad": ("q_radps", "r_radps", "phi_rad"),
            "psi_rad": ("q_radps", "r_radps") + angles,
            "north_m": navigation + ("psi_rad",),
            "east_m": navigation + ("psi_rad",),
            "down_m": navigation,
        }
        deps.update({f"{s}_rad": (f"{s}_rad", f"{s}_cmd_rad") for s in SURFACES})
        return deps

    def indicator_dependencies(self) -> dict:
        """Each surface's four on its command and position; the ground contact on down_m."""
        deps = {}
        for s in SURFACES:
            deps.update(actuators.indicator_dependencies(s, f"{s}_cmd_rad", f"{s}_rad"))
        deps["ground_contact"] = ("down_m",)
        return deps
