"""The system blueprint and the master: call order, trim start values, value layers,
references, failures mid-run, and convergence to the monolithic model."""
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from cruisefmu.flight import monolithic
from cruisefmu.studies import convergence
from cruisefmu.errors import UserError
from cruisefmu.cosim.master import Master, initial_values, record_ports
from cruisefmu.cosim.observers import CallbackObserver
from cruisefmu.flight.plant import Aircraft
from cruisefmu.cosim.results import read_results
from cruisefmu.cosim.run_folder import run_into
from cruisefmu.cosim.records import Port
from cruisefmu.api import load_scenario as load
from cruisefmu.cosim.system import build_system
from cruisefmu.flight.trim import trim

from helpers.scenario_files import OPEN_LOOP, copy_scenario, write_scenario


def run_rows(scenario):
    """Run in memory: (state, ports, array of [t, values...])."""
    system = build_system(scenario)
    rows = []
    state = Master(system).run([CallbackObserver(lambda t, row: rows.append([t] + row))])
    return state, record_ports(system), np.array(rows)


def column(ports, data, name):
    return data[:, 1 + [str(p) for p in ports].index(name)]


@pytest.fixture
def open_loop(tmp_path, fmu_dir):
    return load(copy_scenario("open_loop", tmp_path, fmu_dir)).with_stop_time(2.0)


# ------------------------------------------------------------------ blueprint
def test_call_order_follows_the_direct_feedthrough(tmp_path, fmu_dir):
    system = build_system(load(copy_scenario("cruise", tmp_path, fmu_dir)))
    assert system.order == ("airframe", "engine", "autopilot")
    assert len(system.connected) == 16


def test_call_order_does_not_depend_on_the_order_of_declaration(tmp_path, fmu_dir):
    """The airframe's load factors depend directly on the thrust, but no connection reads
    them: the engine's thrust, which depends directly on the airframe's airspeed, comes after
    the airframe however the instances are listed (an SSP package from OMSimulator lists the
    engine first)."""
    sc = load(copy_scenario("cruise", tmp_path, fmu_dir))
    for names in (["engine", "autopilot", "airframe"], ["autopilot", "engine", "airframe"]):
        order = build_system(replace(sc, instances={n: sc.instances[n] for n in names})).order
        assert order[0] == "airframe", (names, order)


def test_explicit_order(tmp_path, fmu_dir):
    text = OPEN_LOOP.replace("stop_time_s = 1.0", "stop_time_s = 1.0\norder = ['engine']")
    path = write_scenario(tmp_path, text, fmu_dir)
    assert build_system(load(path)).order == ("engine", "airframe")


# ------------------------------------------------------------------ trim and value layers
@pytest.mark.parametrize("method", ["gauss-seidel", "jacobi"])
def test_open_loop_stays_at_the_trim(open_loop, method):
    sc = replace(open_loop, algorithm=replace(open_loop.algorithm, method=method))
    state, ports, data = run_rows(sc)
    assert state.status == "completed", state.message
    assert np.all(np.isfinite(data))
    assert np.ptp(column(ports, data, "airframe.airspeed_mps")) < 1e-9
    assert np.ptp(column(ports, data, "airframe.altitude_m")) < 1e-8
    assert np.ptp(column(ports, data, "airframe.elevator_rad")) < 1e-12  # command held at the trim


def test_trim_values_match_the_flight_model_trim(open_loop):
    values, record = initial_values(build_system(open_loop))
    point = trim(Aircraft.with_engine("complex"), 54.0, 2438.0)
    assert values[Port("airframe", "alpha_start_rad")] == pytest.approx(point.alpha_rad, abs=1e-12)
    assert values[Port("airframe", "elevator_cmd_rad")] == pytest.approx(point.elevator_rad, abs=1e-12)
    assert values[Port("engine", "throttle_norm")] == pytest.approx(point.throttle_norm, abs=1e-9)
    assert record["throttle_norm"] == values[Port("engine", "throttle_norm")]


def test_trim_leaves_connected_inputs_to_their_connections(tmp_path, fmu_dir):
    values, _ = initial_values(build_system(load(copy_scenario("cruise", tmp_path, fmu_dir))))
    assert Port("airframe", "elevator_cmd_rad") not in values
    assert Port("engine", "throttle_norm") not in values
    assert Port("autopilot", "throttle_trim_norm") in values


def test_value_layers(tmp_path, fmu_dir):
    """parameter file < inline < trim < start_values < --set."""
    (tmp_path / "p.toml").write_text("[parameters]\nmass_kg = 150.0\naltitude_start_m = 100.0\n")
    text = OPEN_LOOP.replace('fmu = "{fmus}/Airframe.fmu"',
                             'fmu = "{fmus}/Airframe.fmu"\nparameter_file = "p.toml"\n'
                             'parameters = { mass_kg = 190.0 }')
    sc = load(write_scenario(tmp_path, text + "[initial.start_values]\n'airframe.psi_start_rad' = 0.5\n",
                             fmu_dir))
    system = build_system(sc)
    assert system.parameters["airframe"]["mass_kg"] == 190.0            # inline beats the file
    values, rec = initial_values(system)
    assert values[Port("airframe", "altitude_start_m")] == 2438.0       # the trim beats both
    assert values[Port("airframe", "psi_start_rad")] == 0.5
    light = trim(Aircraft(Aircraft.with_engine("complex").engine,
                          replace(Aircraft.with_engine("complex").airframe, mass_kg=190.0)), 54, 2438)
    assert rec["alpha_deg"] == pytest.approx(math.degrees(light.alpha_rad))  # trimmed at 190 kg
    values, _ = initial_values(build_system(sc.with_setting(Port("airframe", "altitude_start_m"), 3000.0)))
    assert values[Port("airframe", "altitude_start_m")] == 3000.0       # --set beats the trim


@pytest.mark.parametrize("port, expected", [
    ("airframe.altitude_m", "not a tunable or fixed parameter or an unconnected input"),
    ("airframe.thrust_N", "is connected from engine.thrust_N"),
    ("airframe.wingspan", "has no variable 'wingspan'"),
])
def test_bad_settings(open_loop, port, expected):
    instance, variable = port.split(".")
    with pytest.raises(UserError, match=expected):
        build_system(open_loop.with_setting(Port(instance, variable), 1.0))


def test_setting_an_unconnected_input(open_loop):
    sc = open_loop.with_setting(Port("airframe", "elevator_cmd_rad"), math.radians(-4.0))
    values, _ = initial_values(build_system(sc))
    assert values[Port("airframe", "elevator_cmd_rad")] == pytest.approx(math.radians(-4.0))


def test_trim_roles_must_have_the_trim_variables(tmp_path, fmu_dir):
    sc = load(write_scenario(tmp_path, OPEN_LOOP, fmu_dir)).with_fmu("engine", fmu_dir / "Autopilot.fmu")
    with pytest.raises(UserError):  # the connections fail first; without them the trim check
        build_system(sc)
    sc = replace(sc, connections=())
    with pytest.raises(UserError, match="initial.engine: instance 'engine' .* is not an engine"):
        build_system(sc)


# ------------------------------------------------------------------ references
def test_reference_applied_at_its_communication_point(tmp_path, fmu_dir):
    extra = """
[[references]]
variable = "autopilot.airspeed_ref_mps"
time_s = 1.0
value = 58.0

[record]
variables = ["autopilot.airspeed_ref_mps", "airframe.airspeed_mps", "autopilot.throttle_cmd_norm"]
"""
    path = copy_scenario("cruise", tmp_path, fmu_dir, extra=extra)
    state, ports, data = run_rows(load(path).with_stop_time(1.5))
    assert state.status == "completed", state.message
    t, ref = data[:, 0], column(ports, data, "autopilot.airspeed_ref_mps")
    # the sample at 1.0 s ends the step before the event; the step from 1.0 s has it
    assert np.all(ref[t < 1.0 + 1e-9] == 54.0) and np.all(ref[t > 1.0 + 1e-9] == 58.0)
    throttle = column(ports, data, "autopilot.throttle_cmd_norm")
    assert np.ptp(throttle[t < 1.0 + 1e-9]) < 1e-9 and throttle[-1] > throttle[0] + 0.01


def test_reference_on_a_connected_input_is_refused(tmp_path, fmu_dir):
    extra = "\n[[references]]\nvariable = 'engine.throttle_norm'\ntime_s = 1.0\nvalue = 1.0\n"
    with pytest.raises(UserError, match=r"\[\[references\]\] 1 \(line 87\): variable: engine.throttle_norm is connected"):
        build_system(load(copy_scenario("cruise", tmp_path, fmu_dir, extra=extra)))


def test_degree_reference_needs_a_variable_in_rad(tmp_path, fmu_dir):
    extra = "\n[[references]]\nvariable = 'engine.throttle_norm'\ntime_s = 1.0\nvalue_deg = 1.0\n"
    with pytest.raises(UserError, match="delta_deg/value_deg need a variable in rad"):
        build_system(load(copy_scenario("open_loop", tmp_path, fmu_dir, extra=extra)))


# ------------------------------------------------------------------ failures
def test_failure_mid_run_keeps_the_results(open_loop, tmp_path):
    """Start 15 m under the airframe's altitude_max_m, climbing: the airframe FMU
    refuses the step that leaves it (fmi2Discard)."""
    sc = (open_loop.with_stop_time(5.0).with_setting(Port("airframe", "altitude_start_m"), 10985.0)
          .with_setting(Port("airframe", "altitude_max_m"), 11000.0)
          .with_setting(Port("airframe", "theta_start_rad"), 0.4))
    out = tmp_path / "run"
    state = run_into(build_system(sc), out, progress=False).state
    assert state.status == "failed"
    assert "instance 'airframe'" in state.message and "discard" in state.message
    assert "11000" in state.message                       # the FMU's own log message
    assert 0.2 < state.time_s < 4.0
    data = read_results(out / "results.csv")
    assert len(data["time_s"]) == state.steps + 1 and data["time_s"][-1] == pytest.approx(state.time_s)
    rec = json.loads((out / "run.json").read_text())
    assert rec["status"] == "failed" and rec["message"] == state.message
    assert rec["time_reached_s"] == pytest.approx(state.time_s)
    assert any("11000" in m for m in rec["fmu_log"]["airframe"])
    assert rec["settings"] == {"airframe.altitude_start_m": 10985.0, "airframe.altitude_max_m": 11000.0,
                               "airframe.theta_start_rad": 0.4}


# ------------------------------------------------------------------ monolithic reference
def test_monolithic_model_holds_the_trim():
    point = trim(Aircraft.with_engine("simple"), 54.0, 2438.0)
    r = monolithic.simulate("simple", point, None, 1.0, 0.01)
    assert np.ptp(r["airspeed_mps"]) < 1e-9 and np.ptp(r["altitude_m"]) < 1e-8
    assert r["thrust_N"][0] == pytest.approx(point.thrust_N)


def test_monolithic_commands():
    point = trim(Aircraft.with_engine("complex"), 54.0, 2438.0)
    cmd = monolithic.piecewise(point.elevator_rad, [(0.5, point.elevator_rad - 0.03)])
    r = monolithic.simulate("complex", point, {"elevator_cmd_rad": cmd}, 1.0, 0.005)
    t = r["time_s"]
    assert np.all(r["elevator_rad"][t <= 0.5] == point.elevator_rad)
    assert r["elevator_rad"][-1] == pytest.approx(point.elevator_rad - 0.03, abs=1e-4)
    assert r["q_radps"][-1] > 0.01  # trailing edge up: nose up
    with pytest.raises(ValueError):
        monolithic.simulate("complex", point, {"flaps": cmd}, 1.0, 0.005)


def _check_convergence(points, absolute=1e-4):
    orders = convergence.observed_orders(points)
    errors = [p.error for p in points]
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    assert all(0.7 < q < 2.5 for q in orders), orders
    assert points[-1].step_s == 0.005
    # small: in m/s, deg, deg/s and m, and against each signal's own excursion
    assert all(e < absolute for e in points[-1].errors.values()), points[-1].errors
    assert all(r < 1e-4 for r in points[-1].relative.values()), points[-1].relative
    return orders


def test_cosimulation_converges_to_the_monolithic_model(open_loop):
    """Elevator doublet (-2, +2 deg about the trim, 1 s each) on the open loop,
    4 s, communication steps 0.04 ... 0.005 s (docs/master.md)."""
    points, mono = convergence.convergence(open_loop.with_stop_time(4.0), "complex")
    orders = _check_convergence(points)
    assert np.ptp(mono["theta_rad"]) > math.radians(2.0)  # a real manoeuvre, not a trim hold
    print("errors", [f"{p.step_s:g}: {p.error:.3g}" for p in points], "orders", orders)


@pytest.mark.slow
@pytest.mark.parametrize("engine, fmu", [("complex", "EngineComplex.fmu"), ("simple", "EngineSimple.fmu")])
@pytest.mark.parametrize("method", ["gauss-seidel", "jacobi"])
def test_cosimulation_converges_long(open_loop, fmu_dir, engine, fmu, method):
    sc = open_loop.with_fmu("engine", fmu_dir / fmu).with_stop_time(20.0)
    sc = replace(sc, algorithm=replace(sc.algorithm, method=method))
    points, _ = convergence.convergence(sc, engine)
    _check_convergence(points, absolute=1e-3)


# ------------------------------------------------------------------ what is read and set per step
def test_outputs_nobody_reads_are_recorded_only_when_asked_and_right(tmp_path, fmu_dir):
    """The master gets only connected outputs after each doStep; a recorded output
    that is not connected (the airframe's load factors, computed on request) is read
    when a sample is taken and shows steady level flight: the specific force balances
    gravity, so in body axes n = (sin theta, 0, -cos theta)."""
    extra = """
[record]
variables = ["airframe.load_factor_x", "airframe.load_factor_y", "airframe.load_factor_z",
             "airframe.north_m", "engine.power_available_W", "airframe.airspeed_mps"]
"""
    sc = load(copy_scenario("cruise", tmp_path, fmu_dir, extra=extra)).with_stop_time(2.0)
    system = build_system(sc)
    master = Master(system)
    master.instantiate()
    read_per_step = master.algorithm.plan.member("airframe").outputs
    assert "load_factor_z" not in read_per_step and "north_m" not in read_per_step
    assert "airspeed_mps" in read_per_step
    master.close()
    state, ports, data = run_rows(sc)
    assert state.status == "completed", state.message
    theta = math.radians(state.initialization["theta_deg"])
    assert np.allclose(column(ports, data, "airframe.load_factor_z"), -math.cos(theta), atol=1e-9)
    assert np.allclose(column(ports, data, "airframe.load_factor_x"), math.sin(theta), atol=1e-9)
    assert np.allclose(column(ports, data, "airframe.load_factor_y"), 0.0, atol=1e-9)
    north, speed = column(ports, data, "airframe.north_m"), column(ports, data, "airframe.airspeed_mps")
    assert north[-1] == pytest.approx(2.0 * speed[0], rel=1e-6)  # straight and level at V
    assert np.all(column(ports, data, "engine.power_available_W") > 0.0)


def test_a_step_reference_is_set_once_and_a_ramp_at_every_step(tmp_path, fmu_dir, monkeypatch):
    """Reference inputs are written when their level changes (nothing else writes them)."""
    from cruisefmu.cosim import master as master_module
    extra = """
[[references]]
variable = "autopilot.airspeed_ref_mps"
time_s = 0.5
value = 56.0

[[references]]
variable = "autopilot.flight_path_ref_rad"
kind = "ramp"
time_s = 0.2
duration_s = 0.5
value = 0.01
"""
    sc = load(copy_scenario("cruise", tmp_path, fmu_dir, extra=extra)).with_stop_time(1.5)
    writes = []
    original = master_module.Instance.set

    def counting(self, variable, value):
        writes.append((variable, value))
        return original(self, variable, value)

    monkeypatch.setattr(master_module.Instance, "set", counting)
    state, ports, data = run_rows(sc)
    assert state.status == "completed", state.message
    speed_writes = [v for n, v in writes if n == "airspeed_ref_mps"]
    ramp_writes = [v for n, v in writes if n == "flight_path_ref_rad"]
    assert speed_writes[-1] == 56.0 and speed_writes.count(56.0) == 1
    assert len(ramp_writes) >= 50 - 5 and ramp_writes[-1] == pytest.approx(0.01)
    assert ramp_writes == sorted(ramp_writes)
