"""ISA (ISO 2533) from -2 km to 84.852 km, with the paper's constants (Eq. 21) in the troposphere.

Layers (base altitude, temperature gradient), as the standard defines them:

    -2 000 m  -6.5 K/km   troposphere (Eq. 21, the paper's T0, a, p0, R, exponent 5.2561)
    11 000 m   0          tropopause (isothermal, 216.65 K)
    20 000 m  +1.0 K/km   stratosphere
    32 000 m  +2.8 K/km
    47 000 m   0          stratopause
    51 000 m  -2.8 K/km   mesosphere
    71 000 m  -2.0 K/km   up to 84 852 m

Below 11 km the formulas are exactly Eq. 21 (the troposphere formula continued below sea
level, as the standard does down to -2 km). Above, each layer starts from the temperature and
pressure at the top of the one below (continuous T, p, rho) and its pressure is hydrostatic,
dp/dH = -g p / (R_h T), with the gas constant R_h = g / (5.2561 |a|) = 287.04 J/(kg K) that the
paper's exponent implies (so dp/dH is continuous at 11 km too); the density is p / (R T) with
the paper's R = 287.3, as in Eq. 21. The altitude is taken as geopotential (below 20 km it
differs from the geometric altitude by less than 0.32 %, which the paper ignores too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

T0_K = 288.15  # sea-level temperature
LAPSE_RATE_KPM = -6.5e-3  # temperature gradient a (the paper's "km^-1" is K/m)
R_JPKGK = 287.3  # gas constant as printed in the paper
P0_PA = 101300.0  # sea-level pressure as printed in the paper
PRESSURE_EXPONENT = 5.2561
G_MPS2 = 9.80665  # not stated in the paper; standard gravity
R_HYDROSTATIC_JPKGK = G_MPS2 / (PRESSURE_EXPONENT * -LAPSE_RATE_KPM)  # 287.04: the exponent's R
ALTITUDE_MIN_M = -2000.0  # the standard's lower end
TROPOPAUSE_M = 11000.0
ALTITUDE_MAX_M = 84852.0  # top of the standard's last layer (geopotential)
# base altitude (m) and temperature gradient (K/m) of each layer above the troposphere
UPPER_LAYERS = (
    (11000.0, 0.0),
    (20000.0, 1.0e-3),
    (32000.0, 2.8e-3),
    (47000.0, 0.0),
    (51000.0, -2.8e-3),
    (71000.0, -2.0e-3),
)


class AtmosphereRangeError(ValueError):
    """Altitude outside the atmosphere model (-2 km .. 84.852 km), or outside a narrower
    range a model using it accepts."""


@dataclass(frozen=True)
class AtmosphereState:
    temperature_K: float
    pressure_Pa: float
    density_kgpm3: float


def check_altitude(
    altitude_m: float,
    low_m: float = ALTITUDE_MIN_M,
    high_m: float = ALTITUDE_MAX_M,
    model: str = "the ISA atmosphere model",
) -> None:
    """Raise AtmosphereRangeError unless low_m <= altitude_m <= high_m (and finite)."""
    if not (low_m <= altitude_m <= high_m):
        raise AtmosphereRangeError(
            f"altitude_m={float(altitude_m)!r} is outside {model} "
            f"(expected {low_m:g}..{high_m:g} m)"
        )


def _troposphere(altitude_m: float) -> tuple[float, float]:
    ratio = 1.0 + LAPSE_RATE_KPM * altitude_m / T0_K
    return T0_K * ratio, P0_PA * ratio**PRESSURE_EXPONENT


def _layer_bases() -> list[tuple[float, float, float, float]]:
    """(base altitude, gradient, base temperature, base pressure) of each upper layer."""
    t, p = _troposphere(TROPOPAUSE_M)
    bases = []
    for k, (h0, lapse) in enumerate(UPPER_LAYERS):
        bases.append((h0, lapse, t, p))
        top = UPPER_LAYERS[k + 1][0] if k + 1 < len(UPPER_LAYERS) else ALTITUDE_MAX_M
        t, p = _layer(top, h0, lapse, t, p)
    return bases


def _layer(h: float, h0: float, lapse: float, t0: float, p0: float) -> tuple[float, float]:
    if lapse == 0.0:
        return t0, p0 * math.exp(-G_MPS2 * (h - h0) / (R_HYDROSTATIC_JPKGK * t0))
    t = t0 + lapse * (h - h0)
    return t, p0 * (t / t0) ** (-G_MPS2 / (R_HYDROSTATIC_JPKGK * lapse))


_BASES = _layer_bases()


def temperature_and_pressure(altitude_m: float) -> tuple[float, float]:
    """(T in K, p in Pa) at altitude_m; AtmosphereRangeError outside -2 km .. 84.852 km."""
    if ALTITUDE_MIN_M <= altitude_m <= TROPOPAUSE_M:
        return _troposphere(altitude_m)
    check_altitude(altitude_m)
    for h0, lapse, t0, p0 in reversed(_BASES):
        if altitude_m >= h0:
            return _layer(altitude_m, h0, lapse, t0, p0)
    raise AssertionError("unreachable: the layers cover the range")  # pragma: no cover


def isa(altitude_m: float) -> AtmosphereState:
    """Eq. 21 in the troposphere, T = T0(1 + aH/T0), p = p0(1 + aH/T0)^5.2561, rho = p/(R T);
    the standard's upper layers above 11 km."""
    temperature, pressure = temperature_and_pressure(altitude_m)
    return AtmosphereState(temperature, pressure, pressure / (R_JPKGK * temperature))


def density(altitude_m: float) -> float:
    """Air density in kg/m^3 at altitude_m (Eq. 21 below 11 km)."""
    if ALTITUDE_MIN_M <= altitude_m <= TROPOPAUSE_M:  # the hot path: one power
        ratio = 1.0 + LAPSE_RATE_KPM * altitude_m / T0_K
        return P0_PA * ratio ** (PRESSURE_EXPONENT - 1.0) / (R_JPKGK * T0_K)
    temperature, pressure = temperature_and_pressure(altitude_m)
    return pressure / (R_JPKGK * temperature)


SEA_LEVEL_DENSITY_KGPM3 = density(0.0)


def density_ratio(altitude_m: float) -> float:
    """sigma = rho(H) / rho(0)."""
    return density(altitude_m) / SEA_LEVEL_DENSITY_KGPM3


def power_altitude_factor(altitude_m: float) -> float:
    """Eq. 4 (von Mises): phi = (sigma - 0.15)/0.85, and 0 where sigma < 0.15 (above about
    15.2 km the friction power would exceed the indicated power: the engine gives nothing)."""
    phi = (density_ratio(altitude_m) - 0.15) / 0.85
    return phi if phi > 0.0 else 0.0
