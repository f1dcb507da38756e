"""Engine calibrations to the paper's Table 4 (trim at 54 m/s, 2438 m).

The paper gives the trim throttle of each engine model (Table 4) but not the
constants that produced it. Each engine model has one documented calibration
parameter that multiplies its power available, so the trim throttle is
inversely proportional to it:

* simple model: ``propeller_efficiency`` (eta of Eq. 2), shipped as 0.8115;
* complex model: ``power_available_scale`` (a factor on P_av(V, H) of Eq. 11),
  1 for the decoded model.

``calibrate`` finds the value by a root-find on the trim throttle
(``cruisefmu.flight.solve.bracketed_root`` on the full trim, not the closed form, so any
engine model with such a parameter works), docs/validation.md section 3.4.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..flight.plant import Aircraft
from ..flight.solve import bracketed_root
from ..flight.trim import trim
from .paper_data import CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M, TABLE4

CALIBRATION_PARAMETER = {"simple": "propeller_efficiency", "complex": "power_available_scale"}
BRACKET = {"simple": (0.4, 1.0), "complex": (0.6, 2.0)}


@dataclass(frozen=True)
class Calibration:
    engine: str
    parameter: str
    value: float
    target_throttle_norm: float
    trim_throttle_norm: float


def trim_throttle(engine: str, **engine_params) -> float:
    aircraft = Aircraft.with_engine(engine, **engine_params)
    return trim(aircraft, CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M).throttle_norm


def calibrate(engine: str, target_throttle_norm: float | None = None) -> Calibration:
    """The calibration parameter's value giving Table 4's trim throttle (or ``target``)."""
    target = (
        TABLE4["throttle_norm"][engine] if target_throttle_norm is None else target_throttle_norm
    )
    name = CALIBRATION_PARAMETER[engine]
    value = bracketed_root(
        lambda v: trim_throttle(engine, **{name: v}) - target, *BRACKET[engine], xtol=1e-12
    )
    return Calibration(engine, name, float(value), target, trim_throttle(engine, **{name: value}))
