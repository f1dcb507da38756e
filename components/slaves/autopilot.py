"""Autopilot FMU: the cruise law of components.autopilot with all gains as parameters.

Inputs  measured outputs of the airframe and the references airspeed_ref_mps,
        flight_path_ref_rad. Outputs the four actuator commands (direct
        feedthrough: commands follow the current inputs; ``feedthrough`` says which).
All parameters are tunable: set between steps, they act from that communication point on.

Model Exchange: the compensators' states (``STATES``: two of Tf_gamma, one of Tf_V, in
the controllable canonical form of ``components.autopilot.realize``; a compensator realized
with fewer states leaves its last ones unused, their derivatives 0) are continuous states,
integrated by the host where Co-Simulation advances them exactly over each step with the
error held (zero-order hold). The command limits and the anti-windup switch are modes held
between events, with six event indicators (``components.autopilot.INDICATORS``). Tunable
parameters are set in event mode (FMI 2.0).
"""

from __future__ import annotations

import math
from dataclasses import fields

from ..autopilot import (
    INDICATORS,
    AutopilotParams,
    Compensator,
    advance_compensators,
    commands,
    compensator_derivatives,
    limit_indicators,
    limit_modes,
)
from ..ports import AUTOPILOT_MEASURED, AUTOPILOT_OUTPUTS, AUTOPILOT_REFERENCES, AUTOPILOT_TERMINALS
from .base import InputError, ModelSlave
from .fmu_state import is_mode, is_number

MEASURED = dict(AUTOPILOT_MEASURED)  # = autopilot.Measurements' fields
HALF_PI = 0.5 * math.pi
# parameter ranges (docs/fmus.md); the gains and compensator coefficients need only be
# finite (and the compensators proper, checked with the other parameters)
RANGES = {
    "airspeed_trim_mps": (1.0, 300.0),
    "throttle_trim_norm": (0.0, 1.0),
    **{
        name: (-HALF_PI, HALF_PI)
        for name in (
            "alpha_trim_rad",
            "theta_trim_rad",
            "elevator_trim_rad",
            "elevator_cmd_min_rad",
            "elevator_cmd_max_rad",
        )
    },
    "throttle_cmd_min_norm": (0.0, 1.0),
    "throttle_cmd_max_norm": (0.0, 1.0),
}
_LAW = (
    "airspeed_mps",
    "alpha_rad",
    "q_radps",
    "theta_rad",
    "airspeed_ref_mps",
    "flight_path_ref_rad",
)  # the inputs of the state feedback about the reference
# the continuous states (Model Exchange): the gamma compensator's two (its error in rad,
# integrated once and twice), the speed compensator's one (its error in m/s, integrated)
GAMMA_STATES = ("gamma_compensator_x1_rad_s", "gamma_compensator_x2_rad_s2")
SPEED_STATES = ("speed_compensator_x_m",)
STATES = GAMMA_STATES + SPEED_STATES


class Autopilot(ModelSlave):
    description = (
        "ANCE cruise autopilot: airspeed and flight-path angle tracking (LQR + compensators)"
    )
    # direct feedthrough, structurally (any gain may be non-zero): components.autopilot
    feedthrough = {
        "elevator_cmd_rad": _LAW + ("flight_path_rad",),  # + the gamma compensator
        "throttle_cmd_norm": _LAW,  # + the speed compensator
        "aileron_cmd_rad": ("p_radps", "phi_rad"),
        "rudder_cmd_rad": ("beta_rad", "r_radps"),
    }
    indicators = INDICATORS
    terminals = AUTOPILOT_TERMINALS
    state_dependencies = {"elevator_cmd_rad": GAMMA_STATES, "throttle_cmd_norm": SPEED_STATES}
    # the compensators (None before the initialization) and the parameters they were built
    # from, by _compensators
    _gamma: Compensator | None
    _speed: Compensator | None
    _params: AutopilotParams

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = AutopilotParams()
        for name, doc in MEASURED.items():
            start = defaults.airspeed_trim_mps if name == "airspeed_mps" else 0.0
            self.input(name, start, doc)
        for name, doc in AUTOPILOT_REFERENCES:
            self.input(name, defaults.airspeed_trim_mps if name == "airspeed_ref_mps" else 0.0, doc)
        for f in fields(AutopilotParams):
            unit = "suffix" if f.name.endswith(("_mps", "_rad", "_norm")) else None
            self.tunable(
                f.name,
                getattr(defaults, f.name),
                f"Autopilot parameter {f.name}",
                unit,
                *RANGES.get(f.name, (None, None)),
            )
        self.ordered("elevator_cmd_min_rad", "elevator_cmd_max_rad")
        self.ordered("throttle_cmd_min_norm", "throttle_cmd_max_norm")
        for name, doc in AUTOPILOT_OUTPUTS:
            self.output(name, doc)
        for name, doc in zip(
            STATES,
            ("Gamma compensator state 1", "Gamma compensator state 2", "Speed compensator state"),
        ):
            self.continuous_state(name, 1.0, f"{doc} (components.autopilot.realize)")
        self._gamma = self._speed = None
        self._key = None
        self._padding = [0.0] * len(STATES)  # x as a host set it (the unused states' values)

    def params(self) -> AutopilotParams:
        return AutopilotParams(**{f.name: getattr(self, f.name) for f in fields(AutopilotParams)})

    def _compensators(self):
        """Compensators for the current coefficients; rebuilt (state kept) when they change."""
        if not self.parameters_changed and self._gamma is not None:
            return self._params, self._gamma, self._speed
        p = self._params = self.params()
        self.parameters_changed = False
        key = (p.gamma_tf, p.speed_tf)
        if key != self._key:
            try:
                gamma, speed = Compensator(*p.gamma_tf), Compensator(*p.speed_tf)
            except ValueError as exc:
                raise InputError(str(exc)) from None
            for new, old in ((gamma, self._gamma), (speed, self._speed)):
                if old is not None and len(old.x) == len(new.x):
                    new.x = old.x
            self._gamma, self._speed, self._key = gamma, speed, key
        return p, self._gamma, self._speed

    def _errors(self):
        """(e_gamma, e_V) of the current inputs (checked and computed once per setReal)."""
        if self.inputs_changed:
            self._last_errors = (
                self.flight_path_ref_rad - self.flight_path_rad,
                self.airspeed_ref_mps - self.airspeed_mps,
            )
            self.inputs_changed = False
        return self._last_errors

    def compute_outputs(self):
        p, gamma, speed = self._compensators()
        e_gamma, e_speed = self._errors()
        # the slave's inputs carry the names of Measurements' fields, so it serves as one
        # (saves building a tuple at every step)
        out = commands(
            p,
            self,
            self.airspeed_ref_mps,
            self.flight_path_ref_rad,
            gamma.output(e_gamma),
            speed.output(e_speed),
            self.modes,
        )
        return dict(
            zip(("elevator_cmd_rad", "throttle_cmd_norm", "aileron_cmd_rad", "rudder_cmd_rad"), out)
        )

    def check_parameters(self, v) -> None:
        """The pairs of output limits, and compensators that can be realized."""
        super().check_parameters(v)
        for name in ("gamma", "speed"):
            order = 2 if name == "gamma" else 1
            num = [v[f"{name}_num_{k}"] for k in range(order, -1, -1)]
            den = [v[f"{name}_den_{k}"] for k in range(order, -1, -1)]
            try:
                Compensator(num, den)
            except ValueError as exc:
                raise InputError(
                    f"{name} compensator ({name}_num_*, {name}_den_*): {exc}"
                ) from None

    def start(self):
        self._gamma = self._speed = self._key = None
        self._compensators()

    def advance(self, current_time, step_size):
        p, gamma, speed = self._compensators()
        self._errors()  # checks the inputs
        advance_compensators(
            p, self, self.airspeed_ref_mps, self.flight_path_ref_rad, gamma, speed, step_size
        )

    def internal_state(self):
        if self._gamma is None:
            return {"gamma": None, "speed": None, "padding": list(self._padding)}
        assert self._speed is not None  # built with _gamma
        return {
            "gamma": [float(v) for v in self._gamma.x],
            "speed": [float(v) for v in self._speed.x],
            "padding": list(self._padding),
        }

    def check_internal_state(self, internal, variables) -> None:
        """Each compensator's state as long as its realization from the state's own
        coefficients (null for both before the initialization), finite numbers."""
        ok = isinstance(internal, dict) and set(internal) == {"gamma", "speed", "padding"}
        padding = internal.get("padding") if ok else None
        ok = (
            ok
            and isinstance(padding, list)
            and len(padding) == len(STATES)
            and all(map(is_number, padding))
        )
        if ok and internal["gamma"] is None:
            ok = internal["speed"] is None
        elif ok:
            p = AutopilotParams(**{f.name: variables[f.name] for f in fields(AutopilotParams)})
            sizes: tuple[int, ...]
            try:
                sizes = len(Compensator(*p.gamma_tf).x), len(Compensator(*p.speed_tf).x)
            except ValueError:
                sizes = ()
            ok = bool(sizes) and all(
                isinstance(internal[k], list)
                and len(internal[k]) == n
                and all(map(is_number, internal[k]))
                for k, n in zip(("gamma", "speed"), sizes)
            )
        if not ok:
            raise self._bad_state(
                "internal",
                internal,
                '{"gamma", "speed": null or the '
                'compensators\' states, "padding": 3 finite numbers}',
            )

    def restore_internal_state(self, state):
        self._padding = list(state["padding"])
        self._compensators()
        if state["gamma"] is not None:
            assert self._gamma is not None and self._speed is not None  # just built
            self._gamma.x = [float(v) for v in state["gamma"]]
            self._speed.x = [float(v) for v in state["speed"]]

    # ----------------------------------------------------------------- the model-side interface
    def _law(self):
        """(params, gamma, speed) and the inputs checked."""
        p, gamma, speed = self._compensators()
        self._errors()
        return p, gamma, speed

    def _padded(self, gamma_values, speed_values) -> list:
        x = list(self._padding)
        x[: len(gamma_values)] = gamma_values
        x[len(GAMMA_STATES) : len(GAMMA_STATES) + len(speed_values)] = speed_values
        return x

    def state_vector(self) -> list:
        _, gamma, speed = self._compensators()
        return self._padded(gamma.x, speed.x)

    def set_state_vector(self, x: list) -> None:
        _, gamma, speed = self._compensators()
        self._padding = list(x)
        gamma.x = x[: len(gamma.x)]
        speed.x = x[len(GAMMA_STATES) : len(GAMMA_STATES) + len(speed.x)]

    def derivatives(self, modes) -> list:
        p, gamma, speed = self._law()
        if modes is None:
            modes = self.choose_modes()
        dg, ds = compensator_derivatives(
            p, self, self.airspeed_ref_mps, self.flight_path_ref_rad, gamma, speed, modes
        )
        out = [0.0] * len(STATES)
        out[: len(dg)] = dg
        out[len(GAMMA_STATES) : len(GAMMA_STATES) + len(ds)] = ds
        return out

    def nominals(self) -> list:
        """Per state, the change that moves its command by one unit (rad of elevator, the
        throttle's whole range): 1 / |C_i| (1 for a state the output does not see)."""
        _, gamma, speed = self._compensators()
        return self._padded(
            *([1.0 / abs(c) if c != 0.0 else 1.0 for c in comp.c] for comp in (gamma, speed))
        )

    def choose_modes(self):
        p, gamma, speed = self._law()
        return limit_modes(p, self, self.airspeed_ref_mps, self.flight_path_ref_rad, gamma, speed)

    def event_indicators(self, modes) -> list:
        p, gamma, speed = self._law()
        return limit_indicators(
            p, self, self.airspeed_ref_mps, self.flight_path_ref_rad, gamma, speed, modes
        )

    def check_modes(self, modes) -> None:
        if not (
            isinstance(modes, list)
            and len(modes) == 4
            and all(map(is_mode, modes))
            and modes[2] in (0, 1)
            and modes[3] in (0, 1)
        ):
            raise self._bad_state(
                "modes",
                modes,
                "expected [elevator limit, throttle limit: "
                "-1, 0 or 1; gamma frozen, speed frozen: 0 or 1]",
            )

    def derivative_dependencies(self) -> dict:
        gamma_errors = ("flight_path_ref_rad", "flight_path_rad")
        return {
            GAMMA_STATES[0]: GAMMA_STATES + gamma_errors,
            GAMMA_STATES[1]: GAMMA_STATES[:1],
            SPEED_STATES[0]: SPEED_STATES + ("airspeed_ref_mps", "airspeed_mps"),
        }

    def indicator_dependencies(self) -> dict:
        """A channel's three (its command beyond each limit, its anti-windup switch) on what
        its unlimited command depends on: the channel's inputs and compensator states."""
        elevator = self.feedthrough["elevator_cmd_rad"] + GAMMA_STATES
        throttle = self.feedthrough["throttle_cmd_norm"] + SPEED_STATES
        names = self.indicator_names
        return {**{name: elevator for name in names[:3]}, **{name: throttle for name in names[3:]}}
