"""The paper's three experiments (MODEL.md section 6) and their metrics.

Each experiment is a shipped scenario (scenarios/<file>): a reference step at
t = 1 s from the 54 m/s, 2438 m trim, 30 s. It is flown with an autopilot
design (a parameter file of ``cruisefmu design``) and an engine FMU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .paper_data import CRUISE_AIRSPEED_MPS, FULL_THROTTLE_NORM, PAPER_RESULTS, VELOCITY_STEP_MPS

STEADY_WINDOW_S = 2.0
STEP_TIME_S = 1.0  # every experiment steps its references at this time (the scenarios' time_s)


@dataclass(frozen=True)
class Experiment:
    key: str
    title: str
    scenario: str
    speed_step_mps: float
    gamma_step_deg: float
    paper: dict  # what the paper reports (paper_data.PAPER_RESULTS)


EXPERIMENTS = (
    Experiment(
        "velocity",
        "Velocity step 54 -> 58 m/s, flight-path angle held",
        "velocity_step.toml",
        VELOCITY_STEP_MPS,
        0.0,
        PAPER_RESULTS["velocity"],
    ),
    Experiment(
        "flight_path",
        "Flight-path angle step 0 -> 2 deg, airspeed held",
        "flight_path_step.toml",
        0.0,
        2.0,
        PAPER_RESULTS["flight_path"],
    ),
    Experiment(
        "combined",
        "Velocity +2 m/s and flight-path angle 1 deg",
        "combined_step.toml",
        2.0,
        1.0,
        PAPER_RESULTS["combined"],
    ),
)

V, GAMMA, H = "airframe.airspeed_mps", "airframe.flight_path_rad", "airframe.altitude_m"
THROTTLE, THROTTLE_CMD = "engine.throttle_position_norm", "autopilot.throttle_cmd_norm"


def step_response(t: np.ndarray, y: np.ndarray, t_step: float, y0: float, y1: float) -> dict:
    """Rise (10-90 percent), settling (2 percent of the step) and overshoot of one output."""
    size = y1 - y0
    if abs(size) < 1e-12:
        return {"rise_time_s": None, "settling_time_s": None, "overshoot_percent": None}
    after = t >= t_step
    frac = (y[after] - y0) / size
    ta = t[after]
    lo, hi = np.nonzero(frac >= 0.1)[0], np.nonzero(frac >= 0.9)[0]
    rise = float(ta[hi[0]] - ta[lo[0]]) if hi.size and lo.size else None
    outside = np.nonzero(np.abs(frac - 1.0) > 0.02)[0]
    settle: float | None = float(ta[outside[-1]] - t_step) if outside.size else 0.0
    if outside.size and outside[-1] == frac.size - 1:
        settle = None  # not settled within the run
    return {
        "rise_time_s": rise,
        "settling_time_s": settle,
        "overshoot_percent": float(max(0.0, frac.max() - 1.0) * 100),
    }


def run_metrics(r: dict, exp: Experiment, t_step: float = STEP_TIME_S) -> dict:
    return response_metrics(r, exp.speed_step_mps, exp.gamma_step_deg, t_step)


def response_metrics(
    r: dict, speed_step_mps: float, gamma_step_deg: float, t_step: float = STEP_TIME_S
) -> dict:
    """Tracking, saturation and steady-throttle metrics of one closed-loop run."""
    t = r["time_s"]
    v, g = r[V], r[GAMMA]
    v_ref, g_ref = v[0] + speed_step_mps, g[0] + math.radians(gamma_step_deg)
    steady = t >= t[-1] - STEADY_WINDOW_S
    dt = np.diff(t, prepend=t[0])
    throttle = r[THROTTLE]
    out: dict[str, Any] = {
        "final_speed_mps": float(v[-1]),
        "final_gamma_deg": math.degrees(g[-1]),
        "final_speed_error_mps": float(v_ref - v[-1]),
        "final_gamma_error_deg": math.degrees(g_ref - g[-1]),
        "altitude_change_m": float(r[H][-1] - r[H][0]),
        "time_at_full_throttle_s": float(dt[throttle >= FULL_THROTTLE_NORM].sum()),
        "steady_throttle": float(throttle[steady].mean()),
        "peak_throttle_command": float(r[THROTTLE_CMD].max()),
        "speed": step_response(t, v, t_step, v[0], v_ref),
        "gamma": step_response(t, g, t_step, g[0], g_ref),
        "gamma_range_deg": [math.degrees(g.min() - g[0]), math.degrees(g.max() - g[0])],
        "altitude_range_m": [float(r[H].min() - r[H][0]), float(r[H].max() - r[H][0])],
    }
    after = t >= t_step
    if speed_step_mps:
        out["final_speed_error_percent"] = 100 * out["final_speed_error_mps"] / speed_step_mps
        out["mean_speed_error_percent"] = float(
            100 * np.mean(np.abs(v_ref - v[after])) / speed_step_mps
        )
    if gamma_step_deg:
        out["mean_gamma_error_percent"] = float(
            100 * np.mean(np.abs(g_ref - g[after])) / math.radians(gamma_step_deg)
        )
    return out


def engine_differences(by_engine: dict, complex_key: str = "complex") -> dict:
    """Complex vs simple engine, same design: the paper's comparisons. Throttle
    differences in percentage points of throttle and in percent of the complex throttle."""
    c, s = by_engine[complex_key], by_engine["simple"]
    return {
        "steady_throttle_difference_points": 100 * (c["steady_throttle"] - s["steady_throttle"]),
        "steady_throttle_difference_percent": 100
        * (c["steady_throttle"] - s["steady_throttle"])
        / c["steady_throttle"],
        "final_speed_difference_mps": c["final_speed_mps"] - s["final_speed_mps"],
        "final_gamma_difference_deg": c["final_gamma_deg"] - s["final_gamma_deg"],
        "full_throttle_time_difference_s": c["time_at_full_throttle_s"]
        - s["time_at_full_throttle_s"],
    }


def scenario_path(scenarios_dir: Path, exp: Experiment) -> Path:
    return Path(scenarios_dir) / exp.scenario


# ------------------------------------------------------------------ experiment 1, simple engine
@dataclass(frozen=True)
class Reading:
    """A reading of the paper's experiment 1 with the simple engine (complex design); the
    paper study flies each (``cruisefmu.studies.paper.study``)."""

    key: str
    title: str
    engine_parameters: dict | None  # EngineSimple parameters of a co-simulation; None: linear
    throttle_limited: bool = True


READINGS = (
    Reading("default", "Eq. 24 thrust T = throttle P_av / V, throttle 0..1 (this model)", {}),
    Reading(
        "thrust_at_trim_speed",
        "thrust with the trim speed V_T0 as Table 3 writes it, "
        f"T = throttle P_av / V_T0 (EngineSimple thrust_speed_mps = {CRUISE_AIRSPEED_MPS:g})",
        {"thrust_speed_mps": CRUISE_AIRSPEED_MPS},
    ),
    Reading("linear_limited", "linear plant about the trim, throttle command 0..1", None, True),
    Reading(
        "linear_unlimited",
        "linear plant about the trim, no throttle limit (the paper's 'unfeasible' throttle)",
        None,
        False,
    ),
)
