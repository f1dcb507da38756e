"""Trim: Eqs 25-26 hold at the solution, for both engines."""
import math

import pytest

from cruisefmu_components.atmosphere import density
from cruisefmu.flight.plant import Aircraft
from cruisefmu.flight.trim import TrimError, trim


@pytest.mark.parametrize("engine", ["simple", "complex"])
def test_trim_residual_below_1e_8(engine):
    point = trim(Aircraft.with_engine(engine), 54.0, 2438.0)
    assert point.residual < 1e-8
    assert 0.0 < point.throttle_norm < 1.0


def test_climb_trim_sets_theta_to_alpha_plus_gamma():
    gamma = math.radians(2.0)
    point = trim(Aircraft.with_engine("complex"), 54.0, 2438.0, gamma)
    assert point.theta_rad == pytest.approx(point.alpha_rad + gamma, abs=1e-15)


def test_trim_reports_insufficient_power():
    with pytest.raises(TrimError, match="power is insufficient"):
        trim(Aircraft.with_engine("complex"), 54.0, 2438.0, math.radians(15.0))


def _wind_axis_balance(point, aircraft):
    """Residuals of Eq. 25 in wind axes: (T cos a - D - W sin g, L + T sin a - W cos g)."""
    p, a = aircraft.airframe, aircraft.airframe.aero
    qs = 0.5 * density(point.altitude_m) * point.airspeed_mps ** 2 * p.wing_area_m2
    cl = a.CL0 + a.CL_alpha * point.alpha_rad
    lift, drag = qs * cl, qs * (a.CD0 + a.CD_k * cl * cl)
    weight, g = p.mass_kg * p.gravity_mps2, point.flight_path_rad
    t, al = point.thrust_N, point.alpha_rad
    return (t * math.cos(al) - drag - weight * math.sin(g), lift + t * math.sin(al) - weight * math.cos(g))


@pytest.mark.parametrize("engine", ["simple", "complex"])
@pytest.mark.parametrize("gamma_deg", [0.0, 2.0, -3.0])
def test_trim_balances_forces_in_wind_axes(engine, gamma_deg):
    """Thrust = drag + W sin(gamma) along the path, lift + T sin(alpha) = W cos(gamma) across it."""
    aircraft = Aircraft.with_engine(engine)
    point = trim(aircraft, 54.0, 2438.0, math.radians(gamma_deg))
    along, across = _wind_axis_balance(point, aircraft)
    weight = aircraft.airframe.mass_kg * aircraft.airframe.gravity_mps2
    assert abs(along) < 1e-9 * weight and abs(across) < 1e-9 * weight


@pytest.mark.parametrize("engine", ["simple", "complex"])
def test_trim_lies_on_the_pitching_moment_zero_line(engine):
    """Cm0 + Cm_a alpha + Cm_de de = 0; the paper's Table 4 point is on the same line (MODEL.md 4.3)."""
    aircraft = Aircraft.with_engine(engine)
    a = aircraft.airframe.aero
    point = trim(aircraft, 54.0, 2438.0)
    assert a.Cm0 + a.Cm_alpha * point.alpha_rad + a.Cm_elevator * point.elevator_rad == \
        pytest.approx(0.0, abs=1e-12)
    paper = a.Cm0 + a.Cm_alpha * math.radians(0.754) + a.Cm_elevator * math.radians(-3.118)
    assert abs(paper) < 3e-4


def test_both_engines_trim_the_same_airframe_state():
    """The engine only sets the throttle: alpha, elevator and thrust are engine-independent."""
    simple = trim(Aircraft.with_engine("simple"), 54.0, 2438.0)
    complex_ = trim(Aircraft.with_engine("complex"), 54.0, 2438.0)
    assert complex_.alpha_rad == pytest.approx(simple.alpha_rad, rel=1e-9)
    assert complex_.elevator_rad == pytest.approx(simple.elevator_rad, rel=1e-9)
    assert complex_.thrust_N == pytest.approx(simple.thrust_N, rel=1e-9)


def test_simple_engine_calibrated_to_paper_throttle():
    """eta = 0.8115 reproduces Table 4's 38.25 %; throttle scales as 1/eta (eta = 0.80: 38.8 %)."""
    calibrated = trim(Aircraft.with_engine("simple"), 54.0, 2438.0).throttle_norm
    assert calibrated == pytest.approx(0.3825, abs=5e-5)
    textbook = trim(Aircraft.with_engine("simple", propeller_efficiency=0.80), 54.0, 2438.0)
    assert textbook.throttle_norm == pytest.approx(calibrated * 0.8115 / 0.80, rel=1e-9)
    assert textbook.throttle_norm == pytest.approx(0.388, abs=5e-4)


def test_climb_needs_the_extra_power_of_weight_times_climb_rate():
    """T(gamma) - T(0) ~ W sin(gamma); the small rest is the induced drag saved by less lift."""
    aircraft = Aircraft.with_engine("simple")
    level = trim(aircraft, 54.0, 2438.0)
    gamma = math.radians(2.0)
    climb = trim(aircraft, 54.0, 2438.0, gamma)
    weight = aircraft.airframe.mass_kg * aircraft.airframe.gravity_mps2
    assert climb.thrust_N - level.thrust_N == pytest.approx(weight * math.sin(gamma), rel=0.02)
    assert climb.throttle_norm > level.throttle_norm


@pytest.mark.parametrize("kwargs, quantity, match", [
    (dict(airspeed_mps=0.0, altitude_m=2438.0), "speed", "speed 0.0 m/s"),
    (dict(airspeed_mps=-3.0, altitude_m=2438.0), "speed", "speed -3.0 m/s"),
    (dict(airspeed_mps=5.0, altitude_m=2438.0), "speed", "speed 5 m/s is too slow"),
    (dict(airspeed_mps=54.0, altitude_m=12000.0), "altitude", "above the engine data, which end "
                                                               "at 11000 m"),
    (dict(airspeed_mps=54.0, altitude_m=30000.0), "altitude", "altitude 30000 m is above"),
    (dict(airspeed_mps=200.0, altitude_m=30000.0), "altitude", "altitude 30000 m is above"),
    (dict(airspeed_mps=54.0, altitude_m=-2500.0), "altitude", "below the engine data"),
    (dict(airspeed_mps=54.0, altitude_m=10500.0), "power", "power is insufficient"),
])
def test_trim_blames_the_quantity_that_limits_it(kwargs, quantity, match):
    """No trim is refused naming what limits it: a speed too low for the wing, an altitude
    beyond the engine data (11 km, whatever the speed), the power."""
    with pytest.raises(TrimError, match=match) as caught:
        trim(Aircraft.with_engine("simple"), **kwargs)
    assert caught.value.quantity == quantity


def test_too_slow_names_a_speed_that_trims():
    """The speed the message suggests trims within the angle-of-attack limit, a little
    slower does not."""
    import re
    with pytest.raises(TrimError) as caught:
        trim(Aircraft.with_engine("complex"), 5.0, 2438.0)
    slowest = float(re.search(r"about (\d+) m/s or more", str(caught.value)).group(1))
    assert trim(Aircraft.with_engine("complex"), slowest + 1.0, 2438.0).alpha_rad < 0.35
    with pytest.raises(TrimError, match="too slow"):
        trim(Aircraft.with_engine("complex"), slowest - 3.0, 2438.0)


def test_trim_point_holds_python_floats():
    """Numpy scalars would run through every later step at several times the cost."""
    point = trim(Aircraft.with_engine("complex"), 54.0, 2438.0)
    assert all(type(v) is float for v in point.as_dict().values())
