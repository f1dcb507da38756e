"""The flight model core as one system: a monolithic reference for the co-simulation.

Airframe (12 rigid-body states), the three surface actuators and the throttle
actuator of ``components`` in one state vector (16 states), integrated with
the RK4 of ``components.integrator`` at a fixed step. Same model functions and
the same default actuator parameters as the FMUs (components/slaves): the
only thing the co-simulation adds is the coupling (the thrust, and the
commands, held over each communication step); ``cruisefmu.studies.convergence``
measures how the co-simulation approaches this reference as the communication step
shrinks (docs/master.md).

Commands are functions of time, held over each integration step at their
value at the start of it (so a step command at a grid time is exact).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cruisefmu_components import actuators
from cruisefmu_components import airframe as af
from cruisefmu_components.engines import make_engine
from cruisefmu_components.integrator import rk4_step

from . import arrays

COMMANDS = ("elevator_cmd_rad", "aileron_cmd_rad", "rudder_cmd_rad", "throttle_norm")
# recorded signals, named as the FMU outputs (airframe.*, engine.*)
OUTPUTS = (
    "airspeed_mps",
    "alpha_rad",
    "beta_rad",
    "p_radps",
    "q_radps",
    "r_radps",
    "phi_rad",
    "theta_rad",
    "psi_rad",
    "flight_path_rad",
    "altitude_m",
    "north_m",
    "east_m",
    "elevator_rad",
    "aileron_rad",
    "rudder_rad",
    "thrust_N",
    "throttle_position_norm",
)
SURFACE_ACTUATORS = (actuators.ELEVATOR, actuators.AILERON, actuators.RUDDER)
N_STATES = 16  # 12 rigid body, elevator, aileron, rudder, throttle position


def _constant(value: float) -> Callable[[float], float]:
    return lambda t: value


def _outputs(x: np.ndarray, thrust: float) -> list:
    ad = af.air_data(x[:12])
    return [
        ad.airspeed_mps,
        ad.alpha_rad,
        ad.beta_rad,
        x[af.P],
        x[af.Q],
        x[af.R],
        x[af.PHI],
        x[af.THETA],
        x[af.PSI],
        af.flight_path_angle(x[:12]),
        -x[af.DOWN],
        x[af.NORTH],
        x[af.EAST],
        x[12],
        x[13],
        x[14],
        thrust,
        x[15],
    ]


def simulate(
    engine,
    point,
    commands: dict | None = None,
    duration_s: float = 10.0,
    step_s: float = 0.001,
    airframe: af.AirframeParams | None = None,
    throttle_actuator: actuators.ActuatorParams = actuators.THROTTLE,
    record_every: int = 1,
) -> dict:
    """Integrate airframe + engine + actuators from a trim point.

    engine: a name ('simple', 'complex') or a model with ``evaluate``;
    point: a ``cruisefmu.flight.trim.TrimPoint`` (start state and held controls);
    commands: {name: f(t)} for any of COMMANDS (elevator_cmd_rad,
    aileron_cmd_rad, rudder_cmd_rad in rad, throttle_norm 0..1); the others
    hold the trim. Returns {"time_s": ..., output name: array} sampled every
    ``record_every`` steps.
    """
    model = make_engine(engine) if isinstance(engine, str) else engine
    params = airframe or af.AirframeParams()
    n = int(round(duration_s / step_s))
    if n < 1 or abs(n * step_s - duration_s) > 1e-9 * max(1.0, duration_s):
        raise ValueError(
            f"duration {duration_s!r} s is not a whole number of steps of {step_s!r} s"
        )
    held = {
        "elevator_cmd_rad": _constant(point.elevator_rad),
        "aileron_cmd_rad": _constant(0.0),
        "rudder_cmd_rad": _constant(0.0),
        "throttle_norm": _constant(point.throttle_norm),
    }
    unknown = set(commands or ()) - set(COMMANDS)
    if unknown:
        raise ValueError(
            f"unknown command(s) {', '.join(sorted(unknown))} (expected {', '.join(COMMANDS)})"
        )
    funcs = [({**held, **(commands or {})})[c] for c in COMMANDS]

    def thrust_of(x) -> float:
        ad = af.air_data(x[:12])
        position = min(max(x[15], 0.0), 1.0)
        return model.evaluate(position, ad.airspeed_mps, -x[af.DOWN]).thrust_N

    x = np.concatenate([point.state(), [point.elevator_rad, 0.0, 0.0, point.throttle_norm]])
    times, rows = [0.0], [_outputs(x, thrust_of(x))]
    for k in range(n):
        t = k * step_s
        cmd = [f(t) for f in funcs]

        def f(_t, s, cmd=cmd):
            ds = np.empty(N_STATES)
            ds[:15] = arrays.derivatives_with_actuators(
                s[:15], thrust_of(s), cmd[:3], params, SURFACE_ACTUATORS
            )
            ds[15] = throttle_actuator.derivative(s[15], cmd[3])
            return ds

        x = rk4_step(f, t, x, step_s)
        x[15] = min(max(x[15], 0.0), 1.0)  # as the engine FMU clamps its actuator
        if (k + 1) % record_every == 0 or k + 1 == n:
            times.append((k + 1) * step_s)
            rows.append(_outputs(x, thrust_of(x)))
    data = np.array(rows)
    return {"time_s": np.array(times), **{name: data[:, i] for i, name in enumerate(OUTPUTS)}}


def piecewise(initial: float, events) -> Callable[[float], float]:
    """A piecewise-constant command: ``initial`` until the first (time, value) event."""
    events = sorted(events)

    def command(t: float) -> float:
        value = initial
        for time_s, v in events:
            if t >= time_s - 1e-9:
                value = v
        return value

    return command


# --------------------------------------------------------------------- closed loop, in-process
def simulate_closed_loop(
    engine,
    point,
    autopilot,
    speed_ref,
    gamma_ref,
    duration_s: float = 30.0,
    comm_step_s: float = 0.01,
    airframe_step_s: float = 0.01,
    engine_step_s: float = 0.01,
) -> dict:
    """The co-simulated system computed in one process without FMI: the physics floor.

    Same models and the same sampled structure as the FMUs wired by the master
    (Gauss-Seidel order airframe, engine, autopilot): every ``comm_step_s`` the
    airframe advances with thrust and commands held (RK4 steps <= airframe_step_s),
    then the engine's throttle actuator, then the autopilot's compensators (exact
    zero-order hold), and the next commands and thrust follow from the new state.
    speed_ref, gamma_ref: functions of time (m/s, rad). Returns time, V, gamma,
    altitude, throttle position and elevator position arrays.
    """
    from cruisefmu_components.autopilot import Compensator, advance_compensators
    from cruisefmu_components.autopilot import commands as law
    from cruisefmu_components.integrator import advance

    from .continuous import measure

    model = make_engine(engine) if isinstance(engine, str) else engine
    params = af.AirframeParams()
    acts = SURFACE_ACTUATORS
    thr_act = actuators.THROTTLE
    gamma_c, speed_c = Compensator(*autopilot.gamma_tf), Compensator(*autopilot.speed_tf)
    # lists of Python floats, as in the Airframe FMU: the same fast path (integrator.rk4_step_list)
    x = point.state().tolist() + [point.elevator_rad, 0.0, 0.0]
    throttle = point.throttle_norm

    n = int(round(duration_s / comm_step_s))
    m = measure(x)
    thrust = model.evaluate(throttle, m.airspeed_mps, -x[af.DOWN]).thrust_N
    vr, gr = speed_ref(0.0), gamma_ref(0.0)
    cmd = law(
        autopilot,
        m,
        vr,
        gr,
        gamma_c.output(gr - m.flight_path_rad),
        speed_c.output(vr - m.airspeed_mps),
    )
    rows = [(0.0, m.airspeed_mps, m.flight_path_rad, -x[af.DOWN], throttle, x[12])]
    for k in range(n):
        t = k * comm_step_s
        vr, gr = speed_ref(t), gamma_ref(t)
        c, held_thrust = cmd, thrust

        def f(_t, s, surfaces=(c[0], c[2], c[3]), thrust=held_thrust):
            return af.derivatives_list(s, thrust, surfaces, params, acts)

        def throttle_rate(_t, s, command=c[1]):
            return thr_act.derivative(s, command)

        x = advance(f, t, x, comm_step_s, airframe_step_s)
        m = measure(x)
        throttle = float(advance(throttle_rate, t, throttle, comm_step_s, engine_step_s))
        throttle = 0.0 if throttle < 0.0 else 1.0 if throttle > 1.0 else throttle
        thrust = model.evaluate(throttle, m.airspeed_mps, -x[af.DOWN]).thrust_N
        e_g, e_v = gr - m.flight_path_rad, vr - m.airspeed_mps
        advance_compensators(autopilot, m, vr, gr, gamma_c, speed_c, comm_step_s)
        cmd = law(autopilot, m, vr, gr, gamma_c.output(e_g), speed_c.output(e_v))
        rows.append(
            (t + comm_step_s, m.airspeed_mps, m.flight_path_rad, -x[af.DOWN], throttle, x[12])
        )
    out = np.array(rows)
    return {
        name: out[:, i]
        for i, name in enumerate(
            (
                "time_s",
                "airspeed_mps",
                "flight_path_rad",
                "altitude_m",
                "throttle_position_norm",
                "elevator_rad",
            )
        )
    }
