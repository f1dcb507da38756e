"""The paper's data, written once (AIAA 2016-3538): the cruise point, Table 4, the
flight-path loop's margins, what each experiment reports, and what the study flies.
Everything else imports it: every number copied from the paper is here.
"""

from __future__ import annotations

from typing import Any

from cruisefmu_components.ports import CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M  # noqa: F401 (re-exported)

#: Table 4: trim at the cruise point (deg, and throttle 0..1 per engine model)
TABLE4: dict[str, Any] = {  # numbers, and the throttle per engine model
    "alpha_deg": 0.754,
    "theta_deg": 0.754,
    "elevator_deg": -3.118,
    "throttle_norm": {"simple": 0.3825, "complex": 0.4704},
}

#: the flight-path loop's margins the paper reports (section IV)
PAPER_MARGINS = {"gain_margin_dB": 27.4, "phase_margin_deg": 60.8}

#: experiment 1: the airspeed reference steps by this from the cruise point (section V)
VELOCITY_STEP_MPS = 4.0
#: experiment 1, the complex engine: "full throttle for more than 4 s" (section V)
PAPER_FULL_THROTTLE_S = 4.0

#: what the paper reports of each experiment (section V), by experiment key.
#: "throttle_difference": the paper writes "a difference of 7 / 12 / 10 percent in the final
#: throttle"; the reading the figures support is percentage points of throttle
#: (docs/validation.md section 3.5). The bands are the axes of Fig. 3.
PAPER_RESULTS: dict[str, dict[str, Any]] = {  # numbers, and texts of bounds
    "velocity": {
        "complex_full_throttle_s": f"> {PAPER_FULL_THROTTLE_S:g}",
        "throttle_difference": 7.0,
        "simple_final_error_percent": 32.0,
        "gamma_band_deg": 0.3,
        "altitude_band_m": 1.0,
    },
    "flight_path": {"speed_difference_mps": 0.07, "throttle_difference": 12.0},
    "combined": {"throttle_difference": 10.0, "simple_mean_error_percent": 5.0},
}

#: the engine models a design is made with
DESIGNS = ("complex", "simple")
#: the engine FMU of each model
ENGINE_FMUS = {"complex": "EngineComplex.fmu", "simple": "EngineSimple.fmu"}
#: the engines flown: both models, and the complex one calibrated to Table 4's throttle
#: (the same FMU with its calibration parameter set, ``cruisefmu.studies.calibration``)
FLOWN = ("simple", "complex", "complex_calibrated")
#: how the report names each engine flown
ENGINE_LABELS = {
    "complex": "complex (decoded)",
    "simple": "simple",
    "complex_calibrated": "complex (calibrated)",
}

#: a throttle position (0..1) at or above this counts as full throttle
FULL_THROTTLE_NORM = 0.999
