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


# The paper's numbers for each experiment (section V). "throttle_difference": the paper
# writes "a difference of 7 / 12 / 10 percent in the final throttle"; the reading the
# figures support is percentage points of throttle (docs/validation.md section 3.5).
EXPERIMENTS = (
    Experiment("velocity", "Velocity step 54 -> 58 m/s, flight-path angle held",
               "velocity_step.toml", 4.0, 0.0,
               {"complex_full_throttle_s": "> 4", "throttle_difference": 7.0,
                "simple_final_error_percent": 32.0, "gamma_band_deg": 0.3,
                "altitude_band_m": 1.0}),
    Experiment("flight_path", "Flight-path angle step 0 -> 2 deg, airspeed held",
               "flight_path_step.toml", 0.0, 2.0,
               {"speed_difference_mps": 0.07, "throttle_difference": 12.0}),
    Experiment("combined", "Velocity +2 m/s and flight-path angle 1 deg",
               "combined_step.toml", 2.0, 1.0,
               {"throttle_difference": 10.0, "simple_mean_error_percent": 5.0}),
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
        "gamma_range_deg": [math.degrees(g.min() - g[0]), math.degrees(g.max() - g[0])],
        "altitude_range_m": [float(r[H].min() - r[H][0]), float(r[H].max() - r[H][0])],
    }
    after = t >= t_step
    if speed_step_mps:
        out["final_speed_error_percent"] = 100 * out["final_speed_error_mps"] / speed_step_mps
        out["mean_speed_error_percent"] = float(100 * np.mean(np.abs(v_ref - v[after])) / speed_step_mps)
    if gamma_step_deg:
        out["mean_gamma_error_percent"] = float(
            100 * np.mean(np.abs(g_ref - g[after])) / math.radians(gamma_step_deg))
    return out


def engine_differences(by_engine: dict, complex_key: str = "complex") -> dict:
    """Complex vs simple engine, same design: the paper's comparisons. Throttle
    differences in percentage points of throttle and in percent of the complex throttle."""
    c, s = by_engine[complex_key], by_engine["simple"]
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


# ------------------------------------------------------------------ experiment 1, simple engine
@dataclass(frozen=True)
class Reading:
    """A reading of the paper's experiment 1 with the simple engine (complex design)."""
    key: str
    title: str
    engine_parameters: dict | None   # EngineSimple parameters of a co-simulation; None: linear
    throttle_limited: bool = True


READINGS = (
    Reading("default", "Eq. 24 thrust T = throttle P_av / V, throttle 0..1 (this model)", {}),
    Reading("thrust_at_trim_speed", "thrust with the trim speed V_T0 as Table 3 writes it, "
            "T = throttle P_av / V_T0 (EngineSimple thrust_speed_mps = 54)",
            {"thrust_speed_mps": 54.0}),
    Reading("linear_limited", "linear plant about the trim, throttle command 0..1", None, True),
    Reading("linear_unlimited", "linear plant about the trim, no throttle limit "
            "(the paper's 'unfeasible' throttle)", None, False),
)


def linear_reading(reading: Reading, design_file: Path, exp: Experiment) -> dict:
    """Experiment 1 on the simple engine's linear model, flown with a design file."""
    import tomllib
    from dataclasses import replace

    from components.autopilot import AutopilotParams

    from ..flight.linearize import linearize
    from ..flight.plant import Aircraft
    from ..flight.trim import trim
    from .design import LoopAnalysis, longitudinal_measured

    aircraft = Aircraft.with_engine("simple")
    point = trim(aircraft, 54.0, 2438.0)
    A, B = longitudinal_measured(linearize(aircraft, point), point)
    params = tomllib.loads(Path(design_file).read_text(encoding="utf-8"))["parameters"]
    p = replace(AutopilotParams(**params), alpha_trim_rad=point.alpha_rad,
                theta_trim_rad=point.theta_rad, elevator_trim_rad=point.elevator_rad,
                throttle_trim_norm=point.throttle_norm)
    if not reading.throttle_limited:
        p = replace(p, throttle_cmd_min_norm=-math.inf, throttle_cmd_max_norm=math.inf)
    v = LoopAnalysis(A, B, p, point).velocity_step(exp.speed_step_mps, duration_s=29.0)
    return {"final_speed_error_mps": v.final_speed_error_mps,
            "final_speed_error_percent": 100 * v.final_speed_error_mps / exp.speed_step_mps,
            "time_at_full_throttle_s": v.full_throttle_s,
            "gamma_range_deg": [v.gamma_min_deg, v.gamma_max_deg],
            "peak_throttle_command": v.peak_throttle_command_unlimited}
