"""Piston engine + fixed-pitch propeller models (paper section II).

Both models share one interface, ``evaluate(throttle_norm, airspeed_mps,
altitude_m) -> EngineOutput``, so either can be swapped for the other.

* ``SimpleEngine``: Eqs 1, 2, 24 with constant propeller efficiency and the
  power-altitude factor of Eq. 4.
* ``ComplexEngine``: Eqs 3-11, engine table + propeller chart, power
  available P_av(V) rebuilt for the current altitude.

Low-speed rule (both models): thrust T = throttle * P_av(V) / V is singular
at V = 0, so below ``min_airspeed_mps`` the thrust is held at its value at
that speed (a finite static thrust); negative or non-finite airspeed raises.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .atmosphere import ALTITUDE_MIN_M, TROPOPAUSE_M, check_altitude, density, power_altitude_factor

HP_W = 745.7
DATA_DIR = Path(__file__).with_name("data")
ENGINE_TABLE_FILE = "simonini_victor1plus.csv"
PROPELLER_CHART_FILE = "propeller_5868-9_20deg.csv"


# The engine models' altitudes: the troposphere, continued below sea level as the ISA is
# (the piston engine's power factor of Eq. 4 falls to 0 near 15 km anyway).
ENGINE_ALTITUDE_MIN_M = ALTITUDE_MIN_M
ENGINE_ALTITUDE_MAX_M = TROPOPAUSE_M


class EngineInputError(ValueError):
    """An engine input is outside what the model accepts."""


def check_engine_altitude(altitude_m: float) -> None:
    """AtmosphereRangeError unless -2000 <= altitude_m <= 11000 m."""
    check_altitude(altitude_m, ENGINE_ALTITUDE_MIN_M, ENGINE_ALTITUDE_MAX_M, "the engine models")


class EngineOutput(NamedTuple):
    """What an engine model returns (a NamedTuple: cheap to build at every step)."""
    thrust_N: float
    power_available_W: float
    propeller_efficiency: float


def check_inputs(throttle_norm: float, airspeed_mps: float, altitude_m: float) -> None:
    """Raise EngineInputError/AtmosphereRangeError naming the bad input."""
    if not (0.0 <= throttle_norm <= 1.0):
        raise EngineInputError(f"throttle_norm={float(throttle_norm)!r} is outside 0..1")
    if not (airspeed_mps >= 0.0 and math.isfinite(airspeed_mps)):
        raise EngineInputError(f"airspeed_mps={float(airspeed_mps)!r} must be finite and >= 0")
    check_engine_altitude(altitude_m)


def _thrust(throttle_norm: float, power_W: float, airspeed_mps: float, floor_mps: float) -> float:
    """Eq. 24, T = throttle * P_av / V, with V held at the low-speed floor."""
    return throttle_norm * power_W / (airspeed_mps if airspeed_mps > floor_mps else floor_mps)


# --------------------------------------------------------------------------- simple model
@dataclass(frozen=True)
class SimpleEngineParams:
    """Simple model: P_av = eta * phi(H) * P_brake (Eqs 2, 4)."""
    brake_power_W: float = 47.45 * HP_W   # Table 2 maximum, sea level
    propeller_efficiency: float = 0.8115  # calibrated to Table 4, see docs/validation.md
    min_airspeed_mps: float = 10.0
    # 0: thrust from the current airspeed, T = throttle * P_av / V (Eq. 24, the default).
    # > 0: T = throttle * P_av / thrust_speed_mps, the trim speed V_T0 as Table 3 writes the
    # thrust coefficient; a named reading for the paper's experiment 1 (docs/validation.md).
    thrust_speed_mps: float = 0.0


class SimpleEngine:
    """Constant brake power and propeller efficiency (Eqs 1, 2, 24)."""

    def __init__(self, params: SimpleEngineParams = SimpleEngineParams()):
        self.params = params

    def power_available_W(self, airspeed_mps: float, altitude_m: float) -> float:
        p = self.params
        return p.propeller_efficiency * power_altitude_factor(altitude_m) * p.brake_power_W

    def evaluate(self, throttle_norm: float, airspeed_mps: float, altitude_m: float) -> EngineOutput:
        check_inputs(throttle_norm, airspeed_mps, altitude_m)
        power = self.power_available_W(airspeed_mps, altitude_m)
        fixed = self.params.thrust_speed_mps
        thrust = _thrust(throttle_norm, power, fixed if fixed > 0.0 else airspeed_mps,
                         self.params.min_airspeed_mps)
        return EngineOutput(thrust, throttle_norm * power, self.params.propeller_efficiency)


# --------------------------------------------------------------------------- complex model
def _parse_table(path: Path) -> np.ndarray:
    """A numeric CSV: '#' comments, one header line, then rows."""
    with open(path, encoding="utf-8") as f:
        rows = [line for line in f if line.strip() and not line.startswith("#")]
    return np.loadtxt(rows[1:], delimiter=",", ndmin=2)


# Read once at import: an FMU keeps working after its unpacked folder is removed.
TABLES = {path.name: _parse_table(path) for path in sorted(DATA_DIR.glob("*.csv"))}


def read_table(name: str) -> np.ndarray:
    """A data table of components/data by file name."""
    try:
        return TABLES[name]
    except KeyError:
        raise EngineInputError(
            f"data table {name!r} is unknown (expected one of {', '.join(TABLES)})") from None


@dataclass(frozen=True)
class ComplexEngineParams:
    """Complex model settings; data files are looked up by name in components/data."""
    propeller_diameter_m: float = 0.947
    fit_advance_ratio_min: float = 0.3   # chart range used for f1, f2 (spec 9.2)
    fit_advance_ratio_max: float = 1.0
    weight_band_power_coefficient: float = 0.004  # C_P band over which a point fades out
    speed_min_mps: float = 20.0   # P_av(V) is held constant outside this range
    speed_max_mps: float = 90.0
    altitude_step_m: float = 50.0  # grid of the P_av(V) coefficient cache
    min_airspeed_mps: float = 10.0
    # Uniform factor on the power available P_av(V, H) (and its ceiling). 1 = the decoded
    # model. ``cruisefmu.studies.calibration`` finds the value that reproduces Table 4's
    # trim throttle (docs/validation.md, section 3.4): the same role as the simple
    # model's calibrated propeller_efficiency, which also multiplies P_av.
    power_available_scale: float = 1.0
    engine_table: str = ENGINE_TABLE_FILE
    propeller_chart: str = PROPELLER_CHART_FILE


@dataclass(frozen=True)
class PropellerFits:
    """Least-squares cubics J = f1(C_P) (Eqs 5, 7) and eta = f2(J) (Eqs 6, 8)."""
    advance_ratio_of_cp: np.ndarray = field(repr=False)   # polyfit order: highest power first
    efficiency_of_j: np.ndarray = field(repr=False)
    cp_min: float = 0.0
    cp_max: float = 0.0


def fit_propeller(params: ComplexEngineParams) -> PropellerFits:
    chart = read_table(params.propeller_chart)
    j, cp, eta = chart[:, 0], chart[:, 2], chart[:, 3]
    sel = (j >= params.fit_advance_ratio_min) & (j <= params.fit_advance_ratio_max)
    return PropellerFits(np.polyfit(cp[sel], j[sel], 3), np.polyfit(j[sel], eta[sel], 3),
                         float(cp[sel].min()), float(cp[sel].max()))


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass(frozen=True)
class PowerCurvePoints:
    """The engine points of Eqs 3-10 at one altitude, with their fit weights."""
    speed_mps: np.ndarray
    power_available_W: np.ndarray
    efficiency: np.ndarray
    weight: np.ndarray


def engine_points(params: ComplexEngineParams, fits: PropellerFits, table: np.ndarray,
                  altitude_m: float) -> PowerCurvePoints:
    """Eqs 3-10 for every row of the engine table at altitude_m.

    A point whose C_P lies outside the fitted chart range cannot be absorbed
    by the propeller in steady flight (or has J outside the fit); its weight
    fades smoothly to zero across ``weight_band_power_coefficient`` so that
    the fit of Eq. 11 stays continuous in altitude.
    """
    rho = density(altitude_m)
    phi = power_altitude_factor(altitude_m)
    d = params.propeller_diameter_m
    n = table[:, 0] / 60.0
    brake = table[:, 1] * HP_W
    cp = phi * brake / (rho * n ** 3 * d ** 5)                       # Eq. 3
    j = np.polyval(fits.advance_ratio_of_cp, cp)                     # Eqs 5, 7
    eta = np.polyval(fits.efficiency_of_j, j)                        # Eqs 6, 8
    band = params.weight_band_power_coefficient
    weight = _smoothstep((fits.cp_max - cp) / band) * _smoothstep((cp - fits.cp_min) / band)
    return PowerCurvePoints(j * n * d, eta * phi * brake, eta, weight)  # Eqs 10, 9


def fit_power_curve(points: PowerCurvePoints) -> np.ndarray:
    """Eq. 11: weighted least-squares cubics P_av(V) and eta(V), concatenated.

    Returns 8 coefficients, each cubic highest power first."""
    usable = points.weight > 0.0
    if np.count_nonzero(usable) < 4:
        raise EngineInputError("fewer than 4 engine points lie inside the propeller chart")
    v, w = points.speed_mps[usable], np.sqrt(points.weight[usable])
    return np.concatenate([np.polyfit(v, points.power_available_W[usable], 3, w=w),
                           np.polyfit(v, points.efficiency[usable], 3, w=w)])


class ComplexEngine:
    """Engine chart + propeller chart (Eqs 3-11, 24).

    The cubic coefficients of P_av(V) are computed once on a uniform altitude
    grid from -2 to 11 km (spacing at most ``altitude_step_m``) and linearly
    interpolated between nodes: continuous in altitude, one polyval per call.
    """

    def __init__(self, params: ComplexEngineParams = ComplexEngineParams()):
        self.params = params
        self.fits = fit_propeller(params)
        self.table = read_table(params.engine_table)
        self.max_brake_power_W = float(self.table[:, 1].max() * HP_W)
        # the fits do not depend on the scale: one cached table for every scale
        self.altitude_grid_m, self.coefficients = _coefficient_table(
            replace(params, power_available_scale=1.0))
        if not (params.power_available_scale > 0.0 and math.isfinite(params.power_available_scale)):
            raise EngineInputError(f"power_available_scale={params.power_available_scale!r} must be "
                                   "finite and > 0")
        self._scale = float(params.power_available_scale)
        self._rows = self.coefficients.tolist()  # Python floats: fast scalar arithmetic
        self._grid = self.altitude_grid_m.tolist()

    def _interpolate(self, altitude_m: float) -> list:
        """The 8 coefficients (P_av cubic, eta cubic) at altitude_m, as floats."""
        check_engine_altitude(altitude_m)
        grid = self._grid
        width = grid[1] - grid[0]  # uniform, at most altitude_step_m
        k = int((altitude_m - grid[0]) / width)
        if k > len(grid) - 2:
            k = len(grid) - 2
        f = (altitude_m - grid[k]) / width
        lo, hi = self._rows[k], self._rows[k + 1]
        return [a + f * (b - a) for a, b in zip(lo, hi)]

    def power_coefficients(self, altitude_m: float) -> np.ndarray:
        """Interpolated P_av(V) cubic coefficients (highest power first)."""
        return np.array(self._interpolate(altitude_m)[:4])

    def _clamped_speed(self, airspeed_mps: float) -> float:
        p = self.params
        lo, hi = p.speed_min_mps, p.speed_max_mps
        return lo if airspeed_mps < lo else hi if airspeed_mps > hi else airspeed_mps

    def _curves(self, airspeed_mps: float, altitude_m: float) -> tuple[float, float]:
        """(full-throttle P_av bounded to 0..phi*P_brake,max, times power_available_scale, eta)
        at this speed and altitude."""
        c0, c1, c2, c3, e0, e1, e2, e3 = self._interpolate(altitude_m)
        v = self._clamped_speed(airspeed_mps)
        power = ((c0 * v + c1) * v + c2) * v + c3
        ceiling = power_altitude_factor(altitude_m) * self.max_brake_power_W
        efficiency = ((e0 * v + e1) * v + e2) * v + e3
        # comparisons, not min/max: this runs at every step (docs/benchmarks.md)
        return (self._scale * (0.0 if power < 0.0 else ceiling if power > ceiling else power),
                0.0 if efficiency < 0.0 else 1.0 if efficiency > 1.0 else efficiency)

    def efficiency(self, airspeed_mps: float, altitude_m: float) -> float:
        """Propeller efficiency of the full-throttle equilibrium at this speed.

        A weighted cubic eta(V) through the same engine points as Eq. 11."""
        return self._curves(airspeed_mps, altitude_m)[1]

    def power_available_W(self, airspeed_mps: float, altitude_m: float) -> float:
        """Full-throttle P_av(V, H), bounded to 0..phi*P_brake,max."""
        return self._curves(airspeed_mps, altitude_m)[0]

    def evaluate(self, throttle_norm: float, airspeed_mps: float, altitude_m: float) -> EngineOutput:
        check_inputs(throttle_norm, airspeed_mps, altitude_m)
        power, efficiency = self._curves(airspeed_mps, altitude_m)
        thrust = _thrust(throttle_norm, power, airspeed_mps, self.params.min_airspeed_mps)
        return EngineOutput(thrust, throttle_norm * power, efficiency)


@lru_cache(maxsize=8)
def _coefficient_table(params: ComplexEngineParams) -> tuple[np.ndarray, np.ndarray]:
    fits = fit_propeller(params)
    table = read_table(params.engine_table)
    span = ENGINE_ALTITUDE_MAX_M - ENGINE_ALTITUDE_MIN_M
    cells = max(1, math.ceil(span / params.altitude_step_m - 1e-9))
    # uniform nodes, the first exactly at -2 km, the last exactly at 11 km
    grid = np.linspace(ENGINE_ALTITUDE_MIN_M, ENGINE_ALTITUDE_MAX_M, cells + 1)
    coefficients = np.array([fit_power_curve(engine_points(params, fits, table, h)) for h in grid])
    return grid, coefficients


ENGINE_MODELS = {"simple": (SimpleEngine, SimpleEngineParams),
                 "complex": (ComplexEngine, ComplexEngineParams)}


def make_engine(name: str, **params):
    """Engine model by name ('simple' or 'complex'), parameters as keywords."""
    try:
        cls, params_cls = ENGINE_MODELS[name]
    except KeyError:
        raise EngineInputError(
            f"engine {name!r} is unknown (expected one of {', '.join(ENGINE_MODELS)})") from None
    return cls(params_cls(**params))
