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
The compensator states are advanced exactly for inputs held over a step (zero-order hold).
The same realization feeds the design tools (``cruisefmu.design``).
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cached_property
from typing import NamedTuple

import numpy as np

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
    # aircraft climb or dive (cruisefmu.studies.design.trim_gradient_gain).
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
        return ((self.gamma_num_2, self.gamma_num_1, self.gamma_num_0),
                (self.gamma_den_2, self.gamma_den_1, self.gamma_den_0))

    @property
    def speed_tf(self):
        return (self.speed_num_1, self.speed_num_0), (self.speed_den_1, self.speed_den_0)

    def gains(self) -> np.ndarray:
        """K as a 2x4 array: rows (elevator, throttle), columns FEEDBACK_SIGNALS."""
        return np.array(self.gain_rows)

    @cached_property
    def gain_rows(self) -> tuple:
        """K as two tuples of floats (computed once; the dataclass is frozen)."""
        return tuple(tuple(getattr(self, f"k_{u}_{y}") for y in FEEDBACK_SIGNALS)
                     for u in ("elevator", "throttle"))

    @classmethod
    def names(cls) -> tuple:
        return tuple(f.name for f in fields(cls))


def realize(num, den):
    """(A, B, C, D) of num(s)/den(s), leading zeros stripped; D is a scalar."""
    num, den = np.trim_zeros(np.asarray(num, float), "f"), np.trim_zeros(np.asarray(den, float), "f")
    if den.size == 0:
        raise ValueError("compensator denominator is all zeros")
    if num.size > den.size:
        raise ValueError("compensator is improper (numerator degree above denominator)")
    if num.size == 0:
        num = np.zeros(1)
    scale = den[0]
    den, num = den / scale, num / scale
    num = np.concatenate([np.zeros(den.size - num.size), num])
    n, d = den.size - 1, float(num[0])
    # controllable canonical form, the realization scipy.signal.tf2ss gives (a static gain
    # as one state that nothing drives); written here so the FMU needs no scipy.signal,
    # whose import costs about 0.5 s
    if n == 0:
        return np.zeros((1, 1)), np.zeros(1), np.zeros(1), d
    a = np.zeros((n, n))
    a[0, :] = -den[1:]
    a[1:, :-1] = np.eye(n - 1)
    b = np.zeros(n)
    b[0] = 1.0
    return a, b, num[1:] - d * den[1:], d


def expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small matrix: scaling and squaring of an 18-term Taylor
    series (after scaling the norm is below 0.5, so the truncation is below 1e-19)."""
    norm = float(np.max(np.sum(np.abs(m), axis=1))) if m.size else 0.0
    squarings = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    x = m / 2.0 ** squarings
    result = term = np.eye(m.shape[0])
    for k in range(1, 19):
        term = term @ x / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def zoh(a: np.ndarray, b: np.ndarray, step_s: float):
    """Exact discretization for an input held over step_s: (Phi, Gamma)."""
    n = len(b)
    m = np.zeros((n + 1, n + 1))
    m[:n, :n], m[:n, n] = a * step_s, b * step_s
    e = expm(m)
    return e[:n, :n], e[:n, n]


class Compensator:
    """One SISO compensator with exact zero-order-hold state update.

    The state ``x`` is a list of floats and the step runs on Python floats: the
    compensators have at most two states, too few for numpy to pay off."""

    def __init__(self, num, den):
        self.a, self.b, self.c, self.d = realize(num, den)
        trimmed = np.trim_zeros(np.asarray(den, float), "f")
        self.integrating = trimmed.size > 1 and trimmed[-1] == 0.0   # a pole at s = 0
        self.x = [0.0] * len(self.b)
        self._c = self.c.tolist()
        self._step = None

    def output(self, error: float) -> float:
        y = self.d * error
        for ci, xi in zip(self._c, self.x):
            y += ci * xi
        return y

    def advance(self, error: float, step_s: float) -> None:
        if self.x:
            if step_s != self._step:  # the communication step rarely changes
                phi, gamma = zoh(self.a, self.b, step_s)
                self._phi, self._gamma, self._step = phi.tolist(), gamma.tolist(), step_s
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


def feedback_deviation(p: AutopilotParams, m: Measurements, airspeed_ref_mps: float,
                       flight_path_ref_rad: float) -> list:
    """dy of the law, in the order of FEEDBACK_SIGNALS."""
    gamma_trim = p.theta_trim_rad - p.alpha_trim_rad
    return [m.airspeed_mps - airspeed_ref_mps, m.alpha_rad - p.alpha_trim_rad,
            m.q_radps, m.theta_rad - p.theta_trim_rad - (flight_path_ref_rad - gamma_trim)]


def unlimited_commands(p: AutopilotParams, m: Measurements, airspeed_ref_mps: float,
                       flight_path_ref_rad: float, v_elevator: float, v_throttle: float):
    """(elevator, throttle) commands of the law before the output limits."""
    d0, d1, d2, d3 = feedback_deviation(p, m, airspeed_ref_mps, flight_path_ref_rad)
    (e0, e1, e2, e3), (t0, t1, t2, t3) = p.gain_rows
    return (p.elevator_trim_rad + v_elevator - (e0 * d0 + e1 * d1 + e2 * d2 + e3 * d3)
            - p.k_elevator_speed_change * (m.airspeed_mps - p.airspeed_trim_mps),
            p.throttle_trim_norm + v_throttle - (t0 * d0 + t1 * d1 + t2 * d2 + t3 * d3))


def _clip(value: float, lo: float, hi: float) -> float:
    return lo if value < lo else hi if value > hi else value


def commands(p: AutopilotParams, m: Measurements, airspeed_ref_mps: float,
             flight_path_ref_rad: float, v_elevator: float, v_throttle: float):
    """(elevator_cmd_rad, throttle_cmd_norm, aileron_cmd_rad, rudder_cmd_rad), the
    elevator and throttle clipped to their limits."""
    elevator, throttle = unlimited_commands(p, m, airspeed_ref_mps, flight_path_ref_rad,
                                            v_elevator, v_throttle)
    return (_clip(elevator, p.elevator_cmd_min_rad, p.elevator_cmd_max_rad),
            _clip(throttle, p.throttle_cmd_min_norm, p.throttle_cmd_max_norm),
            -(p.k_aileron_phi * m.phi_rad + p.k_aileron_p * m.p_radps),
            -(p.k_rudder_r * m.r_radps + p.k_rudder_beta * m.beta_rad))


def advance_compensators(p: AutopilotParams, m: Measurements, airspeed_ref_mps: float,
                         flight_path_ref_rad: float, gamma: Compensator, speed: Compensator,
                         step_s: float) -> None:
    """Advance both compensators over one step, with anti-windup by conditional integration.

    A compensator with a pole at s = 0 keeps its state when its channel's unlimited
    command is beyond a limit and the step would move it further beyond (the
    compensator's output for the same error grows in that direction). Compensators
    without integral action always advance: their state is bounded."""
    e_gamma = flight_path_ref_rad - m.flight_path_rad
    e_speed = airspeed_ref_mps - m.airspeed_mps
    raw = unlimited_commands(p, m, airspeed_ref_mps, flight_path_ref_rad, gamma.output(e_gamma),
                             speed.output(e_speed))
    limits = ((p.elevator_cmd_min_rad, p.elevator_cmd_max_rad),
              (p.throttle_cmd_min_norm, p.throttle_cmd_max_norm))
    for comp, error, value, (lo, hi) in zip((gamma, speed), (e_gamma, e_speed), raw, limits):
        if comp.integrating and (value > hi or value < lo):
            before, state = comp.output(error), comp.x
            comp.advance(error, step_s)
            change = comp.output(error) - before
            if (value > hi and change > 0.0) or (value < lo and change < 0.0):
                comp.x = state
        else:
            comp.advance(error, step_s)
