"""Sea level and the ground: trims and cruise at 0 m, and ground contact as the end of a
flight (the airframe FMU stops at the crossing, sets ``terminated``, returns fmi2Discard)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from cruisefmu_components import airframe as af
from cruisefmu_components.integrator import advance
from cruisefmu_components.slaves.airframe import GROUND_TOLERANCE_M, Airframe
from cruisefmu_components.slaves.base import InitializationError
from cruisefmu_components.slaves.fmi_states import StateError
from cruisefmu.cosim.results import read_results
from cruisefmu.cosim.run_folder import run_into
from cruisefmu.cosim.system import build_system
from cruisefmu.api import load_scenario as load
from cruisefmu.flight.plant import Aircraft
from cruisefmu.flight.trim import trim
from helpers.scenario_files import copy_scenario

FMI2_DISCARD = 2
DIVE = dict(airspeed_start_mps=54.0, theta_start_rad=-0.3, altitude_start_m=50.0)


def _in_process(**start) -> Airframe:
    slave = Airframe(instance_name="airframe")
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    for name, value in start.items():
        setattr(slave, name, float(value))
    slave.exit_initialization_mode()
    return slave


def _reference_crossing(start: dict, ground_m: float, h: float = 1e-4) -> float:
    """Time at which the in-process model (RK4, step h, zero thrust and controls) descends
    through ground_m - GROUND_TOLERANCE_M, by linear interpolation between steps."""
    x = af.state_from_flight(start["airspeed_start_mps"], 0.0, start["theta_start_rad"],
                             start["altitude_start_m"]) + [0.0, 0.0, 0.0]
    probe = Airframe(instance_name="probe")
    params, acts = probe.params(), probe.surface_actuators()
    f = lambda t, s: af.derivatives_list(s, 0.0, (0.0, 0.0, 0.0), params, acts)  # noqa: E731
    level, t = ground_m - GROUND_TOLERANCE_M, 0.0
    while True:
        x_next = advance(f, t, x, h, h)
        if -x_next[af.DOWN] < level:
            a0, a1 = -x[af.DOWN], -x_next[af.DOWN]
            return t + h * (a0 - level) / (a0 - a1)
        x, t = x_next, t + h


@pytest.mark.parametrize("ground_m", [0.0, 30.0])
def test_a_dive_ends_in_ground_contact_at_the_crossing_with_the_state_frozen(ground_m):
    slave = _in_process(ground_altitude_m=ground_m, **DIVE)
    t, h, ok = 0.0, 0.01, True
    while ok and t < 10.0:
        ok = slave.do_step(t, h)
        t += h
    assert not ok and slave.terminated
    contact = _reference_crossing(DIVE, ground_m)
    assert 0.5 < contact < 5.0
    messages = [m for m in slave.log_queue if "ground contact" in m.msg]
    assert len(messages) == 1 and messages[0].category == "logStatusDiscard"
    logged_t = float(messages[0].msg.split("t=")[1].split(" s")[0])
    assert logged_t == pytest.approx(contact, abs=1e-4)   # at the crossing, not the step end
    assert t - h < logged_t <= t
    frozen = slave.compute_outputs()
    assert frozen["altitude_m"] == pytest.approx(ground_m - GROUND_TOLERANCE_M, abs=1e-9)
    assert frozen["flight_path_rad"] < -0.1          # it was descending
    assert slave.fmi_state == "stepFailed"
    for k in range(3):  # later steps are refused (stepFailed), the state does not move
        with pytest.raises(StateError, match="fmi2DoStep is not allowed in state stepFailed"):
            slave.do_step(t, h)
        assert slave.compute_outputs() == frozen
    assert slave.terminated


def test_fmu_state_from_before_the_contact_flies_again_and_a_fresh_instance_is_not_terminated():
    slave = _in_process(**DIVE)
    saved = slave._get_fmu_state()
    t = 0.0
    while slave.do_step(t, 0.01):
        t += 0.01
    slave._set_fmu_state(saved)
    assert not slave.terminated and slave.do_step(0.0, 0.01)
    assert not Airframe(instance_name="again").terminated


@pytest.mark.parametrize("start, text", [
    (dict(altitude_start_m=-1.0), "altitude_start_m=-1.0 is below ground_altitude_m=0.0"),
    (dict(ground_altitude_m=-3000.0), "ground_altitude_m=-3000.0 is outside"),
    (dict(altitude_min_m=-2500.0), "altitude_min_m=-2500.0"),
    (dict(altitude_max_m=1000.0), "altitude_start_m=2438.0 is above altitude_max_m=1000.0"),
])
def test_bad_altitude_parameters_fail_the_initialization_naming_the_parameter(start, text):
    with pytest.raises(InitializationError, match="initialization failed") as exc:
        _in_process(**start)
    assert text in str(exc.value)


def test_the_fmu_returns_discard_at_the_contact_stays_put_and_flies_again_after_reset(fmu_dir,
                                                                                     tmp_path):
    """As a host sees it through fmpy: doStep discards at the crossing, a later doStep is
    refused (fmi2Error: state stepFailed); after fmi2Reset the instance flies the same flight."""
    fmu = fmu_dir / "Airframe.fmu"
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["ground_altitude_m"] == units["altitude_min_m"] == units["altitude_max_m"] == "m"
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), str(tmp_path / "u")),
                      modelIdentifier="Airframe", instanceName="airframe")
    slave.instantiate(loggingOn=False)

    def fly() -> tuple[float, int]:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setReal([vr[n] for n in DIVE], list(DIVE.values()))
        slave.exitInitializationMode()
        t = 0.0
        for _ in range(1000):
            try:
                slave.doStep(t, 0.01)
            except FMICallException as exc:
                return t, exc.status
            t += 0.01
        return t, 0

    t, discard = fly()
    assert discard == FMI2_DISCARD
    assert t == pytest.approx(_reference_crossing(DIVE, 0.0), abs=0.011)
    altitude = slave.getReal([vr["altitude_m"]])[0]
    assert altitude == pytest.approx(-GROUND_TOLERANCE_M, abs=1e-9)
    with pytest.raises(FMICallException) as again:   # stepFailed: no more steps
        slave.doStep(t, 0.01)
    assert again.value.status == 3
    assert slave.getReal([vr["altitude_m"]])[0] == altitude
    slave.terminate()
    slave.reset()   # fmi2Reset: no longer terminated, the same flight again
    assert fly() == (t, FMI2_DISCARD)
    slave.terminate()
    slave.freeInstance()


@pytest.mark.parametrize("engine", ["simple", "complex"])
def test_trim_at_sea_level(engine):
    point = trim(Aircraft.with_engine(engine), 54.0, 0.0)
    assert point.residual < 1e-8 and 0.0 < point.throttle_norm < 1.0
    higher = trim(Aircraft.with_engine(engine), 54.0, 1000.0)
    assert point.throttle_norm < higher.throttle_norm   # denser air: less power needed


@pytest.mark.parametrize("engine", ["EngineComplex", "EngineSimple"])
def test_trimmed_cruise_at_sea_level_for_5_s_completes_and_holds_0_m(tmp_path, fmu_dir, engine):
    sc = load(copy_scenario("cruise", tmp_path, fmu_dir)).with_fmu("engine", fmu_dir / f"{engine}.fmu")
    sc = sc.with_initializer(sc.initializer.replace(altitude_m=0.0)).with_stop_time(5.0)
    out = tmp_path / "run"
    state = run_into(build_system(sc), out, progress=False).state
    assert state.status == "completed", state.message
    data = read_results(out / "results.csv")
    assert np.max(np.abs(data["airframe.altitude_m"])) < 1e-6
    assert np.ptp(data["airframe.airspeed_mps"]) < 1e-6
    assert data["time_s"][-1] == pytest.approx(5.0)


def test_dive_scenario_reports_ground_contact_and_keeps_the_results(tmp_path, fmu_dir):
    sc = load(copy_scenario("dive", tmp_path, fmu_dir, design=False))
    out = tmp_path / "run"
    state = run_into(build_system(sc), out, progress=False).state
    # fmi2Discard with fmi2Terminated true: the FMU ended the run (not a failure)
    assert state.status == "terminated"
    assert "ground contact at t=" in state.message
    contact = float(state.message.split("ground contact at t=")[1].split(" s")[0])
    assert 5.0 < contact < 15.0 and state.time_s == pytest.approx(contact, abs=0.011)
    data = read_results(out / "results.csv")
    assert data["time_s"][-1] == pytest.approx(state.time_s) and len(data["time_s"]) > 500
    assert data["airframe.altitude_m"][-1] < 5.0 and data["airframe.altitude_m"][0] == 150.0
    rec = json.loads((out / "run.json").read_text())
    assert rec["status"] == state.status and "ground contact" in rec["message"]
    assert math.isclose(rec["time_reached_s"], state.time_s)
