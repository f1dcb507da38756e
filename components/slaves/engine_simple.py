"""EngineSimple FMU: constant brake power and efficiency (Eqs 1, 2, 4, 24)."""

from ..engines import SimpleEngine, SimpleEngineParams
from .engine import EngineSlave


class EngineSimple(EngineSlave):
    description = "ANCE simple piston engine model: constant brake power and propeller efficiency"
    engine_class = SimpleEngine
    params_class = SimpleEngineParams
    param_docs = {
        "brake_power_W": "Maximum brake power at sea level (Table 2)",
        "propeller_efficiency": "Constant propeller efficiency (calibrated to Table 4)",
        "min_airspeed_mps": "Below this speed thrust is held at its value here",
        "thrust_speed_mps": "0: thrust = throttle P_av / V (Eq. 24); > 0: P_av over this fixed "
        "speed (Table 3's V_T0 reading, docs/validation.md)",
    }
    param_ranges = {
        "brake_power_W": (0.0, 1e6),
        "propeller_efficiency": (0.0, 1.0),
        "min_airspeed_mps": (1.0, 100.0),
        "thrust_speed_mps": (0.0, 300.0),
    }
