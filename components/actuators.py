"""First-order actuators with position and rate limits.

d(delta)/dt = clip((clip(cmd, lo, hi) - delta) / tau, -rate, rate)
Defaults are documented in docs/model.md (section Actuators).

The two clips are kinks. Co-Simulation integrates them as they are (``rates`` without
modes). Model Exchange holds each clip's branch as a **mode** between events, so the
right-hand side is smooth while an error-controlled solver integrates it: per actuator
``(position_mode, rate_mode)``, each -1 (at the lower limit), 0 (free) or +1 (at the upper
limit), chosen at an event by ``modes`` with the clips' own comparisons, and four event
indicators (``indicators``) whose zeros are the clips' switching points. With the modes
chosen at the point itself, ``rates(..., modes)`` equals ``rates(...)`` bit for bit.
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


def rates(actuators, positions, commands, modes=None) -> list:
    """d(delta)/dt of several actuators at once (one call for the airframe's three); with
    ``modes`` (one ``(position_mode, rate_mode)`` per actuator) the clips' branches held.

    Comparisons instead of min/max: a builtin call costs about 10 x a comparison here.
    """
    if modes is not None:
        return _rates_in_modes(actuators, positions, commands, modes)
    out = []
    for act, position, command in zip(actuators, positions, commands):
        lo, hi, tau, limit = act.limits
        target = lo if command < lo else hi if command > hi else command
        rate = (target - position) / tau
        out.append(-limit if rate < -limit else limit if rate > limit else rate)
    return out


def modes(actuators, positions, commands) -> list:
    """The branch each clip of ``rates`` takes at this point: a list of (position_mode,
    rate_mode), each -1, 0 or +1 (the same comparisons as the clips)."""
    out = []
    for act, position, command in zip(actuators, positions, commands):
        lo, hi, tau, limit = act.limits
        held = -1 if command < lo else 1 if command > hi else 0
        target = lo if held < 0 else hi if held > 0 else command
        rate = (target - position) / tau
        out.append((held, -1 if rate < -limit else 1 if rate > limit else 0))
    return out


def _rates_in_modes(actuators, positions, commands, modes) -> list:
    out = []
    for act, position, command, (held, limited) in zip(actuators, positions, commands, modes):
        lo, hi, tau, limit = act.limits
        if limited:
            out.append(limit if limited > 0 else -limit)
        else:
            out.append(((lo if held < 0 else hi if held > 0 else command) - position) / tau)
    return out


# what the four indicators of an actuator watch, in order
INDICATORS = ("position_min", "position_max", "rate_max", "rate_min")


def indicator_meanings(
    prefix: str,
    command: str,
    position: str,
    low: str,
    high: str,
    time_constant: str,
    rate_limit: str,
) -> tuple:
    """(name, expression) of an actuator's four indicators (``<prefix>_<INDICATORS>``),
    written with the FMU's variable names (the target is the command within its limits, or
    the limit its held position mode names)."""
    rate = f"(target - {position}) / {time_constant}"
    return tuple(
        (f"{prefix}_{name}", text)
        for name, text in zip(
            INDICATORS,
            (
                f"{command} - {low}",
                f"{command} - {high}",
                f"{rate} - {rate_limit}",
                f"{rate} + {rate_limit}",
            ),
        )
    )


def indicator_dependencies(prefix: str, command: str, position: str) -> dict:
    """The variables each of an actuator's four indicators depends on: the position limits
    the command, the rate limits the command and the position."""
    return {
        f"{prefix}_{name}": (command,) if name.startswith("position") else (command, position)
        for name in INDICATORS
    }


def indicators(actuators, positions, commands, modes) -> list:
    """Four event indicators per actuator, smooth while the modes are held: command -
    position_min, command - position_max (the position clip switches where they cross zero),
    rate - rate_limit, rate + rate_limit (the rate clip), the rate being the unlimited one
    towards the target of the held position mode."""
    out: list[float] = []
    for act, position, command, (held, _) in zip(actuators, positions, commands, modes):
        lo, hi, tau, limit = act.limits
        rate = ((lo if held < 0 else hi if held > 0 else command) - position) / tau
        out += (command - lo, command - hi, rate - limit, rate + limit)
    return out


DEG = math.pi / 180.0
ELEVATOR = ActuatorParams(0.05, -25 * DEG, 25 * DEG, 60 * DEG)
AILERON = ActuatorParams(0.05, -20 * DEG, 20 * DEG, 60 * DEG)
RUDDER = ActuatorParams(0.05, -25 * DEG, 25 * DEG, 60 * DEG)
THROTTLE = ActuatorParams(0.10, 0.0, 1.0, 2.0)
