"""6-DOF airframe (Eqs 14-23): symmetry, work-energy balance, free fall."""
import dataclasses
import math

import numpy as np
import pytest

from cruisefmu_components import airframe as af
from cruisefmu.flight import arrays
from cruisefmu_components.aerodynamics import AeroCoefficients
from cruisefmu_components.integrator import advance
from cruisefmu.flight.plant import Aircraft
from cruisefmu.flight.trim import trim

PARAMS = af.AirframeParams()
NO_DRAG = dataclasses.replace(PARAMS, aero=dataclasses.replace(PARAMS.aero, CD0=0.0, CD_k=0.0))
MOMENT_FIELDS = [f.name for f in dataclasses.fields(AeroCoefficients) if f.name[:2] in ("Cm", "Cl", "Cn")]
NO_DRAG_NO_MOMENTS = dataclasses.replace(
    NO_DRAG, aero=dataclasses.replace(NO_DRAG.aero, **{name: 0.0 for name in MOMENT_FIELDS}))
NO_AERO = dataclasses.replace(
    PARAMS, aero=AeroCoefficients(**{f.name: 0.0 for f in dataclasses.fields(AeroCoefficients)}))


@pytest.fixture(scope="module")
def trim_point():
    return trim(Aircraft.with_engine("simple"), 54.0, 2438.0)


def translational_energy(x, p: af.AirframeParams) -> float:
    """1/2 m V^2 + m g h with h = -x_D."""
    return 0.5 * p.mass_kg * float(x[af.U] ** 2 + x[af.V] ** 2 + x[af.W] ** 2) \
        - p.mass_kg * p.gravity_mps2 * x[af.DOWN]


def rotational_energy(x, p: af.AirframeParams) -> float:
    """1/2 w^T I w with the Table 1 inertia tensor (Ixz couples p and r)."""
    inertia = np.array([[p.Ixx_kgm2, 0.0, -p.Ixz_kgm2], [0.0, p.Iyy_kgm2, 0.0],
                        [-p.Ixz_kgm2, 0.0, p.Izz_kgm2]])
    w = np.asarray(x[af.P:af.R + 1], dtype=float)
    return 0.5 * float(w @ inertia @ w)


def perturbed(point) -> np.ndarray:
    x = point.state().copy()
    x[af.V] += 1.0
    x[af.W] += 2.0
    x[af.P] += 0.05
    x[af.Q] += 0.03
    x[af.R] -= 0.02
    x[af.PHI] += 0.05
    return x


def test_symmetric_trim_has_no_lateral_forces_or_moments(trim_point):
    """beta = p = r = phi = 0 and centred aileron/rudder: Fy = L = N = 0 and v' = p' = r' = 0."""
    x = trim_point.state()
    (fx, fy, fz), (roll, pitch, yaw) = af.forces_and_moments(
        x, trim_point.thrust_N, trim_point.elevator_rad, 0.0, 0.0, PARAMS)
    assert fy == pytest.approx(0.0, abs=1e-9 * abs(fz))
    assert roll == pytest.approx(0.0, abs=1e-9) and yaw == pytest.approx(0.0, abs=1e-9)
    dx = arrays.derivatives(x, trim_point.thrust_N, trim_point.elevator_rad, 0.0, 0.0, PARAMS)
    for i in (af.V, af.P, af.R, af.PHI, af.PSI, af.EAST):
        assert dx[i] == pytest.approx(0.0, abs=1e-12)
    for i in (af.U, af.W, af.Q, af.THETA, af.DOWN):  # the trim itself
        assert dx[i] == pytest.approx(0.0, abs=1e-8)
    assert dx[af.NORTH] == pytest.approx(54.0, rel=1e-12)


@pytest.mark.parametrize("state", [
    dict(u=54.0, v=0.0, w=0.8, p=0.0, q=0.0, r=0.0, phi=0.0, theta=0.01, thrust=300.0),
    dict(u=40.0, v=3.0, w=-2.0, p=0.2, q=-0.1, r=0.05, phi=0.4, theta=-0.2, thrust=0.0),
    dict(u=60.0, v=-5.0, w=6.0, p=-0.3, q=0.3, r=-0.2, phi=-1.0, theta=0.5, thrust=800.0),
])
def test_translational_power_is_thrust_power_minus_drag_power(state):
    """d/dt(1/2 m V^2 + m g h) = T u - D V: lift and side force do no work, gravity is conservative."""
    x = np.zeros(12)
    x[af.U], x[af.V], x[af.W] = state["u"], state["v"], state["w"]
    x[af.P], x[af.Q], x[af.R] = state["p"], state["q"], state["r"]
    x[af.PHI], x[af.THETA], x[af.DOWN] = state["phi"], state["theta"], -3000.0
    dx = arrays.derivatives(x, state["thrust"], -0.05, 0.02, -0.03, PARAMS)
    m, g = PARAMS.mass_kg, PARAMS.gravity_mps2
    power = m * float(x[:3] @ dx[:3]) - m * g * dx[af.DOWN]
    ad = af.air_data(x)
    c = PARAMS.chord_m
    a = PARAMS.aero
    cl = a.CL0 + a.CL_alpha * ad.alpha_rad + a.CL_q * x[af.Q] * c / (2 * ad.airspeed_mps)
    drag = ad.dynamic_pressure_Pa * PARAMS.wing_area_m2 * (a.CD0 + a.CD_k * cl * cl)
    expected = state["thrust"] * x[af.U] - drag * ad.airspeed_mps
    assert power == pytest.approx(expected, rel=1e-10, abs=1e-8 * drag * ad.airspeed_mps)


def test_translational_energy_conserved_without_thrust_and_drag(trim_point):
    """With T = 0 and C_D = 0, 1/2 m V^2 + m g h is constant over 20 s to RK4 accuracy."""
    x0 = perturbed(trim_point)

    def f(t, x):
        return arrays.derivatives(x, 0.0, trim_point.elevator_rad, 0.0, 0.0, NO_DRAG)

    x = advance(f, 0.0, x0, 20.0, 0.02)
    e0, e1 = translational_energy(x0, NO_DRAG), translational_energy(x, NO_DRAG)
    assert e1 == pytest.approx(e0, rel=1e-9)
    # the state did move: kinetic and potential energy were exchanged
    assert abs(x[af.DOWN] - x0[af.DOWN]) > 1.0


def test_total_energy_conserved_without_thrust_drag_and_moments(trim_point):
    """Zero moment coefficients too: 1/2 m V^2 + m g h + 1/2 w^T I w is constant."""
    x0 = perturbed(trim_point)

    def f(t, x):
        return arrays.derivatives(x, 0.0, trim_point.elevator_rad, 0.0, 0.0, NO_DRAG_NO_MOMENTS)

    x = advance(f, 0.0, x0, 20.0, 0.02)
    p = NO_DRAG_NO_MOMENTS
    total0 = translational_energy(x0, p) + rotational_energy(x0, p)
    total1 = translational_energy(x, p) + rotational_energy(x, p)
    assert total1 == pytest.approx(total0, rel=1e-9)
    # torque-free rigid body: rotational energy and |I w| are each conserved
    assert rotational_energy(x, p) == pytest.approx(rotational_energy(x0, p), rel=1e-7)
    inertia = np.diag([p.Ixx_kgm2, p.Iyy_kgm2, p.Izz_kgm2])
    assert np.linalg.norm(inertia @ x[3:6]) == pytest.approx(np.linalg.norm(inertia @ x0[3:6]),
                                                            rel=1e-7)


def test_gravity_only_free_fall_is_a_parabola():
    """No aerodynamics, no thrust, no rotation: NED velocity gains g t downward."""
    x0 = arrays.state_from_flight(50.0, 0.1, 0.3, 5000.0, beta_rad=0.05, phi_rad=0.2, psi_rad=0.7)
    dx0 = arrays.derivatives(x0, 0.0, 0.0, 0.0, 0.0, NO_AERO)
    ned_velocity = dx0[af.NORTH:]
    assert np.linalg.norm(ned_velocity) == pytest.approx(50.0, rel=1e-12)

    def f(t, x):
        return arrays.derivatives(x, 0.0, 0.0, 0.0, 0.0, NO_AERO)

    t = 6.0
    x = advance(f, 0.0, x0, t, 0.05)
    g = NO_AERO.gravity_mps2
    expected = x0[af.NORTH:] + ned_velocity * t + np.array([0.0, 0.0, 0.5 * g * t * t])
    assert x[af.NORTH:] == pytest.approx(expected, abs=1e-8)
    assert x[af.PHI:af.PSI + 1] == pytest.approx(x0[af.PHI:af.PSI + 1], abs=1e-14)
    assert x[af.P:af.R + 1] == pytest.approx(np.zeros(3), abs=1e-14)


def test_flight_path_angle_is_theta_minus_alpha_wings_level():
    """Eq. 26: gamma = theta - alpha when beta = phi = 0."""
    x = arrays.state_from_flight(54.0, math.radians(3.0), math.radians(5.0), 1000.0)
    assert af.flight_path_angle(x) == pytest.approx(math.radians(2.0), rel=1e-12)
