"""Fixed-point iteration of a step (issue 30): an algebraic loop made of our Airframe and
EngineComplex FMUs and a tiny test FMU (``helpers.loop_fmu``: an airspeed sensor disturbed
by the load factor, built from a modified copy of components/) is refused with iteration
off, and with ``max_iterations`` > 1 runs with every loop equation holding at every
communication point, which iterating it only at initialization does not give."""
from __future__ import annotations

import numpy as np
import pytest

from cruisefmu.api import load_scenario, simulate
from cruisefmu.cosim.system import build_system
from cruisefmu.errors import UserError

from helpers.loop_fmu import build_sensor
from helpers.scenario_files import write_scenario

GAIN_MPS = 5.0
LOOP = """
name = "sensor_loop"
connections = [
    { from = "airframe.airspeed_mps", to = "sensor.airspeed_mps" },
    { from = "airframe.load_factor_x", to = "sensor.load_factor_x" },
    { from = "sensor.airspeed_measured_mps", to = "engine.airspeed_mps" },
    { from = "airframe.altitude_m", to = "engine.altitude_m" },
    { from = "engine.thrust_N", to = "airframe.thrust_N" },
]
[algorithm]
step_s = 0.01
stop_time_s = 3.0
{options}
[instances.airframe]
fmu = "{fmus}/Airframe.fmu"
[instances.engine]
fmu = "{fmus}/EngineComplex.fmu"
[instances.sensor]
fmu = "{sensor}"
parameters = { gain_mps = %r }
[initial]
trim = true
airspeed_mps = 54.0
altitude_m = 2438.0
flight_path_deg = 0.0
autopilot = false
[initial.start_values]
"airframe.aileron_cmd_rad" = 0.0
"airframe.rudder_cmd_rad" = 0.0
[[references]]
variable = "airframe.elevator_cmd_rad"
kind = "step"
time_s = 1.0
delta = -0.035
[record]
variables = ["airframe.airspeed_mps", "airframe.load_factor_x", "sensor.airspeed_measured_mps",
             "engine.airspeed_mps", "engine.thrust_N", "airframe.thrust_N"]
""" % GAIN_MPS


@pytest.fixture(scope="module")
def loop(fmu_dir, tmp_path_factory):
    folder = tmp_path_factory.mktemp("loop")
    sensor = build_sensor(folder)

    def scenario(options: str):
        text = LOOP.replace("{options}", options).replace("{sensor}", sensor.as_posix())
        return load_scenario(write_scenario(folder, text, fmu_dir, "loop.toml"))
    return scenario


def _residuals(r) -> list:
    """The loop's equations at every sample: thrust in = out, sensor = its inputs, engine
    airspeed in = the sensor's output."""
    return [np.max(np.abs(r["airframe.thrust_N"] - r["engine.thrust_N"])),
            np.max(np.abs(r["sensor.airspeed_measured_mps"] - r["airframe.airspeed_mps"]
                          - GAIN_MPS * r["airframe.load_factor_x"])),
            np.max(np.abs(r["engine.airspeed_mps"] - r["sensor.airspeed_measured_mps"]))]


def test_a_loop_is_refused_without_iteration_naming_it(loop):
    with pytest.raises(UserError, match=r"an algebraic loop of direct feedthrough, "
                                        r"sensor.airspeed_measured_mps -> engine.airspeed_mps -> "
                                        r"engine.thrust_N -> airframe.thrust_N -> "
                                        r"airframe.load_factor_x -> sensor.load_factor_x -> .*set "
                                        r"algorithm.max_iterations > 1 to iterate every step"):
        build_system(loop(""))


@pytest.mark.parametrize("method", ["gauss-seidel", "jacobi", "adaptive"])
def test_with_iteration_the_loop_holds_at_every_communication_point(loop, method):
    r = simulate(loop(f'method = "{method}"\nmax_iterations = 30\nrtol = 1e-8\natol = 1e-9'))
    assert r.status == "completed", r.message
    report = r.algorithm_report
    assert report["iterated"] == report["steps"] and report["unsettled"] == 0
    assert np.ptp(r["airframe.load_factor_x"]) > 0.02     # the loop is exercised
    # within the settling tolerance of the thrust (150 N: 1e-9 + 1e-8 * 150)
    assert all(x < 2e-6 for x in _residuals(r)), _residuals(r)


def test_iterating_only_at_initialization_leaves_the_loop_a_step_behind(loop):
    r = simulate(loop("iterate_loops = true"))
    assert r.algorithm_report["iterated"] == 0
    assert _residuals(r)[0] > 1e-3                        # the thrust of the step before
