"""Cruise autopilot law of Fig. 1: compensators on the tracking errors plus
state feedback about the trim, and a wings-level lateral hold.

    e_gamma = gamma_ref - gamma          e_V = V_ref - V
    v_e = Tf_gamma(s) e_gamma             v_t = Tf_V(s) e_V             (Eq. 38 structure)
    dy  = [V - V_ref, alpha - alpha0, q, theta - theta0 - (gamma_ref - gamma0)]
    elevator_cmd = elevator0 + v_e - K_e . dy - k_dV (V - V0)
    throttle_cmd = throttle0 + v_t - K_t . dy                          (u = v - K y)

with gamma0 = theta0 - alpha0. The state feedback acts about the commanded
condition (V_ref, theta0 + gamma_ref - gamma0): the -L feedforward of Fig. 1, so
the stability augmentation does not fight the reference.
    aileron_cmd  = -(k_phi phi + k_p p),  rudder_cmd = -(k_r r + k_beta beta)

Tf_gamma(s) = (n2 s^2 + n1 s + n0)/(d2 s^2 + d1 s + d0), Tf_V(s) = (n1 s + n0)/(d1 s + d0).
Each compensator is realized as dx/dt = A x + B e, v = C x + D e (controllable canonical
form). Co-Simulation advances x exactly for the error held over a step (zero-order hold),
with the matrix exponential computed here in Python floats (the matrices are at most 3x3);
Model Exchange integrates dx/dt itself (``Compensator.derivative``), with the output limits
and the anti-windup switch held as modes between events (``limit_modes``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property
from typing import NamedTuple

from .actuators import ELEVATOR, THROTTLE

FEEDBACK_SIGNALS = ("airspeed", "alpha", "q", "theta")


@dataclass(frozen=True)
class AutopilotParams:
    """Gains in SI units (rad, m/s, s); defaults: MODEL.md's reading of Eq. 38, no feedback."""

    airspeed_trim_mps: float = 54.0
    alpha_trim_rad: float = 0.0
    theta_trim_rad: float = 0.0
    elevator_trim_rad: float = 0.0
    throttle_trim_norm: float = 0.5
    k_elevator_airspeed: float = 0.0
    k_elevator_alpha: float = 0.0
    k_elevator_q: float = 0.0
    k_elevator_theta: float = 0.0
    k_throttle_airspeed: float = 0.0
    k_throttle_alpha: float = 0.0
    k_throttle_q: float = 0.0
    k_throttle_theta: float = 0.0
    gamma_num_2: float = -22.5506
    gamma_num_1: float = -2.1
    gamma_num_0: float = -1.339
    gamma_den_2: float = 1.0
    gamma_den_1: float = 10.0
    gamma_den_0: float = 0.0
    speed_num_1: float = 6.5
    speed_num_0: float = 33.8485
    speed_den_1: float = 1.0
    speed_den_0: float = 8.0
    k_aileron_phi: float = 0.5
    k_aileron_p: float = 0.1
    k_rudder_r: float = 0.3
    k_rudder_beta: float = 0.0
    # Elevator on the speed change from the trim, V - airspeed_trim_mps (not the speed
    # error): the trim elevator's gradient with speed, so a speed change does not make the
    # aircraft climb or dive (cruisefmu.studies.design.tuning.trim_gradient_gain).
    k_elevator_speed_change: float = 0.0
    # Output limits: the commands are clipped to the actuators' ranges (components.actuators)
    # at the autopilot's output; a compensator with integral action stops integrating while
    # its command is clipped and the error would drive it further out (anti-windup).
    elevator_cmd_min_rad: float = ELEVATOR.position_min
    elevator_cmd_max_rad: float = ELEVATOR.position_max
    throttle_cmd_min_norm: float = THROTTLE.position_min
    throttle_cmd_max_norm: float = THROTTLE.position_max

    @property
    def gamma_tf(self):
        return (
            (self.gamma_num_2, self.gamma_num_1, self.gamma_num_0),
            (self.gamma_den_2, self.gamma_den_1, self.gamma_den_0),
        )

    @property
    def speed_tf(self):
        return (self.speed_num_1, self.speed_num_0), (self.speed_den_1, self.speed_den_0)

    @cached_property
    def gain_rows(self) -> tuple:
        """K as two tuples of floats, rows (elevator, throttle), columns FEEDBACK_SIGNALS
        (computed once; the dataclass is frozen)."""
        return tuple(
            tuple(getattr(self, f"k_{u}_{y}") for y in FEEDBACK_SIGNALS)
            for u in ("elevator", "throttle")
        )

    @classmethod
    def names(cls) -> tuple:
        return tuple(f.name for f in fields(cls))


def _trim_leading_zeros(coefficients) -> list:
    values = [float(c) for c in coefficients]
    k = 0
    while k < len(values) and values[k] == 0.0:
        k += 1
    return values[k:]


def realize(num, den):
    """(A, B, C, D) of num(s)/den(s), leading zeros stripped: A an n x n list of rows,
    B and C lists of n floats, D a float."""
    num, den = _trim_leading_zeros(num), _trim_leading_zeros(den)
    if not den:
        raise ValueError("compensator denominator is all zeros")
    if len(num) > len(den):
        raise ValueError("compensator is improper (numerator degree above denominator)")
    if not num:
        num = [0.0]
    scale = den[0]
    den, num = [v / scale for v in den], [v / scale for v in num]
    num = [0.0] * (len(den) - len(num)) + num
    n, d = len(den) - 1, num[0]
    # controllable canonical form, the realization scipy.signal.tf2ss gives (a static gain
    # as one state that nothing drives)
    if n == 0:
        return [[0.0]], [0.0], [0.0], d
    a = [[-v for v in den[1:]]] + [[1.0 if j == i else 0.0 for j in range(n)] for i in range(n - 1)]
    b = [1.0] + [0.0] * (n - 1)
    return a, b, [v - d * w for v, w in zip(num[1:], den[1:])], d


def _dot(xs, ys) -> float:
    """Sum of products, left to right (not ``sum()``, whose rounding changed in Python 3.12:
    an FMU gives the same bits in every Python)."""
    total = 0.0
    for a, b in zip(xs, ys):
        total += a * b
    return total


def _matmul(x: list, y: list) -> list:
    columns = list(zip(*y))
    return [[_dot(row, col) for col in columns] for row in x]


def expm(m: list) -> list:
    """Matrix exponential of a small square matrix (a list of rows): scaling and squaring
    of an 18-term Taylor series (after scaling the norm is below 0.5, so the truncation
    is below 1e-19)."""
    size = len(m)
    norm = 0.0  # the largest absolute row sum
    for row in m:
        total = 0.0
        for v in row:
            total += abs(v)
        norm = total if total > norm else norm
    squarings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    x = [[v / 2.0**squarings for v in row] for row in m]
    result = term = [[1.0 if j == i else 0.0 for j in range(size)] for i in range(size)]
    for k in range(1, 19):
        term = [[v / k for v in row] for row in _matmul(term, x)]
        result = [[r + t for r, t in zip(rr, tr)] for rr, tr in zip(result, term)]
    for _ in range(squarings):
        result = _matmul(result, result)
    return result


def zoh(a: list, b: list, step_s: float):
    """Exact discretization for an input held over step_s: (Phi as a list of rows,
    Gamma as a list)."""
    n = len(b)
    m = [[v * step_s for v in row] + [bi * step_s] for row, bi in zip(a, b)] + [[0.0] * (n + 1)]
    e = expm(m)
    return [row[:n] for row in e[:n]], [row[n] for row in e[:n]]


class Compensator:
    """One SISO compensator with exact zero-order-hold state update.

    The state ``x`` is a list of floats and the step runs on Python floats (at most two
    states)."""

    def __init__(self, num, den):
        self.a, self.b, self.c, self.d = realize(num, den)
        trimmed = _trim_leading_zeros(den)
        self.integrating = len(trimmed) > 1 and trimmed[-1] == 0.0  # a pole at s = 0
        self.x = [0.0] * len(self.b)
        self._c = self.c
        self._step = None
        self._steps: dict = {}  # step -> (Phi, Gamma), for a master that varies its step

    def output(self, error: float) -> float:
        y = self.d * error
        for ci, xi in zip(self._c, self.x):
            y += ci * xi
        return y

    def derivative(self, error: float) -> list:
        """dx/dt = A x + B error, the continuous form that ``advance`` discretizes."""
        out = []
        for row, b in zip(self.a, self.b):
            v = b * error
            for a, xi in zip(row, self.x):
                v += a * xi
            out.append(v)
        return out

    def output_rate(self, error: float) -> float:
        """d(output)/dt through the state, the error held: C dx/dt."""
        rate = 0.0
        for ci, dxi in zip(self._c, self.derivative(error)):
            rate += ci * dxi
        return rate

    def advance(self, error: float, step_s: float) -> None:
        if self.x:
            if step_s != self._step:  # the communication step rarely changes, or
                # takes a few sizes again and again (an adaptive step: kept, at most 64)
                known = self._steps.get(step_s)
                if known is None:
                    if len(self._steps) >= 64:
                        self._steps.clear()
                    known = self._steps[step_s] = zoh(self.a, self.b, step_s)
                self._phi, self._gamma = known
                self._step = step_s
            x = self.x
            new = []
            for row, g in zip(self._phi, self._gamma):
                v = g * error
                for p, xi in zip(row, x):
                    v += p * xi
                new.append(v)
            self.x = new


class Measurements(NamedTuple):
    """The airframe outputs the law uses (SI units)."""

    airspeed_mps: float
    alpha_rad: float
    beta_rad: float
    p_radps: float
    q_radps: float
    r_radps: float
    phi_rad: float
    theta_rad: float
    flight_path_rad: float


def feedback_deviation(
    p: AutopilotParams, m: Measurements, airspeed_ref_mps: float, flight_path_ref_rad: float
) -> list:
    """dy of the law, in the order of FEEDBACK_SIGNALS."""
    gamma_trim = p.theta_trim_rad - p.alpha_trim_rad
    return [
        m.airspeed_mps - airspeed_ref_mps,
        m.alpha_rad - p.alpha_trim_rad,
        m.q_radps,
        m.theta_rad - p.theta_trim_rad - (flight_path_ref_rad - gamma_trim),
    ]


def unlimited_commands(
    p: AutopilotParams,
    m: Measurements,
    airspeed_ref_mps: float,
    flight_path_ref_rad: float,
    v_elevator: float,
    v_throttle: float,
):
    """(elevator, throttle) commands of the law before the output limits."""
    d0, d1, d2, d3 = feedback_deviation(p, m, airspeed_ref_mps, flight_path_ref_rad)
    (e0, e1, e2, e3), (t0, t1, t2, t3) = p.gain_rows
    return (
        p.elevator_trim_rad
        + v_elevator
        - (e0 * d0 + e1 * d1 + e2 * d2 + e3 * d3)
        - p.k_elevator_speed_change * (m.airspeed_mps - p.airspeed_trim_mps),
        p.throttle_trim_norm + v_throttle - (t0 * d0 + t1 * d1 + t2 * d2 + t3 * d3),
    )


def _clip(value: float, lo: float, hi: float) -> float:
    return lo if value < lo else hi if value > hi else value


def _held(value: float, lo: float, hi: float, mode: int) -> float:
    return lo if mode < 0 else hi if mode > 0 else value


def commands(
    p: AutopilotParams,
    m: Measurements,
    airspeed_ref_mps: float,
    flight_path_ref_rad: float,
    v_elevator: float,
    v_throttle: float,
    modes=None,
):
    """(elevator_cmd_rad, throttle_cmd_norm, aileron_cmd_rad, rudder_cmd_rad), the
    elevator and throttle clipped to their limits (with ``modes``, ``limit_modes``' held
    limit of each instead)."""
    elevator, throttle = unlimited_commands(
        p, m, airspeed_ref_mps, flight_path_ref_rad, v_elevator, v_throttle
    )
    if modes is None:
        elevator = _clip(elevator, p.elevator_cmd_min_rad, p.elevator_cmd_max_rad)
        throttle = _clip(throttle, p.throttle_cmd_min_norm, p.throttle_cmd_max_norm)
    else:
        elevator = _held(elevator, p.elevator_cmd_min_rad, p.elevator_cmd_max_rad, modes[0])
        throttle = _held(throttle, p.throttle_cmd_min_norm, p.throttle_cmd_max_norm, modes[1])
    return (
        elevator,
        throttle,
        -(p.k_aileron_phi * m.phi_rad + p.k_aileron_p * m.p_radps),
        -(p.k_rudder_r * m.r_radps + p.k_rudder_beta * m.beta_rad),
    )


def advance_compensators(
    p: AutopilotParams,
    m: Measurements,
    airspeed_ref_mps: float,
    flight_path_ref_rad: float,
    gamma: Compensator,
    speed: Compensator,
    step_s: float,
) -> None:
    """Advance both compensators over one step, with anti-windup by conditional integration.

    A compensator with a pole at s = 0 keeps its state when its channel's unlimited
    command is beyond a limit and the step would move it further beyond (the
    compensator's output for the same error grows in that direction). Compensators
    without integral action always advance: their state is bounded."""
    e_gamma = flight_path_ref_rad - m.flight_path_rad
    e_speed = airspeed_ref_mps - m.airspeed_mps
    raw = unlimited_commands(
        p, m, airspeed_ref_mps, flight_path_ref_rad, gamma.output(e_gamma), speed.output(e_speed)
    )
    limits = (
        (p.elevator_cmd_min_rad, p.elevator_cmd_max_rad),
        (p.throttle_cmd_min_norm, p.throttle_cmd_max_norm),
    )
    for comp, error, value, (lo, hi) in zip((gamma, speed), (e_gamma, e_speed), raw, limits):
        if comp.integrating and (value > hi or value < lo):
            before, state = comp.output(error), comp.x
            comp.advance(error, step_s)
            change = comp.output(error) - before
            if (value > hi and change > 0.0) or (value < lo and change < 0.0):
                comp.x = state
        else:
            comp.advance(error, step_s)


# --------------------------------------------------------------------- Model Exchange
# Modes: (elevator limit, throttle limit, gamma compensator frozen, speed compensator
# frozen); a limit mode is -1 (the unlimited command below its lower limit), 0 or +1, a
# frozen mode 1 while conditional integration holds the compensator (0 otherwise): the
# continuous form of ``advance_compensators``' anti-windup, held between events.
INDICATORS = (
    ("elevator_cmd_max", "the unlimited elevator command - elevator_cmd_max_rad"),
    ("elevator_cmd_min", "the unlimited elevator command - elevator_cmd_min_rad"),
    (
        "gamma_windup",
        "beyond an elevator limit: d/dt of the gamma compensator's output through "
        "its state (its sign freezes an integrating compensator); else 1",
    ),
    ("throttle_cmd_max", "the unlimited throttle command - throttle_cmd_max_norm"),
    ("throttle_cmd_min", "the unlimited throttle command - throttle_cmd_min_norm"),
    (
        "speed_windup",
        "beyond a throttle limit: d/dt of the speed compensator's output through its state; else 1",
    ),
)  # (name, expression)


def _channels(
    p: AutopilotParams,
    m: Measurements,
    airspeed_ref_mps: float,
    flight_path_ref_rad: float,
    gamma: Compensator,
    speed: Compensator,
):
    """((compensator, error, unlimited command, lo, hi) of the elevator and the throttle."""
    e_gamma = flight_path_ref_rad - m.flight_path_rad
    e_speed = airspeed_ref_mps - m.airspeed_mps
    raw = unlimited_commands(
        p, m, airspeed_ref_mps, flight_path_ref_rad, gamma.output(e_gamma), speed.output(e_speed)
    )
    return (
        (gamma, e_gamma, raw[0], p.elevator_cmd_min_rad, p.elevator_cmd_max_rad),
        (speed, e_speed, raw[1], p.throttle_cmd_min_norm, p.throttle_cmd_max_norm),
    )


def limit_modes(
    p: AutopilotParams,
    m: Measurements,
    airspeed_ref_mps: float,
    flight_path_ref_rad: float,
    gamma: Compensator,
    speed: Compensator,
) -> tuple:
    """The modes at this point: each command's limit, and each integrating compensator
    frozen where its command is beyond a limit and its state would drive it further out
    (C dx/dt of the same sign as the excess: ``advance_compensators``' test, per unit time)."""
    limits, frozen = [], []
    for comp, error, value, lo, hi in _channels(
        p, m, airspeed_ref_mps, flight_path_ref_rad, gamma, speed
    ):
        mode = -1 if value < lo else 1 if value > hi else 0
        rate = comp.output_rate(error) if comp.integrating and mode else 0.0
        limits.append(mode)
        frozen.append(1 if (mode > 0 and rate > 0.0) or (mode < 0 and rate < 0.0) else 0)
    return (limits[0], limits[1], frozen[0], frozen[1])


def compensator_derivatives(
    p: AutopilotParams,
    m: Measurements,
    airspeed_ref_mps: float,
    flight_path_ref_rad: float,
    gamma: Compensator,
    speed: Compensator,
    modes,
) -> tuple:
    """(dx/dt of the gamma compensator, of the speed compensator) for the held modes: zero
    while a compensator is frozen."""
    out = []
    for (comp, error, _, _, _), frozen in zip(
        _channels(p, m, airspeed_ref_mps, flight_path_ref_rad, gamma, speed), modes[2:]
    ):
        out.append([0.0] * len(comp.x) if frozen else comp.derivative(error))
    return tuple(out)


def limit_indicators(
    p: AutopilotParams,
    m: Measurements,
    airspeed_ref_mps: float,
    flight_path_ref_rad: float,
    gamma: Compensator,
    speed: Compensator,
    modes,
) -> list:
    """Three event indicators per channel (INDICATORS), smooth while the modes are held:
    unlimited command - upper limit, - lower limit, and the anti-windup switch C dx/dt
    while the command is beyond a limit (1 within the limits or without integral action,
    where the switch cannot act)."""
    out: list[float] = []
    for (comp, error, value, lo, hi), mode in zip(
        _channels(p, m, airspeed_ref_mps, flight_path_ref_rad, gamma, speed), modes[:2]
    ):
        out += (
            value - hi,
            value - lo,
            comp.output_rate(error) if comp.integrating and mode else 1.0,
        )
    return out
