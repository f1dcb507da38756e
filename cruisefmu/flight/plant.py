"""The aircraft as one system (airframe + engine) in python-control form.

update(t, x, u, params) -> dx/dt and output(t, x, u, params) -> y with named
signals, so one model feeds trim, ``control.linearize`` and the designs.
States are the 12 rigid-body states of ``components.airframe``; inputs are
surface deflections and throttle *after* the actuators.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    import control

from cruisefmu_components import airframe as af
from cruisefmu_components.engines import EngineOutput, make_engine

from . import arrays

INPUT_NAMES = ("throttle_norm", "elevator_rad", "aileron_rad", "rudder_rad")
OUTPUT_NAMES = (
    "airspeed_mps",
    "alpha_rad",
    "beta_rad",
    "p_radps",
    "q_radps",
    "r_radps",
    "phi_rad",
    "theta_rad",
    "psi_rad",
    "flight_path_rad",
    "altitude_m",
)
THROTTLE, ELEVATOR, AILERON, RUDDER = range(4)


class EngineModel(Protocol):
    """The common interface of an engine model (``components.engines``' models, an engine
    FMU's ``FmuEngine``)."""

    def evaluate(
        self, throttle_norm: float, airspeed_mps: float, altitude_m: float
    ) -> EngineOutput: ...


@dataclass(frozen=True)
class Aircraft:
    """Airframe parameters plus an engine model with the common interface."""

    engine: EngineModel
    airframe: af.AirframeParams = field(default_factory=af.AirframeParams)

    @classmethod
    def with_engine(cls, name: str, **engine_params) -> Aircraft:
        return cls(make_engine(name, **engine_params))

    def thrust_N(self, x, throttle_norm: float) -> float:
        """Eq. 24 thrust; linear in throttle, so the full-throttle value is scaled."""
        ad = af.air_data(x)
        return throttle_norm * self.engine.evaluate(1.0, ad.airspeed_mps, -x[af.DOWN]).thrust_N

    def update(self, t, x, u, params=None) -> np.ndarray:
        return arrays.derivatives(
            x, self.thrust_N(x, u[THROTTLE]), u[ELEVATOR], u[AILERON], u[RUDDER], self.airframe
        )

    def output(self, t, x, u, params=None) -> np.ndarray:
        ad = af.air_data(x)
        return np.array(
            [
                ad.airspeed_mps,
                ad.alpha_rad,
                ad.beta_rad,
                x[af.P],
                x[af.Q],
                x[af.R],
                x[af.PHI],
                x[af.THETA],
                x[af.PSI],
                af.flight_path_angle(x),
                -x[af.DOWN],
            ]
        )

    def iosys(self) -> control.NonlinearIOSystem:
        import control  # here, not at module level: a trim or a run never needs it

        return control.nlsys(
            self.update,
            self.output,
            inputs=list(INPUT_NAMES),
            outputs=list(OUTPUT_NAMES),
            states=list(af.STATE_NAMES),
            name="ance",
        )
