"""Steady wings-level trim (Eqs 25-26): straight and level, climb or descent."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import root

from components import airframe as af
from components.atmosphere import check_altitude

from .plant import Aircraft


from .errors import UserError


class TrimError(UserError):
    """No steady flight exists for the requested condition."""


@dataclass(frozen=True)
class TrimPoint:
    airspeed_mps: float
    altitude_m: float
    flight_path_rad: float
    alpha_rad: float
    theta_rad: float
    elevator_rad: float
    throttle_norm: float
    thrust_N: float
    residual: float

    def state(self) -> np.ndarray:
        return af.state_from_flight(self.airspeed_mps, self.alpha_rad, self.theta_rad,
                                    self.altitude_m)

    def inputs(self) -> np.ndarray:
        return np.array([self.throttle_norm, self.elevator_rad, 0.0, 0.0])

    def as_dict(self) -> dict:
        return asdict(self)


def trim(aircraft: Aircraft, airspeed_mps: float, altitude_m: float,
         flight_path_rad: float = 0.0) -> TrimPoint:
    """Solve u' = w' = q' = 0 for (alpha, elevator, throttle) with theta = alpha + gamma.

    Raises TrimError if the throttle needed lies outside 0..1 or no solution is found.
    """
    if not (math.isfinite(airspeed_mps) and airspeed_mps > 0.0):
        raise TrimError(f"speed {airspeed_mps!r} m/s must be a finite number > 0")
    check_altitude(altitude_m)
    if not abs(flight_path_rad) < math.pi / 4:
        raise TrimError(f"flight-path angle {math.degrees(flight_path_rad):g} deg is outside +-45 deg")

    def state(alpha: float) -> np.ndarray:
        return af.state_from_flight(airspeed_mps, alpha, alpha + flight_path_rad, altitude_m)

    full_thrust = aircraft.thrust_N(state(0.0), 1.0)
    if full_thrust <= 0.0:
        raise TrimError(f"the engine gives no thrust at {airspeed_mps:g} m/s, {altitude_m:g} m")

    def residual(z: np.ndarray) -> np.ndarray:
        alpha, elevator, throttle = z
        dx = af.derivatives(state(alpha), throttle * full_thrust, elevator, 0.0, 0.0,
                            aircraft.airframe)
        return np.array([dx[af.U], dx[af.W], dx[af.Q]])

    sol = root(residual, np.array([0.02, -0.05, 0.5]), method="hybr", options={"xtol": 1e-13})
    alpha, elevator, throttle = sol.x
    res = float(np.max(np.abs(residual(sol.x))))
    if res > 1e-8 or abs(alpha) > 0.35:
        reason = " ".join(str(sol.message).split())
        raise TrimError(f"no trim at {airspeed_mps:g} m/s, {altitude_m:g} m: {reason}")
    if throttle > 1.0:
        raise TrimError(
            f"power is insufficient for {airspeed_mps:g} m/s at {altitude_m:g} m, "
            f"gamma {math.degrees(flight_path_rad):g} deg: throttle would be {throttle:.3f} (> 1)")
    if throttle < 0.0:
        raise TrimError(
            f"no trim at {airspeed_mps:g} m/s, {altitude_m:g} m, gamma "
            f"{math.degrees(flight_path_rad):g} deg: throttle would be {throttle:.3f} (< 0)")
    return TrimPoint(airspeed_mps, altitude_m, flight_path_rad, float(alpha),
                     float(alpha + flight_path_rad), float(elevator), float(throttle),
                     float(throttle * full_thrust), res)
