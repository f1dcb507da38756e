"""Autopilot FMU: the cruise law of components.autopilot with all gains as parameters.

Inputs  measured outputs of the airframe and the references airspeed_ref_mps,
        flight_path_ref_rad. Outputs the four actuator commands (direct
        feedthrough: commands follow the current inputs; ``feedthrough`` says which).
All parameters are tunable: set between steps, they act from that communication point on.
"""
from __future__ import annotations

import math
from dataclasses import fields

from ..autopilot import AutopilotParams, Compensator, advance_compensators, commands
from ..ports import AUTOPILOT_MEASURED, AUTOPILOT_OUTPUTS, AUTOPILOT_REFERENCES
from .base import InputError, ModelSlave

MEASURED = dict(AUTOPILOT_MEASURED)  # = autopilot.Measurements' fields
HALF_PI = 0.5 * math.pi
# parameter ranges (docs/fmus.md); the gains and compensator coefficients need only be
# finite (and the compensators proper, checked with the other parameters)
RANGES = {"airspeed_trim_mps": (1.0, 300.0), "throttle_trim_norm": (0.0, 1.0),
          **{name: (-HALF_PI, HALF_PI) for name in (
              "alpha_trim_rad", "theta_trim_rad", "elevator_trim_rad", "elevator_cmd_min_rad",
              "elevator_cmd_max_rad")},
          "throttle_cmd_min_norm": (0.0, 1.0), "throttle_cmd_max_norm": (0.0, 1.0)}
_LAW = ("airspeed_mps", "alpha_rad", "q_radps", "theta_rad", "airspeed_ref_mps",
        "flight_path_ref_rad")  # the inputs of the state feedback about the reference


class Autopilot(ModelSlave):
    description = "ANCE cruise autopilot: airspeed and flight-path angle tracking (LQR + compensators)"
    # direct feedthrough, structurally (any gain may be non-zero): components.autopilot
    feedthrough = {"elevator_cmd_rad": _LAW + ("flight_path_rad",),   # + the gamma compensator
                   "throttle_cmd_norm": _LAW,                        # + the speed compensator
                   "aileron_cmd_rad": ("p_radps", "phi_rad"),
                   "rudder_cmd_rad": ("beta_rad", "r_radps")}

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
            self.tunable(f.name, getattr(defaults, f.name), f"Autopilot parameter {f.name}", unit,
                         *RANGES.get(f.name, (None, None)))
        self.ordered("elevator_cmd_min_rad", "elevator_cmd_max_rad")
        self.ordered("throttle_cmd_min_norm", "throttle_cmd_max_norm")
        for name, doc in AUTOPILOT_OUTPUTS:
            self.output(name, doc)
        self._gamma = self._speed = None
        self._key = None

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
            self._last_errors = (self.flight_path_ref_rad - self.flight_path_rad,
                                 self.airspeed_ref_mps - self.airspeed_mps)
            self.inputs_changed = False
        return self._last_errors

    def compute_outputs(self):
        p, gamma, speed = self._compensators()
        e_gamma, e_speed = self._errors()
        # the slave's inputs carry the names of Measurements' fields, so it serves as one
        # (saves building a tuple at every step)
        out = commands(p, self, self.airspeed_ref_mps, self.flight_path_ref_rad,
                       gamma.output(e_gamma), speed.output(e_speed))
        return dict(zip(("elevator_cmd_rad", "throttle_cmd_norm", "aileron_cmd_rad",
                         "rudder_cmd_rad"), out))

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
                raise InputError(f"{name} compensator ({name}_num_*, {name}_den_*): {exc}") from None

    def start(self):
        self._gamma = self._speed = self._key = None
        self._compensators()

    def advance(self, current_time, step_size):
        p, gamma, speed = self._compensators()
        self._errors()  # checks the inputs
        advance_compensators(p, self, self.airspeed_ref_mps, self.flight_path_ref_rad, gamma,
                             speed, step_size)

    def internal_state(self):
        if self._gamma is None:
            return {"gamma": None, "speed": None}
        return {"gamma": [float(v) for v in self._gamma.x], "speed": [float(v) for v in self._speed.x]}

    def restore_internal_state(self, state):
        self._compensators()
        if state["gamma"] is not None:
            self._gamma.x = [float(v) for v in state["gamma"]]
            self._speed.x = [float(v) for v in state["speed"]]
