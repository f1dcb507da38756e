"""EngineComplex FMU: engine table + propeller chart, P_av(V) rebuilt with altitude
(Eqs 3-11, 24)."""

from ..engines import ComplexEngine, ComplexEngineParams
from .engine import EngineSlave


class EngineComplex(EngineSlave):
    description = "ANCE complex piston engine model: engine chart and propeller chart"
    engine_class = ComplexEngine
    params_class = ComplexEngineParams
    param_docs = {
        "propeller_diameter_m": "Propeller diameter d (Eqs 3, 10)",
        "fit_advance_ratio_min": "Lower advance ratio J of the chart range fitted by f1, f2",
        "fit_advance_ratio_max": "Upper advance ratio J of the chart range fitted by f1, f2",
        "speed_min_mps": "P_av(V) is held constant below this speed",
        "speed_max_mps": "P_av(V) is held constant above this speed",
        "min_airspeed_mps": "Below this speed thrust is held at its value here",
        "power_available_scale": "Factor on the power available P_av(V, H); 1 = decoded model "
        "(calibration: docs/validation.md)",
    }
    param_ranges = {
        "propeller_diameter_m": (0.1, 10.0),
        "fit_advance_ratio_min": (0.0, 2.0),  # the chart spans J = 0 .. 1.04
        "fit_advance_ratio_max": (0.0, 2.0),
        "speed_min_mps": (0.0, 300.0),
        "speed_max_mps": (0.0, 300.0),
        "min_airspeed_mps": (1.0, 100.0),
        "power_available_scale": (0.01, 10.0),
    }
    ordered_params = (
        ("fit_advance_ratio_min", "fit_advance_ratio_max"),
        ("speed_min_mps", "speed_max_mps"),
    )
