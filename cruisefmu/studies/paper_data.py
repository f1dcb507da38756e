"""The paper's data, written once (AIAA 2016-3538): the cruise point, Table 4, the
flight-path loop's margins, and what the study flies. Everything else imports it.
"""
from __future__ import annotations

from components.ports import CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M  # noqa: F401 (re-exported)

#: Table 4: trim at the cruise point (deg, and throttle 0..1 per engine model)
TABLE4 = {"alpha_deg": 0.754, "theta_deg": 0.754, "elevator_deg": -3.118,
          "throttle_norm": {"simple": 0.3825, "complex": 0.4704}}

#: the flight-path loop's margins the paper reports (section IV)
PAPER_MARGINS = {"gain_margin_dB": 27.4, "phase_margin_deg": 60.8}
