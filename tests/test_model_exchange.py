"""Each FMU alone as Model Exchange in fmpy (``simulate_fmu(..., fmi_type='ModelExchange')``,
SUNDIALS CVODE with the FMU's nominals): it stays at the trim with its inputs held, the
airframe follows an elevator step as the monolithic reference does (to the solver's
tolerance), and a throttle step that saturates the throttle gives its events where the
closed form puts them. The same FMU files pass every Co-Simulation test (test_fmus.py,
test_conformance.py, test_c_host.py: the session's ``fmu_dir``).
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

from cruisefmu.flight import monolithic
from cruisefmu.flight.plant import Aircraft
from cruisefmu.flight.trim import trim
from cruisefmu_components import actuators
from cruisefmu_components.engines import EngineOutput
from cruisefmu_components.ports import CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M

DESIGN = Path(__file__).resolve().parents[1] / "scenarios" / "designs" / "autopilot_complex.toml"
MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")


@pytest.fixture(scope="module")
def point():
    return trim(Aircraft.with_engine("complex"), CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M)


def trimmed(model: str, point) -> dict:
    """Start values that put ``model`` at the 54 m/s, 2438 m trim with its inputs there."""
    if model == "Airframe":
        return {"airspeed_start_mps": point.airspeed_mps, "alpha_start_rad": point.alpha_rad,
                "theta_start_rad": point.theta_rad, "altitude_start_m": point.altitude_m,
                "elevator_start_rad": point.elevator_rad, "thrust_N": point.thrust_N,
                "elevator_cmd_rad": point.elevator_rad}
    if model == "Autopilot":  # the shipped design, its measurements at its own trim
        design = tomllib.loads(DESIGN.read_text())["parameters"]
        return {**design, "airspeed_mps": design["airspeed_trim_mps"],
                "alpha_rad": design["alpha_trim_rad"], "theta_rad": design["theta_trim_rad"],
                "flight_path_rad": design["theta_trim_rad"] - design["alpha_trim_rad"],
                "airspeed_ref_mps": design["airspeed_trim_mps"], "flight_path_ref_rad": 0.0}
    return {"throttle_start_norm": point.throttle_norm, "throttle_norm": point.throttle_norm,
            "airspeed_mps": point.airspeed_mps, "altitude_m": point.altitude_m}


def run(fmu_dir, model: str, stop: float, start: dict, rtol: float, **options):
    return simulate_fmu(str(fmu_dir / f"{model}.fmu"), fmi_type="ModelExchange", solver="CVode",
                        stop_time=stop, start_values=start, relative_tolerance=rtol, **options)


@pytest.mark.parametrize("model", MODELS)
def test_each_fmu_alone_as_model_exchange_stays_at_the_trim_for_60_s_with_inputs_held(
        fmu_dir, point, model):
    result = run(fmu_dir, model, 60.0, trimmed(model, point), 1e-6, output_interval=1.0)
    assert result["time"][-1] == pytest.approx(60.0)
    for name in result.dtype.names[1:]:
        y = result[name]
        if name == "north_m":  # level flight along x at the trim speed
            y = y - point.airspeed_mps * result["time"]
        scale = max(abs(float(result[name][0])), 1.0)
        assert np.abs(y - y[0]).max() <= 1e-6 * scale, (model, name)


class HeldThrust:
    """An engine model for the monolithic reference that gives the trim thrust whatever the
    throttle and airspeed: the airframe FMU alone has its thrust input held."""

    def __init__(self, thrust_N: float):
        self.thrust_N = thrust_N

    def evaluate(self, throttle_norm, airspeed_mps, altitude_m) -> EngineOutput:
        return EngineOutput(self.thrust_N, 0.0, 0.0)


# the scale of each compared output: its state's nominal (CRUISE_AIRSPEED_MPS for the speed,
# 1 for angles and rates) and the altitude's size
SCALES = {"airspeed_mps": CRUISE_AIRSPEED_MPS, "theta_rad": 1.0, "q_radps": 1.0,
          "altitude_m": CRUISE_ALTITUDE_M, "elevator_rad": 1.0}


def test_the_airframe_as_model_exchange_follows_an_elevator_step_as_the_monolithic_model_does(
        fmu_dir, point):
    """The reference integrates the same equations with RK4 at 1 ms (its own error below
    1e-10 here); what is left is CVODE's, which it controls to rtol * (|x| + nominal) per
    step. So the largest difference over 10 s must be a modest multiple of rtol times each
    output's scale (below 100 x; measured 0.5 to 49 x), and shrink with the tolerance (rtol
    1e-6 to 1e-8: by 20 to 500 x; measured 40 to 221 x): a model that differed from the
    reference would not."""
    step = math.radians(-2.0)
    after = point.elevator_rad + step
    reference = monolithic.simulate(HeldThrust(point.thrust_N), point, {
        "elevator_cmd_rad": monolithic.piecewise(point.elevator_rad, [(1.0, after)])},
        duration_s=10.0, step_s=0.001, record_every=100)
    signal = np.array([(0.0, point.elevator_rad), (1.0, point.elevator_rad), (1.0, after),
                       (10.0, after)], dtype=[("time", float), ("elevator_cmd_rad", float)])
    start = {k: v for k, v in trimmed("Airframe", point).items() if k != "elevator_cmd_rad"}
    errors = {}
    for rtol in (1e-6, 1e-8):
        result = run(fmu_dir, "Airframe", 10.0, start, rtol, input=signal, output_interval=0.1)
        for name, scale in SCALES.items():
            got = np.interp(reference["time_s"], result["time"], result[name])
            errors[rtol, name] = np.abs(got - reference[name]).max() / scale
    assert np.ptp(reference["theta_rad"]) > math.radians(2.0)   # the step really happened
    for name in SCALES:
        assert errors[1e-8, name] < 100 * 1e-8, (name, errors[1e-8, name])
        assert 20 < errors[1e-6, name] / errors[1e-8, name] < 500, name


def test_a_throttle_step_that_saturates_the_throttle_gives_an_event_at_the_moment_of_saturation(
        fmu_dir):
    """Command 0.5 -> 1.5 at t = 1 s: the target is held at the throttle's upper limit 1 and
    the actuator slews at its rate limit (2 /s) until the lag alone is slower, at
    1 - 2 /s x 0.1 s = 0.8, reached at t = 1 + 0.3 / 2 = 1.15 s: a state event there, then
    x = 1 - 0.2 exp(-(t - 1.15 s) / 0.1 s)."""
    act = actuators.THROTTLE
    release = 1.0 + (act.position_max - act.rate_limit_per_s * act.time_constant_s - 0.5) / \
        act.rate_limit_per_s
    assert release == pytest.approx(1.15)
    signal = np.array([(0.0, 0.5), (1.0, 0.5), (1.0, 1.5), (2.0, 1.5)],
                      dtype=[("time", float), ("throttle_norm", float)])
    rtol = 1e-8
    result = run(fmu_dir, "EngineComplex", 2.0, {"throttle_start_norm": 0.5}, rtol, input=signal,
                 output_interval=0.05, record_events=True, output=["throttle_position_norm"])
    t, x = result["time"], result["throttle_position_norm"]
    events = sorted(set(t[1:][np.diff(t) == 0.0]))
    state_events = [e for e in events if e > 1.0 + 1e-9]
    assert state_events[0] == pytest.approx(release, abs=1e-9)   # the rate limit's end
    assert len(state_events) == 1
    slewing = (t > 1.0) & (t <= release)
    assert x[slewing] == pytest.approx(0.5 + act.rate_limit_per_s * (t[slewing] - 1.0), abs=1e-9)
    lag = t > release
    expected = 1.0 - 0.2 * np.exp(-(t[lag] - release) / act.time_constant_s)
    assert x[lag] == pytest.approx(expected, abs=100 * rtol)
