"""The complex engine's fits: the data file the FMUs read them from, and numpy's fits as
an independent check of it.

``components.engines`` runs inside the FMUs with the standard library only. The
least-squares fits of its complex model (Eqs 5-8 and 11) for the default parameters are
written to components/data/engine_complex_fits.json with ``repr`` floats (JSBSim-style:
tables as data, written once, referenced by name), computed by the model's own
Python-float fits (``components.engines.compute_coefficient_table``: Householder QR with
correctly rounded sums), so the file is the same bits on every CPU; numpy.polyfit's
results depend on the CPU's LAPACK kernels in their last digits (docs/decisions.md,
"What is bit for bit across machines"). The FMU looks a parameter set up in the file by
``components.engines.fit_key`` and fits in Python floats for parameters the file does not
hold. ``coefficient_table`` here is the same fits by numpy.polyfit, which the tests hold
the file's to within a stated tolerance, and the report's figures draw.

    python -m cruisefmu.flight.engine_fits      rewrites the file (tests check it is current)
"""

from __future__ import annotations

import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cruisefmu_components import engines
from cruisefmu_components.atmosphere import density, power_altitude_factor
from cruisefmu_components.engines import (
    ENGINE_ALTITUDE_MAX_M,
    ENGINE_ALTITUDE_MIN_M,
    HP_W,
    CoefficientTable,
    ComplexEngineParams,
    EngineInputError,
    PropellerFits,
    fit_key,
)

FIT_FILE = engines.DATA_DIR / engines.FIT_TABLE_FILE
SHIPPED_PARAMETERS = (ComplexEngineParams(),)  # the parameter sets the file holds


def table(name: str) -> np.ndarray:
    """A components/data table as a 2-D array."""
    return np.array(engines.read_table(name), dtype=float, ndmin=2)


@dataclass(frozen=True)
class ArrayFits:
    """``components.engines.PropellerFits`` with numpy arrays: f1 = J(C_P) (Eqs 5, 7) and
    f2 = eta(J) (Eqs 6, 8), coefficients highest power first, and the fitted C_P range."""

    advance_ratio_of_cp: np.ndarray = field(repr=False)
    efficiency_of_j: np.ndarray = field(repr=False)
    cp_min: float = 0.0
    cp_max: float = 0.0


@dataclass(frozen=True)
class ArrayPoints:
    """``components.engines.PowerCurvePoints`` as numpy arrays: the engine points of
    Eqs 3-10 at one altitude (m/s, W, efficiency) and their fit weights."""

    speed_mps: np.ndarray
    power_available_W: np.ndarray
    efficiency: np.ndarray
    weight: np.ndarray


def fit_propeller(params: ComplexEngineParams) -> ArrayFits:
    """f1 (Eqs 5, 7) and f2 (Eqs 6, 8) by numpy.polyfit, coefficients as arrays."""
    chart = table(params.propeller_chart)
    j, cp, eta = chart[:, 0], chart[:, 2], chart[:, 3]
    sel = (j >= params.fit_advance_ratio_min) & (j <= params.fit_advance_ratio_max)
    return ArrayFits(
        np.polyfit(cp[sel], j[sel], 3),
        np.polyfit(j[sel], eta[sel], 3),
        float(cp[sel].min()),
        float(cp[sel].max()),
    )


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def engine_points(
    params: ComplexEngineParams, fits: ArrayFits, engine_table: np.ndarray, altitude_m: float
) -> ArrayPoints:
    """Eqs 3-10 for every row of the engine table (arrays; see components.engines)."""
    rho = density(altitude_m)
    phi = power_altitude_factor(altitude_m)
    d = params.propeller_diameter_m
    n = engine_table[:, 0] / 60.0
    brake = engine_table[:, 1] * HP_W
    cp = phi * brake / (rho * n**3 * d**5)  # Eq. 3
    j = np.polyval(fits.advance_ratio_of_cp, cp)  # Eqs 5, 7
    eta = np.polyval(fits.efficiency_of_j, j)  # Eqs 6, 8
    band = params.weight_band_power_coefficient
    weight = _smoothstep((fits.cp_max - cp) / band) * _smoothstep((cp - fits.cp_min) / band)
    return ArrayPoints(j * n * d, eta * phi * brake, eta, weight)  # Eqs 10, 9


def fit_power_curve(points: ArrayPoints) -> np.ndarray:
    """Eq. 11 by numpy.polyfit: 8 coefficients, P_av(V) then eta(V), highest power first."""
    usable = points.weight > 0.0
    if np.count_nonzero(usable) < 4:
        raise EngineInputError("fewer than 4 engine points lie inside the propeller chart")
    v, w = points.speed_mps[usable], np.sqrt(points.weight[usable])
    return np.concatenate(
        [
            np.polyfit(v, points.power_available_W[usable], 3, w=w),
            np.polyfit(v, points.efficiency[usable], 3, w=w),
        ]
    )


def coefficient_table(params: ComplexEngineParams) -> CoefficientTable:
    """The fits of ``params`` with numpy.polyfit, as Python floats (the check of the file's;
    their last digits depend on the CPU)."""
    fits = fit_propeller(params)
    engine_table = table(params.engine_table)
    span = ENGINE_ALTITUDE_MAX_M - ENGINE_ALTITUDE_MIN_M
    cells = max(1, math.ceil(span / params.altitude_step_m - 1e-9))
    # uniform nodes, the first exactly at -2 km, the last exactly at 11 km
    grid = np.linspace(ENGINE_ALTITUDE_MIN_M, ENGINE_ALTITUDE_MAX_M, cells + 1)
    rows = np.array([fit_power_curve(engine_points(params, fits, engine_table, h)) for h in grid])
    floats = PropellerFits(
        tuple(fits.advance_ratio_of_cp.tolist()),
        tuple(fits.efficiency_of_j.tolist()),
        fits.cp_min,
        fits.cp_max,
    )
    return CoefficientTable(floats, tuple(grid.tolist()), tuple(map(tuple, rows.tolist())))


def fit_file_text(parameter_sets=SHIPPED_PARAMETERS) -> str:
    """The text of components/data/engine_complex_fits.json: the Python-float fits of each
    parameter set (the same bits on every machine; json writes floats as repr)."""
    tables = []
    for params in parameter_sets:
        t = engines.compute_coefficient_table(params)
        tables.append(
            {
                "key": fit_key(params),
                "advance_ratio_of_cp": list(t.fits.advance_ratio_of_cp),
                "efficiency_of_j": list(t.fits.efficiency_of_j),
                "cp_min": t.fits.cp_min,
                "cp_max": t.fits.cp_max,
                "altitude_grid_m": list(t.altitude_grid_m),
                "coefficients": [list(r) for r in t.coefficients],
            }
        )
    record = {
        "about": "Fits of the complex engine model (components.engines): f1 = J(C_P) and "
        "f2 = eta(J) (Eqs 5-8, highest power first), and per altitude node the "
        "cubics P_av(V) and eta(V) of Eq. 11. Computed in Python floats "
        "(components.engines.compute_coefficient_table) and written by "
        "`python -m cruisefmu.flight.engine_fits`; do not edit.",
        "tables": tables,
    }
    # one line per list of numbers (a node's coefficients, the grid)
    text = re.sub(
        r"\[([^\[\]{}\"]*)\]",
        lambda m: "[" + " ".join(m.group(1).split()) + "]",
        json.dumps(record, indent=1),
    )
    return text + "\n"


def write_fit_file(path: Path | str = FIT_FILE) -> Path:
    path = Path(path)
    path.write_text(fit_file_text(), encoding="utf-8")
    return path


if __name__ == "__main__":
    print(f"wrote {write_fit_file(*sys.argv[1:2])}")
