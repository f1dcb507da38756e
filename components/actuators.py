"""First-order actuators with position and rate limits.

d(delta)/dt = clip((clip(cmd, lo, hi) - delta) / tau, -rate, rate)
Defaults are documented in docs/model.md (section Actuators).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property


@dataclass(frozen=True)
class ActuatorParams:
    time_constant_s: float
    position_min: float
    position_max: float
    rate_limit_per_s: float

    @cached_property
    def limits(self) -> tuple:
        """(position_min, position_max, time_constant_s, rate_limit_per_s), computed once."""
        return (self.position_min, self.position_max, self.time_constant_s, self.rate_limit_per_s)

    def derivative(self, position: float, command: float) -> float:
        lo, hi, tau, limit = self.limits
        rate = ((lo if command < lo else hi if command > hi else command) - position) / tau
        return -limit if rate < -limit else limit if rate > limit else rate


def rates(actuators, positions, commands) -> list:
    """d(delta)/dt of several actuators at once (one call for the airframe's three).

    Comparisons instead of min/max: a builtin call costs about 10 x a comparison here.
    """
    out = []
    for act, position, command in zip(actuators, positions, commands):
        lo, hi, tau, limit = act.limits
        target = lo if command < lo else hi if command > hi else command
        rate = (target - position) / tau
        out.append(-limit if rate < -limit else limit if rate > limit else rate)
    return out


DEG = math.pi / 180.0
ELEVATOR = ActuatorParams(0.05, -25 * DEG, 25 * DEG, 60 * DEG)
AILERON = ActuatorParams(0.05, -20 * DEG, 20 * DEG, 60 * DEG)
RUDDER = ActuatorParams(0.05, -25 * DEG, 25 * DEG, 60 * DEG)
THROTTLE = ActuatorParams(0.10, 0.0, 1.0, 2.0)
