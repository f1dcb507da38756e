"""The closed loop as one continuous system: the monolithic reference of Model Exchange.

The airframe's 12 rigid-body states and 3 surface actuators, the engine's throttle actuator
and the autopilot's compensator states (Eq. 38 as dx/dt = A x + B e, continuous) in one
state vector, integrated with the RK4 of ``components.integrator`` at a fixed step. The
clips of the actuators and the autopilot's command limits and anti-windup switch are
modes held between events, with the functions the FMUs use
(``components.actuators.modes``/``indicators``, ``components.autopilot.limit_modes``/
``limit_indicators``); an event is located inside its step by bisection on the step length
(to the crossing of the first indicator that changes sign), where the modes are chosen
again. The references are piecewise constant, held between their change times, at which the
integration stops. So this is the system of the four Model Exchange FMUs computed in one
process, with no FMI, no coupling and no error-controlled solver: what the ``model-exchange``
algorithm converges to as its tolerances shrink (docs/master.md).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cruisefmu_components import actuators
from cruisefmu_components import airframe as af
from cruisefmu_components.autopilot import (
    AutopilotParams,
    Compensator,
    Measurements,
    commands,
    compensator_derivatives,
    limit_indicators,
    limit_modes,
)
from cruisefmu_components.engines import make_engine
from cruisefmu_components.integrator import rk4_step_list

SURFACES = (actuators.ELEVATOR, actuators.AILERON, actuators.RUDDER)
OUTPUTS = (
    "airspeed_mps",
    "flight_path_rad",
    "theta_rad",
    "altitude_m",
    "throttle_position_norm",
    "elevator_rad",
    "elevator_cmd_rad",
    "throttle_cmd_norm",
)
MAX_EVENTS_PER_STEP = 100  # a bound instead of a hang where modes would chatter


def measure(x: list) -> Measurements:
    """What the Autopilot measures of the airframe's state ``x`` (its first 12 entries)."""
    ad = af.air_data(x)
    return Measurements(
        ad.airspeed_mps,
        ad.alpha_rad,
        ad.beta_rad,
        x[af.P],
        x[af.Q],
        x[af.R],
        x[af.PHI],
        x[af.THETA],
        af.flight_path_angle(x),
    )


class ClosedLoop:
    """The closed loop's right-hand side, event indicators and modes, for references held at
    ``refs`` = (airspeed m/s, flight-path angle rad)."""

    def __init__(self, engine, autopilot: AutopilotParams, params: af.AirframeParams):
        self.engine = make_engine(engine) if isinstance(engine, str) else engine
        self.p, self.params = autopilot, params
        self.gamma, self.speed = Compensator(*autopilot.gamma_tf), Compensator(*autopilot.speed_tf)
        self.ng, self.ns = len(self.gamma.x), len(self.speed.x)
        self.refs = (autopilot.airspeed_trim_mps, 0.0)

    def _law(self, x: list, modes):
        """(measurements, commands) at x; the autopilot's modes chosen there when None."""
        self.gamma.x, self.speed.x = x[16 : 16 + self.ng], x[16 + self.ng :]
        m = measure(x)
        vr, gr = self.refs
        if modes is None:
            modes = limit_modes(self.p, m, vr, gr, self.gamma, self.speed)
        cmd = commands(
            self.p,
            m,
            vr,
            gr,
            self.gamma.output(gr - m.flight_path_rad),
            self.speed.output(vr - m.airspeed_mps),
            modes,
        )
        return m, cmd, modes

    def choose(self, x: list) -> tuple:
        """The modes at x: the autopilot's, then the actuators' for its commands."""
        _, cmd, pilot = self._law(x, None)
        return (
            tuple(actuators.modes(SURFACES, x[12:15], (cmd[0], cmd[2], cmd[3]))),
            tuple(actuators.modes((actuators.THROTTLE,), (x[15],), (cmd[1],))),
            pilot,
        )

    def rhs(self, x: list, modes) -> list:
        m, cmd, pilot = self._law(x, modes[2])
        throttle = x[15]
        held = 0.0 if throttle < 0.0 else 1.0 if throttle > 1.0 else throttle
        thrust = self.engine.evaluate(held, m.airspeed_mps, -x[af.DOWN]).thrust_N
        dx = af.derivatives_list(
            x[:15], thrust, (cmd[0], cmd[2], cmd[3]), self.params, SURFACES, modes[0]
        )
        dx += actuators.rates((actuators.THROTTLE,), (throttle,), (cmd[1],), modes[1])
        dg, ds = compensator_derivatives(self.p, m, *self.refs, self.gamma, self.speed, pilot)
        return dx + dg + ds

    def indicators(self, x: list, modes) -> list:
        m, cmd, pilot = self._law(x, modes[2])
        return (
            actuators.indicators(SURFACES, x[12:15], (cmd[0], cmd[2], cmd[3]), modes[0])
            + actuators.indicators((actuators.THROTTLE,), (x[15],), (cmd[1],), modes[1])
            + limit_indicators(self.p, m, *self.refs, self.gamma, self.speed, pilot)
        )

    def outputs(self, x: list, modes) -> list:
        m, cmd, _ = self._law(x, modes[2])
        return [
            m.airspeed_mps,
            m.flight_path_rad,
            x[af.THETA],
            -x[af.DOWN],
            x[15],
            x[12],
            cmd[0],
            cmd[1],
        ]


def _crossed(z0: list, z1: list) -> bool:
    return any((a <= 0.0 < b) or (b <= 0.0 < a) for a, b in zip(z0, z1, strict=True))


def simulate(
    engine,
    point,
    autopilot: AutopilotParams,
    speed_ref: Callable[[float], float],
    gamma_ref: Callable[[float], float],
    changes=(),
    duration_s: float = 30.0,
    step_s: float = 1e-3,
    record_every: int = 10,
    airframe: af.AirframeParams | None = None,
) -> dict:
    """The closed loop from a trim ``point`` (``cruisefmu.flight.trim.TrimPoint``) with the
    autopilot ``autopilot`` (its trim values those of the point), references ``speed_ref``
    (m/s) and ``gamma_ref`` (rad) as functions of time, piecewise constant and changing only
    at the times ``changes`` (multiples of ``step_s``). Returns {"time_s", OUTPUTS...,
    "events"} sampled every ``record_every`` steps; "events" is the number of mode switches
    located."""
    n = int(round(duration_s / step_s))
    if n < 1 or abs(n * step_s - duration_s) > 1e-9 * max(1.0, duration_s):
        raise ValueError(
            f"duration {duration_s!r} s is not a whole number of steps of {step_s!r} s"
        )
    loop = ClosedLoop(engine, autopilot, airframe or af.AirframeParams())
    x = point.state().tolist() + [point.elevator_rad, 0.0, 0.0, point.throttle_norm]
    x += [0.0] * (loop.ng + loop.ns)
    at = {int(round(c / step_s)) for c in changes}
    loop.refs = (speed_ref(0.0), gamma_ref(0.0))
    modes = loop.choose(x)
    z0 = loop.indicators(x, modes)  # the indicators at x for the held modes
    times, rows, events = [0.0], [loop.outputs(x, modes)], 0
    for k in range(n):
        if k in at:  # a reference changes: its value from here, the modes chosen again
            loop.refs = (speed_ref(k * step_s), gamma_ref(k * step_s))
            modes = loop.choose(x)
            z0 = loop.indicators(x, modes)
        remaining, located = step_s, 0
        while remaining > 0.0:

            def f(_t, s, modes=modes):
                return loop.rhs(s, modes)

            x1 = rk4_step_list(f, 0.0, x, remaining)
            z1 = loop.indicators(x1, modes)
            if not _crossed(z0, z1):
                x, z0 = x1, z1
                break
            lo, hi = 0.0, remaining  # no crossing within lo, one within hi
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if _crossed(z0, loop.indicators(rk4_step_list(f, 0.0, x, mid), modes)):
                    hi = mid
                else:
                    lo = mid
            x = rk4_step_list(f, 0.0, x, hi)
            remaining -= hi
            modes = loop.choose(x)
            z0 = loop.indicators(x, modes)
            events += 1
            located += 1
            if located > MAX_EVENTS_PER_STEP:
                raise RuntimeError(
                    f"more than {MAX_EVENTS_PER_STEP} events in the step at t={k * step_s:g} s"
                )
        if (k + 1) % record_every == 0 or k + 1 == n:
            times.append((k + 1) * step_s)
            rows.append(loop.outputs(x, modes))
    data = np.array(rows)
    out: dict = {"time_s": np.array(times), **{name: data[:, i] for i, name in enumerate(OUTPUTS)}}
    out["events"] = events
    return out


def trimmed_autopilot(design: dict, point) -> AutopilotParams:
    """The autopilot of a design's [parameters] with the trim values of ``point``, as the
    trim initializer writes them into the Autopilot FMU."""
    values = {
        **design,
        "airspeed_trim_mps": point.airspeed_mps,
        "alpha_trim_rad": point.alpha_rad,
        "theta_trim_rad": point.theta_rad,
        "elevator_trim_rad": point.elevator_rad,
        "throttle_trim_norm": point.throttle_norm,
    }
    return AutopilotParams(
        **{k: float(v) for k, v in values.items() if k in AutopilotParams.names()}
    )
