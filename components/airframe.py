"""6-DOF rigid-body airframe of the ANCE (Eqs 14-23), body axes x fwd, y right, z down.

State x = [u v w p q r phi theta psi x_N x_E x_D] (m/s, rad/s, rad, m), a list of
floats (``cruisefmu.flight.arrays`` gives the tool numpy versions of these functions).
Controls are surface deflections (rad) after the actuators; thrust in N.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from math import asin, atan2, cos, sin, sqrt  # bound names: faster in the hot path
from typing import NamedTuple

from .actuators import rates as actuator_rates
from .aerodynamics import AeroCoefficients, coefficients
from .atmosphere import G_MPS2, density

STATE_NAMES = (
    "u_mps",
    "v_mps",
    "w_mps",
    "p_radps",
    "q_radps",
    "r_radps",
    "phi_rad",
    "theta_rad",
    "psi_rad",
    "north_m",
    "east_m",
    "down_m",
)
U, V, W, P, Q, R, PHI, THETA, PSI, NORTH, EAST, DOWN = range(12)


@dataclass(frozen=True)
class AirframeParams:
    """Table 1 mass, inertia and geometry; thrust line (alpha_F, z_F) assumed 0."""

    mass_kg: float = 182.055
    Ixx_kgm2: float = 150.0
    Iyy_kgm2: float = 400.0
    Izz_kgm2: float = 400.0
    Ixz_kgm2: float = 0.0
    wing_area_m2: float = 3.1329
    span_m: float = 5.187
    chord_m: float = 0.604
    thrust_angle_rad: float = 0.0
    thrust_offset_m: float = 0.0
    gravity_mps2: float = G_MPS2
    aero: AeroCoefficients = field(default_factory=AeroCoefficients)

    @cached_property
    def constants(self) -> tuple:
        """(m, Ixx, Iyy, Izz, Ixz, Ixx Izz - Ixz^2, S, b, c, alpha_F, z_F, g), computed once."""
        return (
            self.mass_kg,
            self.Ixx_kgm2,
            self.Iyy_kgm2,
            self.Izz_kgm2,
            self.Ixz_kgm2,
            self.Ixx_kgm2 * self.Izz_kgm2 - self.Ixz_kgm2**2,
            self.wing_area_m2,
            self.span_m,
            self.chord_m,
            self.thrust_angle_rad,
            self.thrust_offset_m,
            self.gravity_mps2,
        )


class AirData(NamedTuple):
    """Eqs 18-20: airspeed, incidence angles and dynamic pressure."""

    airspeed_mps: float
    alpha_rad: float
    beta_rad: float
    dynamic_pressure_Pa: float


def velocity_angles(x) -> tuple:
    """Eqs 18-19: (airspeed m/s, alpha rad, beta rad) of the body velocity."""
    u, v, w = x[U], x[V], x[W]
    vt = sqrt(u * u + v * v + w * w)
    return vt, atan2(w, u), asin(v / vt)


def air_data(x, altitude_m: float | None = None) -> AirData:
    vt, alpha, beta = velocity_angles(x)
    h = -x[DOWN] if altitude_m is None else altitude_m
    return AirData(vt, alpha, beta, 0.5 * density(h) * vt * vt)


def forces_and_moments(
    x,
    thrust_N: float,
    elevator_rad: float,
    aileron_rad: float,
    rudder_rad: float,
    params: AirframeParams,
):
    """Eqs 22-23: body-axis force (N) and moment (N m) vectors as two 3-tuples."""
    m, _, _, _, _, _, S, b, c, af, zf, g = params.constants
    u, v, w = x[U], x[V], x[W]
    vt2 = u * u + v * v + w * w
    vt = sqrt(vt2)
    alpha, beta = atan2(w, u), asin(v / vt)
    qs = 0.5 * density(-x[DOWN]) * vt2 * S
    k = 0.5 / vt
    cl, cd, cy, cl_roll, cm, cn = coefficients(
        params.aero,
        alpha,
        beta,
        x[P] * b * k,
        x[Q] * c * k,
        x[R] * b * k,
        elevator_rad,
        aileron_rad,
        rudder_rad,
    )
    drag, side, lift = qs * cd, qs * cy, qs * cl
    ca, sa, cb, sb = cos(alpha), sin(alpha), cos(beta), sin(beta)
    mg = m * g
    theta, phi = x[THETA], x[PHI]
    cth, sth, cph, sph = cos(theta), sin(theta), cos(phi), sin(phi)
    # C_bw [-D, Y, -L] + thrust + gravity
    fx = -drag * ca * cb - side * ca * sb + lift * sa + thrust_N * cos(af) - mg * sth
    fy = -drag * sb + side * cb + mg * cth * sph
    fz = -drag * sa * cb - side * sa * sb - lift * ca - thrust_N * sin(af) + mg * cth * cph
    return (fx, fy, fz), (qs * b * cl_roll, qs * c * cm + zf * thrust_N, qs * b * cn)


def rigid_body_derivatives(x, forces, moments, params: AirframeParams) -> list:
    """Eqs 14-17 plus navigation: dx/dt for the 12 rigid-body states (a list)."""
    u, v, w, p, q, r, phi, theta, psi = x[:9]
    m, ixx, iyy, izz, ixz, gamma = params.constants[:6]
    fx, fy, fz = forces
    el, em, en = moments
    cph, sph, cth, sth = cos(phi), sin(phi), cos(theta), sin(theta)
    cps, sps = cos(psi), sin(psi)
    qs_rc = q * sph + r * cph
    return [
        fx / m - q * w + r * v,  # Eq. 14
        fy / m - r * u + p * w,
        fz / m - p * v + q * u,
        (
            ixz * (ixx - iyy + izz) * p * q
            - (izz * (izz - iyy) + ixz * ixz) * q * r
            + izz * el
            + ixz * en
        )
        / gamma,  # Eq. 15
        ((izz - ixx) * p * r - ixz * (p * p - r * r) + em) / iyy,
        (
            ((ixx - iyy) * ixx + ixz * ixz) * p * q
            - ixz * (ixx - iyy + izz) * q * r
            + ixz * el
            + ixx * en
        )
        / gamma,
        p + sth / cth * qs_rc,  # Eqs 16-17
        q * cph - r * sph,
        qs_rc / cth,
        u * cth * cps + v * (sph * sth * cps - cph * sps) + w * (cph * sth * cps + sph * sps),
        u * cth * sps + v * (sph * sth * sps + cph * cps) + w * (cph * sth * sps - sph * cps),
        -u * sth + v * sph * cth + w * cph * cth,
    ]


def derivatives(
    x,
    thrust_N: float,
    elevator_rad: float,
    aileron_rad: float,
    rudder_rad: float,
    params: AirframeParams,
) -> list:
    """dx/dt of the airframe (a list) for given thrust and surface deflections."""
    forces, moments = forces_and_moments(x, thrust_N, elevator_rad, aileron_rad, rudder_rad, params)
    return rigid_body_derivatives(x, forces, moments, params)


def flight_path_angle(x) -> float:
    """gamma = asin(-dx_D/dt / V): climb angle of the velocity vector (rad)."""
    u, v, w, phi, theta = x[U], x[V], x[W], x[PHI], x[THETA]
    climb = u * sin(theta) - v * sin(phi) * cos(theta) - w * cos(phi) * cos(theta)
    return asin(climb / sqrt(u * u + v * v + w * w))


def load_factors(x, forces, thrust_N: float, params: AirframeParams):
    """Body-axis load factors n = (F - m g)/(m g), i.e. specific force over g."""
    mg = params.mass_kg * params.gravity_mps2
    cth, sth, cph, sph = cos(x[THETA]), sin(x[THETA]), cos(x[PHI]), sin(x[PHI])
    fx, fy, fz = forces
    return ((fx + mg * sth) / mg, (fy - mg * cth * sph) / mg, (fz - mg * cth * cph) / mg)


def state_from_flight(
    airspeed_mps: float,
    alpha_rad: float,
    theta_rad: float,
    altitude_m: float,
    beta_rad: float = 0.0,
    phi_rad: float = 0.0,
    psi_rad: float = 0.0,
) -> list:
    """Rigid-body state (12 floats) for a steady condition at the given air data."""
    x = [0.0] * 12
    x[U] = airspeed_mps * cos(alpha_rad) * cos(beta_rad)
    x[V] = airspeed_mps * sin(beta_rad)
    x[W] = airspeed_mps * sin(alpha_rad) * cos(beta_rad)
    x[PHI], x[THETA], x[PSI] = phi_rad, theta_rad, psi_rad
    x[DOWN] = -altitude_m
    return x


def derivatives_list(
    xs: list, thrust_N: float, commands, params: AirframeParams, surface_actuators, modes=None
) -> list:
    """dx/dt of the 15 states [12 rigid body, elevator, aileron, rudder] (a list of floats)
    for surface commands (elevator, aileron, rudder) through first-order actuators
    (components.actuators): what the Airframe FMU integrates. ``modes``: the actuators'
    held modes (Model Exchange), None for their clips as they are."""
    forces, moments = forces_and_moments(xs, thrust_N, xs[12], xs[13], xs[14], params)
    dx = rigid_body_derivatives(xs, forces, moments, params)
    dx += actuator_rates(surface_actuators, xs[12:15], commands, modes)
    return dx
