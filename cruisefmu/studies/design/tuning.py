"""The tuned knobs and the autopilot they give (paper section IV, Eqs 32-38): the
longitudinal model in measured coordinates, the LQR gains K, and the Autopilot FMU's
parameters (``components.autopilot.AutopilotParams``) of a ``Tuning``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import control
import numpy as np

from cruisefmu_components.autopilot import AutopilotParams

from ...flight.linearize import LinearModel
from ...flight.trim import TrimPoint

# Eq. 38 as decoded (MODEL.md section 5), normalized: zeros and poles kept, gains tuned.
GAMMA_ZEROS = (2.1 / 22.5506, 1.339 / 22.5506)  # s^2 + b1 s + b0
GAMMA_POLE = 10.0
SPEED_ZERO = 6.7697 / 1.3
SPEED_POLE = 8.0


@dataclass(frozen=True)
class Tuning:
    """The tuned knobs; all gains of the autopilot follow from them."""

    gamma_gain: float = -2.0  # k_g, rad elevator per rad gamma error (negative: nose-up is -de)
    speed_gain: float = 0.5  # k_V, throttle per m/s error
    weight_speed: float = 0.3  # H row weight of V in Q = H^T H
    weight_gamma: float = 3.0  # H row weight of gamma
    gamma_b1: float = GAMMA_ZEROS[0]  # Tf_gamma numerator s^2 + b1 s + b0
    gamma_b0: float = GAMMA_ZEROS[1]
    # factor on the LQR's speed-error-to-elevator gain K_e,V: 0 (the design's choice)
    # decouples the speed error from the elevator, so a speed step does not pitch the nose
    # down to gain speed; the elevator follows the speed change instead (trim_gradient_gain)
    speed_elevator_factor: float = 0.0


def longitudinal_measured(model: LinearModel, point: TrimPoint):
    """(A, B) of the longitudinal model in y = [V, alpha, q, theta], inputs [de, dt]."""
    sub = model.subset(
        ("u_mps", "w_mps", "q_radps", "theta_rad"), ("elevator_rad", "throttle_norm")
    )
    u0 = point.airspeed_mps * math.cos(point.alpha_rad)
    w0 = point.airspeed_mps * math.sin(point.alpha_rad)
    v = point.airspeed_mps
    T = np.array(
        [[u0 / v, w0 / v, 0, 0], [-w0 / v**2, u0 / v**2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    )
    Ti = np.linalg.inv(T)
    return T @ sub.A @ Ti, T @ sub.B


def lqr_gains(A, B, tuning: Tuning) -> np.ndarray:
    """Eqs 32-37: K = R^-1 B^T P with Q = H^T H, R = I; returns 2x4 (rows de, dt)."""
    H = np.array(
        [[tuning.weight_speed, 0, 0, 0], [0, -tuning.weight_gamma, 0, tuning.weight_gamma]]
    )
    K, _, _ = control.lqr(A, B, H.T @ H + 1e-9 * np.eye(4), np.eye(2))
    return np.asarray(K)


def trim_gradient(A, B) -> np.ndarray:
    """d[alpha, elevator, throttle]/dV of level steady flight, from the linear model in
    measured coordinates: A [dV, da, 0, da] + B [de, dt] = 0 (V', alpha', q' rows) with dV = 1."""
    M = np.column_stack([A[:3, 1] + A[:3, 3], B[:3, 0], B[:3, 1]])
    return np.linalg.solve(M, -A[:3, 0])


def trim_gradient_gain(A, B, K) -> float:
    """k_elevator_speed_change: the elevator that holds level flight at the new speed, with
    what the state feedback on alpha and theta already gives for the trim's alpha change.
    elevator -= k (V - V0) must add d(elevator)/dV + (K_alpha + K_theta) d(alpha)/dV per m/s."""
    d_alpha, d_elevator, _ = trim_gradient(A, B)
    return -float(d_elevator + (K[0, 1] + K[0, 3]) * d_alpha)


def autopilot_params(point: TrimPoint, K: np.ndarray, tuning: Tuning, A, B) -> AutopilotParams:
    """The Autopilot FMU's parameters: the trim, the state feedback K (the elevator's
    speed-error gain scaled by ``speed_elevator_factor``), the elevator's speed-change gain
    from the linear model (A, B), and the Eq. 38 compensators of the tuning."""
    b1, b0 = tuning.gamma_b1, tuning.gamma_b0
    kg, kv = tuning.gamma_gain, tuning.speed_gain
    gains = {
        f"k_{u}_{y}": float(K[i, j])
        for i, u in enumerate(("elevator", "throttle"))
        for j, y in enumerate(("airspeed", "alpha", "q", "theta"))
    }
    gains["k_elevator_airspeed"] *= tuning.speed_elevator_factor
    gains["k_elevator_speed_change"] = trim_gradient_gain(A, B, K)
    return replace(
        AutopilotParams(),
        airspeed_trim_mps=point.airspeed_mps,
        alpha_trim_rad=point.alpha_rad,
        theta_trim_rad=point.theta_rad,
        elevator_trim_rad=point.elevator_rad,
        throttle_trim_norm=point.throttle_norm,
        gamma_num_2=kg,
        gamma_num_1=kg * b1,
        gamma_num_0=kg * b0,
        gamma_den_2=1.0,
        gamma_den_1=GAMMA_POLE,
        gamma_den_0=0.0,
        speed_num_1=kv,
        speed_num_0=kv * SPEED_ZERO,
        speed_den_1=1.0,
        speed_den_0=SPEED_POLE,
        **gains,
    )
