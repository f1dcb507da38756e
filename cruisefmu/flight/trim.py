"""Steady wings-level trim (Eqs 25-26): straight and level, climb or descent."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from cruisefmu_components import airframe as af
from cruisefmu_components.atmosphere import ALTITUDE_MAX_M, ALTITUDE_MIN_M, density
from cruisefmu_components.engines import ENGINE_ALTITUDE_MAX_M, ENGINE_ALTITUDE_MIN_M

from ..errors import UserError
from . import arrays
from .solve import newton

if TYPE_CHECKING:  # the plant imports python-control; a trimmed run never needs it
    from .plant import Aircraft


ALPHA_LIMIT_RAD = 0.35  # the linear aerodynamic model's range, about +-20 deg


class TrimError(UserError):
    """No steady flight exists for the requested condition. ``quantity`` names what limits
    it: ``speed``, ``altitude``, ``power``, ``angle of attack`` or ``flight-path angle``,
    and the message (``reason``) names it; ``where`` (the file and keys) goes first."""

    def __init__(self, quantity: str, message: str, where: str = ""):
        self.quantity, self.reason, self.where = quantity, message, where
        super().__init__(f"{where}: no steady flight: {message}" if where else message)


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

    def __post_init__(self):  # Python floats: numpy scalars would slow every later step ~2x
        for name, value in asdict(self).items():
            object.__setattr__(self, name, float(value))

    def state(self) -> np.ndarray:
        return arrays.state_from_flight(
            self.airspeed_mps, self.alpha_rad, self.theta_rad, self.altitude_m
        )

    def inputs(self) -> np.ndarray:
        return np.array([self.throttle_norm, self.elevator_rad, 0.0, 0.0])

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class AirframeTrim:
    """Trim of the airframe alone: the thrust it needs instead of a throttle."""

    alpha_rad: float
    elevator_rad: float
    thrust_N: float
    residual: float


def check_altitude_range(altitude_m: float, low_m: float, high_m: float, what: str) -> None:
    """TrimError (quantity altitude) unless low_m <= altitude_m <= high_m."""
    if not math.isfinite(altitude_m):
        raise TrimError("altitude", f"altitude {altitude_m!r} m: expected a finite altitude")
    if altitude_m > high_m:
        raise TrimError(
            "altitude", f"altitude {altitude_m:g} m is above {what}, which end at {high_m:g} m"
        )
    if altitude_m < low_m:
        raise TrimError(
            "altitude", f"altitude {altitude_m:g} m is below {what}, which start at {low_m:g} m"
        )


def check_speed(airspeed_mps: float) -> None:
    """TrimError (quantity speed) unless airspeed_mps is a finite speed > 0."""
    if not (math.isfinite(airspeed_mps) and airspeed_mps > 0.0):
        raise TrimError("speed", f"speed {airspeed_mps!r} m/s: expected a finite speed > 0")


def _check_condition(airspeed_mps: float, altitude_m: float, flight_path_rad: float) -> None:
    check_speed(airspeed_mps)
    check_altitude_range(altitude_m, ALTITUDE_MIN_M, ALTITUDE_MAX_M, "the atmosphere model")
    if not abs(flight_path_rad) < math.pi / 4:
        raise TrimError(
            "flight-path angle",
            f"flight-path angle {math.degrees(flight_path_rad):g} deg is outside +-45 deg",
        )


def _slowest_speed(params: af.AirframeParams, altitude_m: float, flight_path_rad: float) -> float:
    """About the lowest speed that trims within the angle-of-attack limit at this altitude:
    lift = weight at the largest CL of the linear model (thrust's share neglected)."""
    a = params.aero
    cl_max = a.CL0 + a.CL_alpha * ALPHA_LIMIT_RAD
    weight = params.mass_kg * params.gravity_mps2 * math.cos(flight_path_rad)
    return math.sqrt(2.0 * weight / (density(altitude_m) * params.wing_area_m2 * cl_max))


def trim_airframe(
    params: af.AirframeParams, airspeed_mps: float, altitude_m: float, flight_path_rad: float = 0.0
) -> AirframeTrim:
    """Solve u' = w' = q' = 0 (Eq. 25) for (alpha, elevator, thrust), theta = alpha + gamma."""
    _check_condition(airspeed_mps, altitude_m, flight_path_rad)

    def residual(z: np.ndarray) -> np.ndarray:
        alpha, elevator, thrust = z.tolist()
        x = arrays.state_from_flight(airspeed_mps, alpha, alpha + flight_path_rad, altitude_m)
        dx = arrays.derivatives(x, thrust, elevator, 0.0, 0.0, params)
        return np.array([dx[af.U], dx[af.W], dx[af.Q]])

    weight_N = params.mass_kg * params.gravity_mps2
    sol = newton(residual, [0.02, -0.05, 0.05 * weight_N], typical=[0.1, 0.1, 0.1 * weight_N])
    alpha = float(sol.x[0])
    if abs(alpha) > ALPHA_LIMIT_RAD and sol.residual <= 1e-8:
        slowest = _slowest_speed(params, altitude_m, flight_path_rad)
        raise TrimError(
            "speed",
            f"speed {airspeed_mps:g} m/s is too slow at {altitude_m:g} m: "
            f"the angle of attack would be {math.degrees(alpha):.1f} deg, beyond the "
            f"+-{math.degrees(ALPHA_LIMIT_RAD):.0f} deg of the linear aerodynamic model"
            + (f" (about {slowest:.0f} m/s or more trims there)" if slowest > airspeed_mps else ""),
        )
    if sol.residual > 1e-8 or abs(alpha) > ALPHA_LIMIT_RAD:
        raise TrimError(
            "angle of attack",
            f"angle of attack: no solution within the linear "
            f"aerodynamic model at {airspeed_mps:g} m/s, {altitude_m:g} m "
            f"({sol.message})",
        )
    return AirframeTrim(alpha, float(sol.x[1]), float(sol.x[2]), sol.residual)


def throttle_for_thrust(
    thrust_N: float,
    full_thrust_N: float,
    airspeed_mps: float,
    altitude_m: float,
    flight_path_rad: float,
) -> float:
    """Throttle giving thrust_N when thrust is linear in throttle (Eq. 24); 0..1 or TrimError."""
    if full_thrust_N <= 0.0:
        raise TrimError(
            "power", f"power: the engine gives no thrust at {airspeed_mps:g} m/s, {altitude_m:g} m"
        )
    throttle = thrust_N / full_thrust_N
    condition = (
        f"{airspeed_mps:g} m/s at {altitude_m:g} m, gamma {math.degrees(flight_path_rad):g} deg"
    )
    if throttle > 1.0:
        raise TrimError(
            "power",
            f"power is insufficient for {condition}: throttle would be {throttle:.3f} (> 1)",
        )
    if throttle < 0.0:
        raise TrimError(
            "power",
            f"power: no trim at {condition}: throttle would be "
            f"{throttle:.3f} (< 0, the flight needs less than no thrust)",
        )
    return throttle


def trim(
    aircraft: Aircraft, airspeed_mps: float, altitude_m: float, flight_path_rad: float = 0.0
) -> TrimPoint:
    """Steady wings-level flight at the given speed, altitude and flight-path angle.

    Raises TrimError if the altitude is outside the engine data, the throttle needed lies
    outside 0..1 or no solution is found.
    """
    check_speed(airspeed_mps)  # then the engine's range, before the airframe's
    check_altitude_range(
        altitude_m, ENGINE_ALTITUDE_MIN_M, ENGINE_ALTITUDE_MAX_M, "the engine data"
    )
    a = trim_airframe(aircraft.airframe, airspeed_mps, altitude_m, flight_path_rad)
    x = arrays.state_from_flight(
        airspeed_mps, a.alpha_rad, a.alpha_rad + flight_path_rad, altitude_m
    )
    throttle = throttle_for_thrust(
        a.thrust_N, aircraft.thrust_N(x, 1.0), airspeed_mps, altitude_m, flight_path_rad
    )
    return TrimPoint(
        airspeed_mps,
        altitude_m,
        flight_path_rad,
        a.alpha_rad,
        a.alpha_rad + flight_path_rad,
        a.elevator_rad,
        throttle,
        a.thrust_N,
        a.residual,
    )
