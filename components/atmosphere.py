"""ISA troposphere with the paper's constants (Eq. 21), valid 0..11 km."""
from __future__ import annotations

from dataclasses import dataclass

T0_K = 288.15            # sea-level temperature
LAPSE_RATE_KPM = -6.5e-3  # temperature gradient a (the paper's "km^-1" is K/m)
R_JPKGK = 287.3          # gas constant as printed in the paper
P0_PA = 101300.0         # sea-level pressure as printed in the paper
PRESSURE_EXPONENT = 5.2561
G_MPS2 = 9.80665         # not stated in the paper; standard gravity
ALTITUDE_MIN_M = 0.0
ALTITUDE_MAX_M = 11000.0


class AtmosphereRangeError(ValueError):
    """Altitude outside the troposphere model (0..11 km)."""


@dataclass(frozen=True)
class AtmosphereState:
    temperature_K: float
    pressure_Pa: float
    density_kgpm3: float


def check_altitude(altitude_m: float) -> None:
    """Raise AtmosphereRangeError unless 0 <= altitude_m <= 11000 and finite."""
    if not (ALTITUDE_MIN_M <= altitude_m <= ALTITUDE_MAX_M):
        raise AtmosphereRangeError(
            f"altitude_m={float(altitude_m)!r} is outside the ISA troposphere model "
            f"(expected {ALTITUDE_MIN_M:g}..{ALTITUDE_MAX_M:g} m)")


def isa(altitude_m: float) -> AtmosphereState:
    """Eq. 21: T = T0(1 + aH/T0), p = p0(1 + aH/T0)^5.2561, rho = p/(R T)."""
    check_altitude(altitude_m)
    ratio = 1.0 + LAPSE_RATE_KPM * altitude_m / T0_K
    temperature = T0_K * ratio
    pressure = P0_PA * ratio ** PRESSURE_EXPONENT
    return AtmosphereState(temperature, pressure, pressure / (R_JPKGK * temperature))


def density(altitude_m: float) -> float:
    """Air density in kg/m^3 at altitude_m (Eq. 21)."""
    check_altitude(altitude_m)
    ratio = 1.0 + LAPSE_RATE_KPM * altitude_m / T0_K
    return P0_PA * ratio ** (PRESSURE_EXPONENT - 1.0) / (R_JPKGK * T0_K)


SEA_LEVEL_DENSITY_KGPM3 = density(0.0)


def density_ratio(altitude_m: float) -> float:
    """sigma = rho(H) / rho(0)."""
    return density(altitude_m) / SEA_LEVEL_DENSITY_KGPM3


def power_altitude_factor(altitude_m: float) -> float:
    """Eq. 4 (von Mises): phi = (sigma - 0.15) / 0.85."""
    return (density_ratio(altitude_m) - 0.15) / 0.85


