"""First-order actuators with position and rate limits.

d(delta)/dt = clip((clip(cmd, lo, hi) - delta) / tau, -rate, rate)
Defaults are documented in docs/model.md (section Actuators).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ActuatorParams:
    time_constant_s: float
    position_min: float
    position_max: float
    rate_limit_per_s: float

    def derivative(self, position: float, command: float) -> float:
        target = min(max(command, self.position_min), self.position_max)
        rate = (target - position) / self.time_constant_s
        return min(max(rate, -self.rate_limit_per_s), self.rate_limit_per_s)


DEG = math.pi / 180.0
ELEVATOR = ActuatorParams(0.05, -25 * DEG, 25 * DEG, 60 * DEG)
AILERON = ActuatorParams(0.05, -20 * DEG, 20 * DEG, 60 * DEG)
RUDDER = ActuatorParams(0.05, -25 * DEG, 25 * DEG, 60 * DEG)
THROTTLE = ActuatorParams(0.10, 0.0, 1.0, 2.0)
