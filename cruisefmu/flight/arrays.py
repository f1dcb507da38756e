"""numpy versions of the airframe functions of ``components.airframe``.

The model code runs inside the FMUs on lists of Python floats with the standard
library only; the tool (trim, linearization, the monolithic reference) works on numpy
arrays. These wrappers convert at the boundary, so both compute with the same
Python-float arithmetic and give the same bits.
"""

from __future__ import annotations

import numpy as np

from cruisefmu_components import airframe as af


def _floats(x) -> list:
    return x.tolist() if isinstance(x, np.ndarray) else [float(v) for v in x]


def state_from_flight(
    airspeed_mps: float,
    alpha_rad: float,
    theta_rad: float,
    altitude_m: float,
    beta_rad: float = 0.0,
    phi_rad: float = 0.0,
    psi_rad: float = 0.0,
) -> np.ndarray:
    """``af.state_from_flight`` as an array of the 12 rigid-body states."""
    return np.array(
        af.state_from_flight(
            airspeed_mps, alpha_rad, theta_rad, altitude_m, beta_rad, phi_rad, psi_rad
        )
    )


def derivatives(
    x,
    thrust_N: float,
    elevator_rad: float,
    aileron_rad: float,
    rudder_rad: float,
    params: af.AirframeParams,
) -> np.ndarray:
    """``af.derivatives``: dx/dt of the 12 rigid-body states as an array."""
    return np.array(
        af.derivatives(_floats(x), thrust_N, elevator_rad, aileron_rad, rudder_rad, params)
    )


def derivatives_with_actuators(
    x, thrust_N: float, commands, params: af.AirframeParams, surface_actuators
) -> np.ndarray:
    """``af.derivatives_list``: dx/dt of the 15 states [12 rigid body, elevator, aileron,
    rudder] as an array, for surface commands through the actuators."""
    return np.array(af.derivatives_list(_floats(x), thrust_N, commands, params, surface_actuators))
