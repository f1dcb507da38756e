"""The paper's three experiments (MODEL.md section 6) and their metrics.

Each experiment is a shipped scenario (scenarios/<file>): a reference step at
t = 1 s from the 54 m/s, 2438 m trim, 30 s. It is flown with an autopilot
design (a parameter file of ``cruisefmu design``) and an engine FMU.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SATURATED = 0.999   # throttle position counted as full
STEADY_WINDOW_S = 2.0


@dataclass(frozen=True)
class Experiment:
    key: str
    title: str
    scenario: str
    speed_step_mps: float
    gamma_step_deg: float
    paper: dict


EXPERIMENTS = (
    Experiment("velocity", "Velocity step 54 -> 58 m/s, flight-path angle held",
               "velocity_step.toml", 4.0, 0.0,
               {"complex_full_throttle_s": "> 4", "throttle_difference_percent": 7.0,
                "simple_final_error": "does not attain the command (32 percent)"}),
    Experiment("flight_path", "Flight-path angle step 0 -> 2 deg, airspeed held",
               "flight_path_step.toml", 0.0, 2.0,
               {"speed_difference_mps": 0.07, "throttle_difference_percent": 12.0}),
    Experiment("combined", "Velocity +2 m/s and flight-path angle 1 deg",
               "combined_step.toml", 2.0, 1.0,
               {"throttle_difference_percent": 10.0, "simple_mean_error_percent": 5.0}),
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
    settle = float(ta[outside[-1]] - t_step) if outside.size else 0.0
    if outside.size and outside[-1] == frac.size - 1:
        settle = None  # not settled within the run
    return {"rise_time_s": rise, "settling_time_s": settle,
            "overshoot_percent": float(max(0.0, frac.max() - 1.0) * 100)}


def run_metrics(r: dict, exp: Experiment, t_step: float = 1.0) -> dict:
    return response_metrics(r, exp.speed_step_mps, exp.gamma_step_deg, t_step)


def response_metrics(r: dict, speed_step_mps: float, gamma_step_deg: float,
                     t_step: float = 1.0) -> dict:
    """Tracking, saturation and steady-throttle metrics of one closed-loop run."""
    t = r["time_s"]
    v, g = r[V], r[GAMMA]
    v_ref, g_ref = v[0] + speed_step_mps, g[0] + math.radians(gamma_step_deg)
    steady = t >= t[-1] - STEADY_WINDOW_S
    dt = np.diff(t, prepend=t[0])
    throttle = r[THROTTLE]
    out = {
        "final_speed_mps": float(v[-1]), "final_gamma_deg": math.degrees(g[-1]),
        "final_speed_error_mps": float(v_ref - v[-1]),
        "final_gamma_error_deg": math.degrees(g_ref - g[-1]),
        "altitude_change_m": float(r[H][-1] - r[H][0]),
        "time_at_full_throttle_s": float(dt[throttle >= SATURATED].sum()),
        "steady_throttle": float(throttle[steady].mean()),
        "peak_throttle_command": float(r[THROTTLE_CMD].max()),
        "speed": step_response(t, v, t_step, v[0], v_ref),
        "gamma": step_response(t, g, t_step, g[0], g_ref),
    }
    return out


def engine_differences(by_engine: dict) -> dict:
    """Complex vs simple engine, same design: the paper's comparisons."""
    c, s = by_engine["complex"], by_engine["simple"]
    return {
        "steady_throttle_difference_points": 100 * (c["steady_throttle"] - s["steady_throttle"]),
        "steady_throttle_difference_percent": 100 * (c["steady_throttle"] - s["steady_throttle"])
        / c["steady_throttle"],
        "final_speed_difference_mps": c["final_speed_mps"] - s["final_speed_mps"],
        "final_gamma_difference_deg": c["final_gamma_deg"] - s["final_gamma_deg"],
        "full_throttle_time_difference_s": c["time_at_full_throttle_s"] - s["time_at_full_throttle_s"],
    }


def scenario_path(scenarios_dir: Path, exp: Experiment) -> Path:
    return Path(scenarios_dir) / exp.scenario
