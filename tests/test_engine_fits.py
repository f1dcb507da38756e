"""The complex engine's fits: the shipped data file is what the model's Python-float fits
write, the same bits on every CPU, and those fits agree with numpy.polyfit's (whose last
digits depend on the CPU's LAPACK kernels) to a stated tolerance."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from cruisefmu_components import engines
from cruisefmu_components.engines import ComplexEngine, ComplexEngineParams, EngineInputError, polyfit3
from cruisefmu.flight import engine_fits


def test_the_shipped_fit_file_is_what_the_python_float_fits_write_on_any_cpu():
    """components/data/engine_complex_fits.json == `python -m cruisefmu.flight.engine_fits`,
    bit for bit: the Python-float fits use only correctly rounded arithmetic (+ - * /,
    sqrt, math.fsum) and the model's atmosphere, no BLAS or LAPACK."""
    assert engine_fits.FIT_FILE.read_text(encoding="utf-8") == engine_fits.fit_file_text()


# numpy.polyfit (LAPACK's SVD least squares) and the Python-float fits (Householder QR) solve
# the same problem by different routes: the cubics' coefficients differ by up to 2.3e-11
# relative (an ill-conditioned Vandermonde matrix), their values over the engine's range by
# 1e-13 of each quantity's largest value; numpy's own results move by 7.5e-14 relative
# between an Intel Xeon and an AMD EPYC. 1e-12 bounds the values with room to spare.
FIT_VALUE_TOLERANCE = 1e-12


def test_the_shipped_fits_agree_with_numpys_to_the_stated_tolerance():
    """Thrust, power and efficiency of the default engine with the shipped fits and with
    numpy.polyfit's fits made on this machine, over airspeed 0..100 m/s and -2..11 km."""
    params = ComplexEngineParams()
    shipped, reference = ComplexEngine(params), _reference_engine(params)
    assert shipped.coefficients is engines.SHIPPED_TABLES[0][1].coefficients
    points = [(v, h) for v in np.linspace(0.0, 100.0, 21).tolist()
              for h in np.linspace(-2000.0, 11000.0, 27).tolist()]
    new = np.array([shipped.evaluate(0.8, v, h) for v, h in points])
    old = np.array([reference.evaluate(0.8, v, h) for v, h in points])
    assert np.all(np.abs(new - old) <= FIT_VALUE_TOLERANCE * np.abs(old).max(axis=0))


def test_the_default_engine_uses_the_shipped_table():
    shipped = dict((str(sorted(k.items())), t) for k, t in engines.SHIPPED_TABLES)
    key = str(sorted(engines.fit_key(ComplexEngineParams()).items()))
    assert ComplexEngine().coefficients is shipped[key].coefficients


def test_a_changed_data_table_is_not_served_the_stale_fits(monkeypatch):
    """The file's key holds the tables' SHA-256: other table bytes, other key, and the
    fits are computed afresh."""
    monkeypatch.setitem(engines.TABLE_DIGESTS, engines.ENGINE_TABLE_FILE, "0" * 64)
    engines.coefficient_table.cache_clear()
    try:
        fresh = ComplexEngine()
        assert fresh.coefficients is not engines.SHIPPED_TABLES[0][1].coefficients
        assert np.allclose(fresh.coefficients, engines.SHIPPED_TABLES[0][1].coefficients,
                           rtol=1e-9, atol=0.0)
    finally:
        engines.coefficient_table.cache_clear()


def _reference_engine(params: ComplexEngineParams) -> ComplexEngine:
    """The engine with numpy's fits (cruisefmu.flight.engine_fits) in place of its own."""
    engine = ComplexEngine(params)
    table = engine_fits.coefficient_table(params)
    engine._grid, engine._rows = table.altitude_grid_m, table.coefficients
    return engine


@settings(max_examples=8, deadline=None)
@given(diameter=st.floats(0.85, 1.05), j_min=st.floats(0.2, 0.45), j_max=st.floats(0.8, 1.05),
       step=st.sampled_from([50.0, 123.0, 300.0, 1000.0]))
@example(diameter=1.03125, j_min=0.25, j_max=0.90625, step=50.0)  # 719 W at 100 m/s, 11 km
def test_fits_off_the_table_agree_with_numpy_to_1e_12(diameter, j_min, j_max, step):
    """Thrust, power and efficiency with the Python-float fits (Householder QR) against
    numpy.polyfit's, over airspeed 0..100 m/s and altitude -2..11 km."""
    params = ComplexEngineParams(propeller_diameter_m=diameter, fit_advance_ratio_min=j_min,
                                 fit_advance_ratio_max=j_max, altitude_step_m=step)
    try:
        reference = _reference_engine(params)
    except EngineInputError:   # numpy also finds fewer than 4 usable engine points
        with pytest.raises(EngineInputError):
            ComplexEngine(params)
        return
    engine = ComplexEngine(params)
    assert engine.altitude_grid_m == reference.altitude_grid_m   # numpy.linspace's nodes
    points = [(v, h) for v in np.linspace(0.0, 100.0, 11).tolist()
              for h in np.linspace(-2000.0, 11000.0, 14).tolist()]
    new = np.array([engine.evaluate(0.8, v, h) for v, h in points])
    old = np.array([reference.evaluate(0.8, v, h) for v, h in points])
    # a fit's error is relative to the data it was fitted to, not to each value: 1e-12 of
    # each quantity's largest value over the grid (small powers far off the table included)
    assert np.all(np.abs(new - old) <= FIT_VALUE_TOLERANCE * np.abs(old).max(axis=0))


def test_polyfit3_is_numpys_weighted_cubic():
    rng = np.random.default_rng(5)
    x = np.sort(rng.uniform(20.0, 90.0, 11))
    y = 3e-3 * x ** 3 - 0.4 * x ** 2 + 30.0 * x + 100.0 + rng.normal(0.0, 5.0, x.size)
    w = rng.uniform(0.1, 1.0, x.size)
    assert polyfit3(x.tolist(), y.tolist(), w.tolist()) == pytest.approx(
        np.polyfit(x, y, 3, w=w).tolist(), rel=1e-11)


@pytest.mark.parametrize("x, why", [([1.0, 2.0, 3.0], "at least 4 points"),
                                    ([1.0, 1.0, 1.0, 1.0, 1.0], "singular"),
                                    ([0.0, 0.0, 0.0, 0.0], "degenerate"),
                                    ([1.0, float("nan"), 2.0, 3.0], "degenerate")])
def test_polyfit3_refuses_what_has_no_unique_cubic(x, why):
    with pytest.raises(EngineInputError, match=why):
        polyfit3(x, [1.0] * len(x))


def test_an_empty_fit_range_names_the_parameters():
    with pytest.raises(EngineInputError, match="fit_advance_ratio_min=5.0"):
        ComplexEngine(ComplexEngineParams(fit_advance_ratio_min=5.0))


def test_the_fallback_grid_is_numpys_linspace():
    for step in (50.0, 77.0, 300.0, 13000.0, 20000.0):
        cells = engines.altitude_grid(step)
        assert list(cells) == np.linspace(-2000.0, 11000.0, len(cells)).tolist()
    assert dataclasses.fields(ComplexEngineParams)  # the key's names are fields
    assert set(engines.FIT_PARAMETERS) <= {f.name for f in dataclasses.fields(ComplexEngineParams)}
