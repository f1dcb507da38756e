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

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from math import fsum
from pathlib import Path
from typing import NamedTuple

from .atmosphere import ALTITUDE_MIN_M, TROPOPAUSE_M, check_altitude, density, power_altitude_factor

HP_W = 745.7
DATA_DIR = Path(__file__).with_name("data")
ENGINE_TABLE_FILE = "simonini_victor1plus.csv"
PROPELLER_CHART_FILE = "propeller_5868-9_20deg.csv"
FIT_TABLE_FILE = "engine_complex_fits.json"  # written by cruisefmu.flight.engine_fits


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

    brake_power_W: float = 47.45 * HP_W  # Table 2 maximum, sea level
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

    def evaluate(
        self, throttle_norm: float, airspeed_mps: float, altitude_m: float
    ) -> EngineOutput:
        check_inputs(throttle_norm, airspeed_mps, altitude_m)
        power = self.power_available_W(airspeed_mps, altitude_m)
        fixed = self.params.thrust_speed_mps
        thrust = _thrust(
            throttle_norm,
            power,
            fixed if fixed > 0.0 else airspeed_mps,
            self.params.min_airspeed_mps,
        )
        return EngineOutput(thrust, throttle_norm * power, self.params.propeller_efficiency)


# --------------------------------------------------------------------------- complex model
def _parse_table(text: str) -> tuple:
    """A numeric CSV: '#' comments, one header line, then rows (tuples of floats)."""
    rows = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    return tuple(tuple(float(v) for v in line.split(",")) for line in rows[1:])


def _read_data() -> tuple:
    """({csv name: rows}, {csv name: SHA-256 of its bytes}, the fit table file's record)."""
    tables, digests = {}, {}
    for path in sorted(DATA_DIR.glob("*.csv")):
        raw = path.read_bytes()
        tables[path.name] = _parse_table(raw.decode("utf-8"))
        digests[path.name] = hashlib.sha256(raw).hexdigest()
    fit_path = DATA_DIR / FIT_TABLE_FILE
    record = json.loads(fit_path.read_text(encoding="utf-8")) if fit_path.exists() else {}
    return tables, digests, record


# Read once at import: an FMU keeps working after its unpacked folder is removed.
TABLES, TABLE_DIGESTS, _FIT_RECORD = _read_data()


def read_table(name: str) -> tuple:
    """A data table of components/data by file name: a tuple of rows of floats."""
    try:
        return TABLES[name]
    except KeyError:
        raise EngineInputError(
            f"data table {name!r} is unknown (expected one of {', '.join(TABLES)})"
        ) from None


def column(table: Sequence[Sequence[float]], index: int) -> tuple:
    return tuple(row[index] for row in table)


@dataclass(frozen=True)
class ComplexEngineParams:
    """Complex model settings; data files are looked up by name in components/data."""

    propeller_diameter_m: float = 0.947
    fit_advance_ratio_min: float = 0.3  # chart range used for f1, f2 (spec 9.2)
    fit_advance_ratio_max: float = 1.0
    weight_band_power_coefficient: float = 0.004  # C_P band over which a point fades out
    speed_min_mps: float = 20.0  # P_av(V) is held constant outside this range
    speed_max_mps: float = 90.0
    altitude_step_m: float = 50.0  # grid of the P_av(V) coefficient table
    min_airspeed_mps: float = 10.0
    # Uniform factor on the power available P_av(V, H) (and its ceiling). 1 = the decoded
    # model. ``cruisefmu.studies.calibration`` finds the value that reproduces Table 4's
    # trim throttle (docs/validation.md, section 3.4): the same role as the simple
    # model's calibrated propeller_efficiency, which also multiplies P_av.
    power_available_scale: float = 1.0
    engine_table: str = ENGINE_TABLE_FILE
    propeller_chart: str = PROPELLER_CHART_FILE


# The parameters the propeller fits and the P_av(V) coefficient table depend on: the
# key of a table in components/data/engine_complex_fits.json.
FIT_PARAMETERS = (
    "propeller_diameter_m",
    "fit_advance_ratio_min",
    "fit_advance_ratio_max",
    "weight_band_power_coefficient",
    "altitude_step_m",
    "engine_table",
    "propeller_chart",
)


def fit_key(params: ComplexEngineParams) -> dict:
    """What the fits of ``params`` depend on: FIT_PARAMETERS and the two tables' SHA-256."""
    key = {name: getattr(params, name) for name in FIT_PARAMETERS}
    key["sources_sha256"] = {
        name: TABLE_DIGESTS.get(getattr(params, name), "")
        for name in ("engine_table", "propeller_chart")
    }
    return key


@dataclass(frozen=True)
class PropellerFits:
    """Least-squares cubics J = f1(C_P) (Eqs 5, 7) and eta = f2(J) (Eqs 6, 8)."""

    advance_ratio_of_cp: tuple = field(repr=False)  # polyfit order: highest power first
    efficiency_of_j: tuple = field(repr=False)
    cp_min: float = 0.0
    cp_max: float = 0.0


def polyfit3(x, y, w=None) -> tuple:
    """Least-squares cubic through (x, y), weights w on the residuals, highest power
    first: the problem numpy.polyfit(x, y, 3, w=w) solves, and the same column scaling,
    solved by Householder QR in Python floats with correctly rounded sums (math.fsum: the
    same bits in every Python version)."""
    m = len(x)
    if m < 4:
        raise EngineInputError(f"a cubic fit needs at least 4 points ({m} given)")
    w = [1.0] * m if w is None else w
    rows = [[xi * xi * xi * wi, xi * xi * wi, xi * wi, wi] for xi, wi in zip(x, w)]
    rhs = [wi * yi for yi, wi in zip(y, w)]
    scale = [math.sqrt(fsum(r[j] * r[j] for r in rows)) for j in range(4)]
    if not all(s > 0.0 and math.isfinite(s) for s in scale) or not all(map(math.isfinite, rhs)):
        raise EngineInputError("the cubic fit's points are degenerate (zero or non-finite)")
    a = [[r[j] / scale[j] for j in range(4)] for r in rows]
    for k in range(4):  # Householder reflection of column k, applied to a and rhs
        norm = math.sqrt(fsum(a[i][k] * a[i][k] for i in range(k, m)))
        if not norm > 1e-13:
            raise EngineInputError("the cubic fit is singular (points too few or coincident)")
        alpha = -norm if a[k][k] > 0.0 else norm
        v = [a[i][k] for i in range(k, m)]
        v[0] -= alpha
        vv = fsum(vi * vi for vi in v)
        for j in range(k, 4):
            f = 2.0 * fsum(vi * a[k + i][j] for i, vi in enumerate(v)) / vv
            for i, vi in enumerate(v):
                a[k + i][j] -= f * vi
        f = 2.0 * fsum(vi * rhs[k + i] for i, vi in enumerate(v)) / vv
        for i, vi in enumerate(v):
            rhs[k + i] -= f * vi
    c = [0.0] * 4
    for k in range(3, -1, -1):  # back substitution, R c = Q^T rhs
        c[k] = (rhs[k] - fsum(a[k][j] * c[j] for j in range(k + 1, 4))) / a[k][k]
    return tuple(ck / sk for ck, sk in zip(c, scale))


def polyval(coefficients, x: float) -> float:
    """Horner's rule, highest power first (numpy.polyval's order of operations)."""
    y = 0.0
    for c in coefficients:
        y = y * x + c
    return y


def fit_propeller(params: ComplexEngineParams) -> PropellerFits:
    """f1, f2 over the chart rows with fit_advance_ratio_min <= J <= fit_advance_ratio_max."""
    chart = read_table(params.propeller_chart)
    sel = [
        row
        for row in chart
        if params.fit_advance_ratio_min <= row[0] <= params.fit_advance_ratio_max
    ]
    if not sel:
        raise EngineInputError(
            f"no row of {params.propeller_chart} has fit_advance_ratio_min="
            f"{params.fit_advance_ratio_min!r} <= J <= fit_advance_ratio_max="
            f"{params.fit_advance_ratio_max!r}"
        )
    j, cp, eta = column(sel, 0), column(sel, 2), column(sel, 3)
    return PropellerFits(polyfit3(cp, j), polyfit3(j, eta), min(cp), max(cp))


def _smoothstep(x: float) -> float:
    x = 0.0 if x < 0.0 else 1.0 if x > 1.0 else x
    return x * x * (3.0 - 2.0 * x)


@dataclass(frozen=True)
class PowerCurvePoints:
    """The engine points of Eqs 3-10 at one altitude, with their fit weights (tuples)."""

    speed_mps: tuple
    power_available_W: tuple
    efficiency: tuple
    weight: tuple


def engine_points(
    params: ComplexEngineParams, fits: PropellerFits, table: tuple, altitude_m: float
) -> PowerCurvePoints:
    """Eqs 3-10 for every row of the engine table at altitude_m.

    A point whose C_P lies outside the fitted chart range cannot be absorbed
    by the propeller in steady flight (or has J outside the fit); its weight
    fades smoothly to zero across ``weight_band_power_coefficient`` so that
    the fit of Eq. 11 stays continuous in altitude.
    """
    rho = density(altitude_m)
    phi = power_altitude_factor(altitude_m)
    d = params.propeller_diameter_m
    band = params.weight_band_power_coefficient
    speed, power, efficiency, weight = [], [], [], []
    for rpm, hp in table:
        n = rpm / 60.0
        brake = hp * HP_W
        cp = phi * brake / (rho * n**3 * d**5)  # Eq. 3
        j = polyval(fits.advance_ratio_of_cp, cp)  # Eqs 5, 7
        eta = polyval(fits.efficiency_of_j, j)  # Eqs 6, 8
        speed.append(j * n * d)  # Eq. 10
        power.append(eta * phi * brake)  # Eq. 9
        efficiency.append(eta)
        weight.append(
            _smoothstep((fits.cp_max - cp) / band) * _smoothstep((cp - fits.cp_min) / band)
        )
    return PowerCurvePoints(tuple(speed), tuple(power), tuple(efficiency), tuple(weight))


def fit_power_curve(points: PowerCurvePoints) -> tuple:
    """Eq. 11: weighted least-squares cubics P_av(V) and eta(V), concatenated.

    Returns 8 coefficients, each cubic highest power first."""
    usable = [i for i, w in enumerate(points.weight) if w > 0.0]
    if len(usable) < 4:
        raise EngineInputError("fewer than 4 engine points lie inside the propeller chart")
    v = [points.speed_mps[i] for i in usable]
    w = [math.sqrt(points.weight[i]) for i in usable]
    return polyfit3(v, [points.power_available_W[i] for i in usable], w) + polyfit3(
        v, [points.efficiency[i] for i in usable], w
    )


def altitude_grid(step_m: float) -> tuple:
    """Uniform nodes from -2 km to 11 km, spacing at most step_m, both ends exact
    (numpy.linspace's values)."""
    span = ENGINE_ALTITUDE_MAX_M - ENGINE_ALTITUDE_MIN_M
    if not (step_m > 0.0 and math.isfinite(step_m)):
        raise EngineInputError(f"altitude_step_m={step_m!r} must be finite and > 0")
    cells = max(1, math.ceil(span / step_m - 1e-9))
    width = span / cells
    nodes = [ENGINE_ALTITUDE_MIN_M + i * width for i in range(cells)]
    return tuple(nodes) + (ENGINE_ALTITUDE_MAX_M,)


class CoefficientTable(NamedTuple):
    """The fits of one parameter set: f1, f2 and the Eq. 11 cubics on the altitude grid."""

    fits: PropellerFits
    altitude_grid_m: tuple
    coefficients: tuple  # one 8-tuple (P_av cubic, eta cubic) per node


def compute_coefficient_table(params: ComplexEngineParams) -> CoefficientTable:
    """The table computed here, in Python floats (for parameters off the shipped file)."""
    fits = fit_propeller(params)
    table = read_table(params.engine_table)
    grid = altitude_grid(params.altitude_step_m)
    return CoefficientTable(
        fits, grid, tuple(fit_power_curve(engine_points(params, fits, table, h)) for h in grid)
    )


def _shipped_tables() -> list:
    """[(key, CoefficientTable)] of components/data/engine_complex_fits.json."""
    out = []
    for entry in _FIT_RECORD.get("tables", ()):
        fits = PropellerFits(
            tuple(entry["advance_ratio_of_cp"]),
            tuple(entry["efficiency_of_j"]),
            entry["cp_min"],
            entry["cp_max"],
        )
        out.append(
            (
                entry["key"],
                CoefficientTable(
                    fits,
                    tuple(entry["altitude_grid_m"]),
                    tuple(tuple(r) for r in entry["coefficients"]),
                ),
            )
        )
    return out


SHIPPED_TABLES = _shipped_tables()


@lru_cache(maxsize=8)
def coefficient_table(params: ComplexEngineParams) -> CoefficientTable:
    """The fits for ``params``: from components/data/engine_complex_fits.json when it holds
    them (``compute_coefficient_table``'s, written by ``cruisefmu.flight.engine_fits`` for
    the default parameters), else computed here (``compute_coefficient_table``)."""
    key = fit_key(params)
    for shipped_key, table in SHIPPED_TABLES:
        if shipped_key == key:
            return table
    return compute_coefficient_table(params)


class ComplexEngine:
    """Engine chart + propeller chart (Eqs 3-11, 24).

    The cubic coefficients of P_av(V) are known on a uniform altitude grid from
    -2 to 11 km (spacing at most ``altitude_step_m``; ``coefficient_table``) and
    linearly interpolated between nodes: continuous in altitude, one Horner
    evaluation per call.
    """

    def __init__(self, params: ComplexEngineParams = ComplexEngineParams()):
        self.params = params
        if not (params.power_available_scale > 0.0 and math.isfinite(params.power_available_scale)):
            raise EngineInputError(
                f"power_available_scale={params.power_available_scale!r} must be finite and > 0"
            )
        self.table = read_table(params.engine_table)
        self.max_brake_power_W = max(column(self.table, 1)) * HP_W
        # the fits do not depend on the scale or the speed limits: one table for all of them
        fitted = coefficient_table(
            ComplexEngineParams(**{n: getattr(params, n) for n in FIT_PARAMETERS})
        )
        self.fits = fitted.fits
        self.altitude_grid_m, self.coefficients = fitted.altitude_grid_m, fitted.coefficients
        self._scale = float(params.power_available_scale)
        self._rows = self.coefficients
        self._grid = self.altitude_grid_m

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

    def power_coefficients(self, altitude_m: float) -> list:
        """Interpolated P_av(V) cubic coefficients (highest power first)."""
        return self._interpolate(altitude_m)[:4]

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
        return (
            self._scale * (0.0 if power < 0.0 else ceiling if power > ceiling else power),
            0.0 if efficiency < 0.0 else 1.0 if efficiency > 1.0 else efficiency,
        )

    def efficiency(self, airspeed_mps: float, altitude_m: float) -> float:
        """Propeller efficiency of the full-throttle equilibrium at this speed.

        A weighted cubic eta(V) through the same engine points as Eq. 11."""
        return self._curves(airspeed_mps, altitude_m)[1]

    def power_available_W(self, airspeed_mps: float, altitude_m: float) -> float:
        """Full-throttle P_av(V, H), bounded to 0..phi*P_brake,max."""
        return self._curves(airspeed_mps, altitude_m)[0]

    def evaluate(
        self, throttle_norm: float, airspeed_mps: float, altitude_m: float
    ) -> EngineOutput:
        check_inputs(throttle_norm, airspeed_mps, altitude_m)
        power, efficiency = self._curves(airspeed_mps, altitude_m)
        thrust = _thrust(throttle_norm, power, airspeed_mps, self.params.min_airspeed_mps)
        return EngineOutput(thrust, throttle_norm * power, efficiency)


ENGINE_MODELS = {
    "simple": (SimpleEngine, SimpleEngineParams),
    "complex": (ComplexEngine, ComplexEngineParams),
}


def make_engine(name: str, **params):
    """Engine model by name ('simple' or 'complex'), parameters as keywords."""
    try:
        cls, params_cls = ENGINE_MODELS[name]
    except KeyError:
        raise EngineInputError(
            f"engine {name!r} is unknown (expected one of {', '.join(ENGINE_MODELS)})"
        ) from None
    return cls(params_cls(**params))
