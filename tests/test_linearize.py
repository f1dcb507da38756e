"""Linear model about a trim (Eqs 27-31): derivatives, closed forms, response, modes."""
import math

import numpy as np
import pytest
from scipy.linalg import expm

from cruisefmu_components import airframe as af
from cruisefmu_components.atmosphere import density
from cruisefmu_components.integrator import advance
from cruisefmu.flight.linearize import (
    LATERAL_INPUTS,
    LATERAL_STATES,
    LONGITUDINAL_INPUTS,
    LONGITUDINAL_STATES,
    linearize,
    modes,
)
from cruisefmu.flight.plant import ELEVATOR, THROTTLE, Aircraft
from cruisefmu.flight.trim import trim

ENGINES = ("simple", "complex")
# typical magnitudes of the 12 states: m/s, rad/s, rad, m
STATE_SCALE = np.array([1, 1, 1, 0.1, 0.1, 0.1, 0.01, 0.01, 0.01, 1, 1, 1])


@pytest.fixture(scope="module", params=ENGINES)
def case(request):
    aircraft = Aircraft.with_engine(request.param)
    point = trim(aircraft, 54.0, 2438.0)
    return aircraft, point, linearize(aircraft, point)


def central_differences(aircraft, x0, u0):
    """A = df/dx, B = df/du of Aircraft.update by central differences."""
    n, m = len(x0), len(u0)
    a, b = np.zeros((n, n)), np.zeros((n, m))
    for j in range(n):
        dx = np.zeros(n)
        dx[j] = 1e-5 * max(1.0, abs(x0[j]))
        a[:, j] = (aircraft.update(0, x0 + dx, u0) - aircraft.update(0, x0 - dx, u0)) / (2 * dx[j])
    for j in range(m):
        du = np.zeros(m)
        du[j] = 1e-6
        b[:, j] = (aircraft.update(0, x0, u0 + du) - aircraft.update(0, x0, u0 - du)) / (2 * du[j])
    return a, b


def assert_columns_close(actual, expected, rtol=1e-4):
    """Entry-wise relative tolerance, with an absolute floor of 1e-5 of each column's size."""
    for j in range(expected.shape[1]):
        scale = np.abs(expected[:, j]).max()
        np.testing.assert_allclose(actual[:, j], expected[:, j], rtol=rtol, atol=1e-5 * scale,
                                   err_msg=f"column {j}")


def test_linear_model_matches_central_differences(case):
    """A and B agree with central differences of the nonlinear plant to 1e-4."""
    aircraft, point, model = case
    a, b = central_differences(aircraft, point.state(), point.inputs())
    assert_columns_close(model.A, a)
    assert_columns_close(model.B, b)
    # north and east positions do not feed back into the dynamics
    assert np.all(model.A[:, [af.NORTH, af.EAST]] == 0.0)


def test_pitch_damping_and_elevator_power_closed_form(case):
    """dq'/dq = qbar S c Cm_q c/(2V)/Iyy, dq'/d(de) = qbar S c Cm_de/Iyy, dq'/dw = qbar S c Cm_a cos(a)/(V Iyy)."""
    aircraft, point, model = case
    p, a = aircraft.airframe, aircraft.airframe.aero
    v = point.airspeed_mps
    qsc = 0.5 * density(point.altitude_m) * v * v * p.wing_area_m2 * p.chord_m
    assert model.A[af.Q, af.Q] == pytest.approx(qsc * a.Cm_q * p.chord_m / (2 * v) / p.Iyy_kgm2,
                                                rel=1e-6)
    assert model.B[af.Q, ELEVATOR] == pytest.approx(qsc * a.Cm_elevator / p.Iyy_kgm2, rel=1e-6)
    assert model.A[af.Q, af.W] == pytest.approx(
        qsc * a.Cm_alpha * math.cos(point.alpha_rad) / (v * p.Iyy_kgm2), rel=1e-4)


def test_kinematic_and_gravity_entries_closed_form(case):
    """Euler kinematics and gravity terms at a wings-level trim."""
    aircraft, point, model = case
    g, th = aircraft.airframe.gravity_mps2, point.theta_rad
    A = model.A
    assert A[af.THETA, af.Q] == pytest.approx(1.0, abs=1e-9)
    assert A[af.PHI, af.P] == pytest.approx(1.0, abs=1e-9)
    assert A[af.PHI, af.R] == pytest.approx(math.tan(th), rel=1e-4)
    assert A[af.PSI, af.R] == pytest.approx(1.0 / math.cos(th), rel=1e-6)
    assert A[af.U, af.THETA] == pytest.approx(-g * math.cos(th), rel=1e-5)
    assert A[af.V, af.PHI] == pytest.approx(g * math.cos(th), rel=1e-5)
    assert A[af.DOWN, af.THETA] == pytest.approx(-point.airspeed_mps, rel=1e-5)  # level flight


def test_throttle_column_is_full_thrust_over_mass(case):
    """du'/d(throttle) = T_max/m along the body x axis (alpha_F = z_F = 0)."""
    aircraft, point, model = case
    full_thrust = point.thrust_N / point.throttle_norm
    assert model.B[af.U, THROTTLE] == pytest.approx(full_thrust / aircraft.airframe.mass_kg, rel=1e-6)
    assert model.B[af.W, THROTTLE] == pytest.approx(0.0, abs=1e-9)
    assert model.B[af.Q, THROTTLE] == pytest.approx(0.0, abs=1e-9)


def test_small_perturbation_response_matches_expm(case):
    """Nonlinear response to a small initial perturbation follows expm(A t) over 2 s."""
    aircraft, point, model = case
    x0, u0 = point.state(), point.inputs()
    f0 = aircraft.update(0, x0, u0)  # only the north position moves at trim

    def f(t, x):
        return aircraft.update(t, x, u0)

    dx0 = np.zeros(12)
    dx0[[af.U, af.V, af.W, af.P, af.Q, af.R, af.DOWN]] = [0.2, 0.2, 0.2, 0.01, 0.01, -0.005, 1.0]
    x, t = x0 + dx0, 0.0
    for _ in range(8):
        x = advance(f, t, x, 0.25, 0.01)
        t += 0.25
        nonlinear = (x - (x0 + f0 * t)) / STATE_SCALE
        linear = (expm(model.A * t) @ dx0) / STATE_SCALE
        assert np.abs(nonlinear - linear).max() < 5e-3 * np.abs(linear).max()
    # the response is not trivial: the state moved well away from dx0
    assert np.abs(linear - dx0 / STATE_SCALE).max() > 0.3 * np.abs(dx0 / STATE_SCALE).max()


def test_modes_are_named_stable_and_ordered(case):
    """Phugoid, short period, height, spiral, roll, dutch roll: all stable; short period fastest."""
    _, _, model = case
    found = {m.name: m for m in modes(model)}
    assert {"phugoid", "short period", "height mode", "spiral", "roll", "dutch roll"} <= set(found)
    assert (found["short period"].natural_frequency_radps
            > 5 * found["phugoid"].natural_frequency_radps)
    for name, mode in found.items():
        if name == "heading":  # psi does not feed back: a pure integrator
            assert abs(mode.eigenvalue_real) < 1e-9
        else:
            assert mode.eigenvalue_real < 0.0, name
            assert 0.0 < mode.zeta <= 1.0
    for name in ("phugoid", "short period", "dutch roll"):
        assert found[name].eigenvalue_imag > 0.0
        assert found[name].natural_frequency_radps == pytest.approx(
            math.hypot(found[name].eigenvalue_real, found[name].eigenvalue_imag), rel=1e-12)
    eigs = np.linalg.eigvals(model.A)
    assert np.all(eigs.real < 1e-9)


def test_modes_agree_with_classical_approximations(case):
    """Lanchester phugoid wn ~ sqrt(2) g/V; short period ~ the [w q] 2x2; roll ~ L_p."""
    aircraft, point, model = case
    found = {m.name: m for m in modes(model)}
    lanchester = math.sqrt(2) * aircraft.airframe.gravity_mps2 / point.airspeed_mps
    assert found["phugoid"].natural_frequency_radps == pytest.approx(lanchester, rel=0.05)
    wq = [af.W, af.Q]
    short = np.linalg.eigvals(model.A[np.ix_(wq, wq)])
    assert found["short period"].natural_frequency_radps == pytest.approx(abs(short[0]),
                                                                          rel=0.05)
    assert found["roll"].eigenvalue_real == pytest.approx(model.A[af.P, af.P], rel=0.05)


def test_longitudinal_and_lateral_dynamics_decouple_at_symmetric_trim(case):
    """The cross blocks of A and B between [u w q theta h] and [v p r phi psi] vanish."""
    _, _, model = case
    names, inputs = model.state_names, model.input_names
    lon = [names.index(s) for s in LONGITUDINAL_STATES]
    lat = [names.index(s) for s in LATERAL_STATES]
    lon_u = [inputs.index(s) for s in LONGITUDINAL_INPUTS]
    lat_u = [inputs.index(s) for s in LATERAL_INPUTS]
    scale = np.abs(model.A).max()
    assert np.abs(model.A[np.ix_(lon, lat)]).max() < 1e-6 * scale
    assert np.abs(model.A[np.ix_(lat, lon)]).max() < 1e-6 * scale
    assert np.abs(model.B[np.ix_(lon, lat_u)]).max() < 1e-9
    assert np.abs(model.B[np.ix_(lat, lon_u)]).max() < 1e-9
    # and each subset keeps its own coupling
    assert np.abs(model.A[np.ix_(lon, lon)]).max() > 1.0
    assert np.abs(model.A[np.ix_(lat, lat)]).max() > 1.0


def test_subset_preserves_entries(case):
    """LinearModel.subset picks rows/columns by name."""
    _, _, model = case
    sub = model.subset(LONGITUDINAL_STATES, LONGITUDINAL_INPUTS)
    assert sub.state_names == LONGITUDINAL_STATES
    assert sub.A[2, 1] == model.A[af.Q, af.W]
    assert sub.B[2, 0] == model.B[af.Q, ELEVATOR]


@pytest.mark.parametrize("engine", ENGINES)
def test_linearize_at_sea_level(engine):
    """A trim at 0 m linearizes: the altitude difference step stays inside the atmosphere."""
    aircraft = Aircraft.with_engine(engine)
    point = trim(aircraft, 54.0, 0.0)
    model = linearize(aircraft, point)
    x0, u0 = point.state(), point.inputs()
    up = x0.copy()
    up[af.DOWN] -= 1e-3  # 1 mm higher
    slope = (aircraft.update(0, up, u0) - aircraft.update(0, x0, u0)) / -1e-3
    np.testing.assert_allclose(model.A[:, af.DOWN], slope, rtol=1e-3, atol=1e-9)
    # climbing (down_m falling) thins the air and the lift, so w' grows: dw'/d(down_m) < 0
    assert model.A[af.W, af.DOWN] < 0.0
