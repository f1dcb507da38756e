"""Simple and complex engine models (Eqs 1-11, 24): bounds, interface, continuity, inputs."""
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cruisefmu_components.atmosphere import AtmosphereRangeError, density_ratio, power_altitude_factor
from cruisefmu_components.engines import (
    ComplexEngine,
    EngineInputError,
    EngineOutput,
    SimpleEngine,
    engine_points,
    fit_power_curve,
    make_engine,
)
from cruisefmu.flight.plant import Aircraft
from cruisefmu.flight.trim import trim

SIMPLE = SimpleEngine()
COMPLEX = ComplexEngine()
ENGINES = {"simple": SIMPLE, "complex": COMPLEX}

speeds = st.floats(0.0, 100.0, allow_nan=False)
altitudes = st.floats(0.0, 11000.0, allow_nan=False)
throttles = st.floats(0.0, 1.0, allow_nan=False)


def brake_power_W(engine) -> float:
    """Sea-level maximum brake power the model scales by phi."""
    return engine.params.brake_power_W if engine is SIMPLE else engine.max_brake_power_W


@pytest.mark.parametrize("name", ENGINES)
@settings(max_examples=300, deadline=None)
@given(v=speeds, h=altitudes, throttle=throttles)
def test_power_available_never_exceeds_phi_times_brake_power(name, v, h, throttle):
    """0 <= P_av <= phi(H) P_brake at any speed, altitude and throttle (eta <= 1)."""
    engine = ENGINES[name]
    out = engine.evaluate(throttle, v, h)
    ceiling = power_altitude_factor(h) * brake_power_W(engine)
    assert 0.0 <= out.power_available_W <= throttle * ceiling * (1 + 1e-12)
    assert 0.0 <= engine.power_available_W(v, h) <= ceiling * (1 + 1e-12)
    assert 0.0 <= out.propeller_efficiency <= 1.0
    assert math.isfinite(out.thrust_N) and out.thrust_N >= 0.0


@pytest.mark.parametrize("name", ENGINES)
@settings(max_examples=100, deadline=None)
@given(v=st.floats(10.0, 100.0), h=altitudes, throttle=throttles)
def test_thrust_times_speed_is_delivered_power(name, v, h, throttle):
    """Eq. 24: T V = throttle P_av above the low-speed floor."""
    out = ENGINES[name].evaluate(throttle, v, h)
    assert out.thrust_N * v == pytest.approx(out.power_available_W, rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("name", ENGINES)
@pytest.mark.parametrize("v, h", [(10.0, 0.0), (54.0, 2438.0), (80.0, 9000.0)])
def test_thrust_is_linear_in_throttle(name, v, h):
    """T(throttle) = throttle T(1): throttle is a linear multiplier on power, rpm not modelled."""
    engine = ENGINES[name]
    full = engine.evaluate(1.0, v, h).thrust_N
    for throttle in np.linspace(0.0, 1.0, 11):
        assert engine.evaluate(throttle, v, h).thrust_N == pytest.approx(throttle * full, rel=1e-14)
    assert engine.evaluate(0.0, v, h).thrust_N == 0.0


def test_simple_model_is_eta_phi_brake_power():
    """Eq. 2 with Eq. 4: P_av = eta phi P_brake, independent of speed."""
    p = SIMPLE.params
    for h in (0.0, 2438.0, 11000.0):
        expected = p.propeller_efficiency * power_altitude_factor(h) * p.brake_power_W
        for v in (0.0, 30.0, 90.0):
            assert SIMPLE.power_available_W(v, h) == pytest.approx(expected, rel=1e-14)
    assert p.brake_power_W == pytest.approx(47.45 * 745.7)


@pytest.mark.parametrize("name", ENGINES)
def test_engines_share_one_interface(name):
    """evaluate(throttle, V, H) -> EngineOutput(thrust_N, power_available_W, propeller_efficiency)."""
    engine = make_engine(name)
    out = engine.evaluate(0.5, 54.0, 2438.0)
    assert isinstance(out, EngineOutput)
    assert EngineOutput._fields == ("thrust_N", "power_available_W", "propeller_efficiency")
    assert all(type(getattr(out, name)) is float for name in EngineOutput._fields)  # not numpy
    assert callable(engine.power_available_W)


@pytest.mark.parametrize("v", [0.0, 15.0, 30.0, 54.0, 75.0, 100.0])
def test_complex_power_is_continuous_in_altitude(v):
    """No jump in P_av(V, H) over 0..11 km at 1 m resolution.

    For a continuous, piecewise-smooth curve the largest 1 m change is about a
    tenth of the largest 10 m change (a jump would make them equal), and it is
    bounded by ten times the steepest lapse of the ceiling phi(H) P_brake,max.
    """
    h = np.arange(0.0, 11000.0 + 0.5, 1.0)
    power = np.array([COMPLEX.power_available_W(v, x) for x in h])
    step_1m = np.abs(np.diff(power)).max()
    step_10m = np.abs(power[10:] - power[:-10]).max()
    ceiling = np.array([power_altitude_factor(x) for x in h]) * COMPLEX.max_brake_power_W
    ceiling_slope = np.abs(np.diff(ceiling)).max()
    assert step_1m <= 0.15 * step_10m
    assert step_1m <= 10.0 * ceiling_slope


def test_engine_points_fade_smoothly_out_of_the_fit():
    """Around 4.3 km the 4000 rpm point enters the chart; the unsmoothed fit moves < 20 W/m."""
    params, fits, table = COMPLEX.params, COMPLEX.fits, COMPLEX.table
    h = np.arange(3500.0, 6500.0, 2.0)
    weights = np.array([engine_points(params, fits, table, x).weight for x in h])
    assert weights[0, 3] == 0.0 and weights[-1, 3] == 1.0  # the 4000 rpm point fades in
    assert np.all(np.diff(weights[:, 3]) >= 0.0)
    for v in (30.0, 54.0):
        power = np.array([np.polyval(fit_power_curve(engine_points(params, fits, table, x))[:4], v)
                          for x in h])
        assert np.abs(np.diff(power)).max() / 2.0 < 20.0


def test_complex_fit_reproduces_engine_points_at_2438m():
    """Eq. 11 cubic through the usable Table 2 points at 2438 m, within 2 %."""
    points = engine_points(COMPLEX.params, COMPLEX.fits, COMPLEX.table, 2438.0)
    points = type(points)(*(np.array(v) for v in dataclasses.astuple(points)))
    p = COMPLEX.params
    used = (points.weight == 1.0) & (points.speed_mps >= p.speed_min_mps) & (
        points.speed_mps <= p.speed_max_mps)
    assert np.count_nonzero(used) >= 6
    for v, power in zip(points.speed_mps[used], points.power_available_W[used]):
        assert COMPLEX.power_available_W(v, 2438.0) == pytest.approx(power, rel=0.02)
    # the 3000-4000 rpm points cannot be absorbed by the propeller at this altitude (MODEL.md 2.2)
    assert np.all(points.weight[:4] == 0.0)


def test_complex_power_is_held_outside_speed_range():
    """P_av(V) is constant below speed_min and above speed_max."""
    p = COMPLEX.params
    for h in (0.0, 2438.0, 8000.0):
        low = COMPLEX.power_available_W(p.speed_min_mps, h)
        high = COMPLEX.power_available_W(p.speed_max_mps, h)
        assert COMPLEX.power_available_W(0.0, h) == low
        assert COMPLEX.power_available_W(0.5 * p.speed_min_mps, h) == low
        assert COMPLEX.power_available_W(p.speed_max_mps + 10.0, h) == high


@pytest.mark.parametrize("name", ENGINES)
@pytest.mark.parametrize("h", [0.0, 2438.0, 11000.0])
def test_static_thrust_is_finite_and_held_below_min_airspeed(name, h):
    """Low-speed rule: T(V) for V <= min_airspeed equals T(min_airspeed), finite and > 0."""
    engine = ENGINES[name]
    floor = engine.params.min_airspeed_mps
    at_floor = engine.evaluate(0.7, floor, h).thrust_N
    assert math.isfinite(at_floor) and at_floor > 0.0
    for v in (0.0, 1e-12, 0.3 * floor, floor):
        assert engine.evaluate(0.7, v, h).thrust_N == pytest.approx(at_floor, rel=1e-14)
    assert engine.evaluate(0.7, 2 * floor, h).thrust_N < at_floor


@pytest.mark.parametrize("name", ENGINES)
@pytest.mark.parametrize("throttle, v, variable", [
    (-0.01, 54.0, "throttle_norm"), (1.01, 54.0, "throttle_norm"), (math.nan, 54.0, "throttle_norm"),
    (0.5, -1.0, "airspeed_mps"), (0.5, math.nan, "airspeed_mps"), (0.5, math.inf, "airspeed_mps"),
])
def test_bad_engine_input_raises_naming_the_variable(name, throttle, v, variable):
    """EngineInputError names the offending input."""
    with pytest.raises(EngineInputError, match=variable):
        ENGINES[name].evaluate(throttle, v, 2438.0)


@pytest.mark.parametrize("name", ENGINES)
def test_engines_accept_sea_level_round_off_and_altitudes_below_sea_level(name):
    """-5.55e-19 m (a level flight at 0 m after round-off) is sea level; thrust rises
    smoothly with density down to -2 km, the lower end of the ISA."""
    engine = ENGINES[name]
    at = {h: engine.evaluate(0.5, 54.0, h).thrust_N for h in (-2000.0, -1000.0, -5.55e-19, 0.0, 1000.0)}
    assert at[-5.55e-19] == pytest.approx(at[0.0], rel=1e-12)
    assert at[-2000.0] > at[-1000.0] > at[0.0] > at[1000.0]


@pytest.mark.parametrize("name", ENGINES)
@pytest.mark.parametrize("h", [-2001.0, 11001.0, math.nan])
def test_bad_altitude_raises_atmosphere_error(name, h):
    with pytest.raises(AtmosphereRangeError, match="altitude_m"):
        ENGINES[name].evaluate(0.5, 54.0, h)


@pytest.mark.parametrize("v, h", [(40.0, 0.0), (54.0, 2438.0), (60.0, 1000.0), (65.0, 4000.0)])
def test_complex_model_needs_more_throttle_than_simple_at_trim(v, h):
    """The fixed-pitch propeller holds the engine below its maximum-power rpm at these speeds
    (at 54 m/s, 2438 m: the 5000 rpm point, 36.65 of 47.45 hp), so P_av is lower than the
    simple model's and the complex engine needs more throttle.

    Same airframe, same thrust: the throttle ratio is the inverse ratio of full power."""
    simple = trim(Aircraft(SIMPLE), v, h)
    complex_ = trim(Aircraft(COMPLEX), v, h)
    assert complex_.throttle_norm > simple.throttle_norm
    assert complex_.thrust_N == pytest.approx(simple.thrust_N, rel=1e-8)
    ratio = SIMPLE.power_available_W(v, h) / COMPLEX.power_available_W(v, h)
    assert complex_.throttle_norm / simple.throttle_norm == pytest.approx(ratio, rel=1e-8)


def test_make_engine_rejects_unknown_name():
    with pytest.raises(EngineInputError, match="'turbo'.*simple, complex"):
        make_engine("turbo")


def test_make_engine_passes_parameters():
    engine = make_engine("simple", propeller_efficiency=0.5)
    assert engine.params.propeller_efficiency == 0.5
    with pytest.raises(TypeError):
        make_engine("complex", no_such_parameter=1.0)


def test_coarse_altitude_grid_reproduces_its_end_node():
    """A grid step that does not divide 11 km still has a node at 11 km (regression)."""
    coarse = ComplexEngine(dataclasses.replace(COMPLEX.params, altitude_step_m=300.0))
    assert coarse.altitude_grid_m[-1] == 11000.0
    assert np.allclose(np.diff(coarse.altitude_grid_m), coarse.altitude_grid_m[1] - coarse.altitude_grid_m[0])
    for h in (0.0, 10950.0, 11000.0):
        assert coarse.power_available_W(54.0, h) == pytest.approx(
            COMPLEX.power_available_W(54.0, h), rel=2e-3)


def test_simple_model_phi_lapses_faster_than_density():
    """Eq. 4 vs sigma: P_av(H)/P_av(0) < sigma(H) for the simple engine."""
    for h in (1000.0, 5000.0, 11000.0):
        ratio = SIMPLE.power_available_W(54.0, h) / SIMPLE.power_available_W(54.0, 0.0)
        assert ratio < density_ratio(h)


# ------------------------------------------------------------------ calibration to Table 4
def test_calibrated_complex_engine_reproduces_table4_trim_throttle():
    from cruisefmu.studies.calibration import calibrate
    c = calibrate("complex")
    assert c.parameter == "power_available_scale"
    point = trim(Aircraft.with_engine("complex", power_available_scale=c.value), 54.0, 2438.0)
    assert 100 * point.throttle_norm == pytest.approx(47.04, abs=0.05)
    # thrust is linear in P_av: the scale is the throttle ratio, a few percent more power
    decoded = trim(Aircraft.with_engine("complex"), 54.0, 2438.0).throttle_norm
    assert c.value == pytest.approx(decoded / 0.4704, rel=1e-9)
    assert 1.0 < c.value < 1.1


def test_simple_engine_calibration_is_the_shipped_efficiency():
    from cruisefmu.studies.calibration import calibrate
    c = calibrate("simple")
    assert c.value == pytest.approx(SIMPLE.params.propeller_efficiency, abs=1e-4)


@settings(max_examples=50, deadline=None)
@given(v=speeds, h=altitudes, scale=st.floats(0.5, 2.0))
def test_power_available_scale_multiplies_power_and_thrust(v, h, scale):
    scaled = make_engine("complex", power_available_scale=scale)
    a, b = COMPLEX.evaluate(0.7, v, h), scaled.evaluate(0.7, v, h)
    assert b.thrust_N == pytest.approx(scale * a.thrust_N, rel=1e-12, abs=1e-12)
    assert b.power_available_W == pytest.approx(scale * a.power_available_W, rel=1e-12, abs=1e-12)
    assert b.propeller_efficiency == a.propeller_efficiency


@pytest.mark.parametrize("scale", [0.0, -1.0, math.inf, math.nan])
def test_bad_power_available_scale_is_rejected_by_name(scale):
    with pytest.raises(EngineInputError, match="power_available_scale"):
        make_engine("complex", power_available_scale=scale)


def test_simple_thrust_at_fixed_speed_reading():
    fixed = make_engine("simple", thrust_speed_mps=54.0)
    at_trim, faster = fixed.evaluate(0.5, 54.0, 2438.0), fixed.evaluate(0.5, 58.0, 2438.0)
    assert at_trim.thrust_N == pytest.approx(SIMPLE.evaluate(0.5, 54.0, 2438.0).thrust_N)
    assert faster.thrust_N == pytest.approx(at_trim.thrust_N)           # no drop with speed
    assert SIMPLE.evaluate(0.5, 58.0, 2438.0).thrust_N < at_trim.thrust_N
