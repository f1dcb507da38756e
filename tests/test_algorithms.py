"""The algorithm owns the coupling (issue 30): the typed plan, the values it moves, its
options checked per algorithm, what the master tells it (inputs changed at t, the start,
the end), its report in run.json and the Result, and the choice of algorithm by name from
the command line and the API. Algorithms written for the tests are one class each
(tests/helpers/algorithms.py), named in ``ALGORITHMS`` as the package's own are."""
from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np
import pytest

from cruisefmu.api import load_scenario, open_system, simulate
from cruisefmu.cli import main
from cruisefmu.cosim.algorithms import ALGORITHMS, algorithm_class
from cruisefmu.cosim.algorithms.base import Algorithm
from cruisefmu.cosim.master import Master
from cruisefmu.cosim.records import Port
from cruisefmu.cosim.results import read_results
from cruisefmu.cosim.system import build_system
from cruisefmu.errors import UserError

from helpers import algorithms as test_algorithms
from helpers.scenario_files import copy_scenario, write_scenario

ALSO = {"watching": "helpers.algorithms:Watching",
        "ends-inside-a-step": "helpers.algorithms:EndsInsideAStep",
        "refusing": "helpers.algorithms:Refusing"}


@pytest.fixture
def more_algorithms(monkeypatch):
    for name, target in ALSO.items():
        monkeypatch.setitem(ALGORITHMS, name, target)
    test_algorithms.SEEN.clear()
    return test_algorithms.SEEN


@pytest.fixture(scope="module")
def velocity_step(fmu_dir, tmp_path_factory):
    return load_scenario(copy_scenario("velocity_step", tmp_path_factory.mktemp("vs"), fmu_dir))


def cli(capsys, *argv):
    status = main([str(a) for a in argv])
    out = capsys.readouterr()
    return status, out.out, out.err


# ------------------------------------------------------------------ the plan and the values
def test_the_plan_says_which_output_slot_feeds_which_input_slot(velocity_step):
    with open_system(velocity_step, stop_time=0.1) as m:
        plan = m.algorithm.plan
        system = m.system
        assert [member.name for member in plan.members] == list(system.order)
        assert len(plan.links) == len(system.connected) == 16
        for link in plan.links:
            assert system.connected[link.target] == link.source
            assert plan.outputs[link.output] == link.source and plan.inputs[link.input] == link.target
        assert len(set(plan.outputs)) == len(plan.outputs)
        for member in plan.members:   # each instance's runs of slots, in one batched call each
            assert plan.inputs[member.first_input:member.first_input + len(member.inputs)] == \
                tuple(Port(member.name, v) for v in member.inputs)
            assert plan.outputs[member.first_output:member.first_output + len(member.outputs)] == \
                tuple(Port(member.name, v) for v in member.outputs)
        engine = plan.member("engine")   # the thrust depends directly on airspeed and altitude
        assert engine.feedthrough["thrust_N"] == {"airspeed_mps", "altitude_m"}


def test_the_algorithm_holds_the_connected_values_the_fmus_have(velocity_step):
    with open_system(velocity_step, stop_time=0.5) as m:
        values = m.algorithm.values()   # initialized: every input set from its source
        for port, source in m.system.connected.items():
            assert values[port] == values[source] == m.get(source) == m.get(port), port
        m.simulate_until(0.3)
        values = m.algorithm.values()
        assert all(values[p] == m.get(p) for p in m.algorithm.plan.outputs)
        assert all(values[p] == m.get(p) for p in m.algorithm.plan.inputs)


# ------------------------------------------------------------------ options
def test_options_are_checked_per_algorithm_with_one_line_naming_the_key(more_algorithms):
    cls = algorithm_class("watching")
    assert cls.check_options({"rtol": 1e-4, "max_iterations": 3.0}, "s.toml: algorithm") == \
        {"rtol": 1e-4, "max_iterations": 3}
    for given, message in (({"rtol": 0.0}, r"s.toml: algorithm.rtol: expected a finite number > 0, got 0.0"),
                           ({"rtol": "1e-4"}, "algorithm.rtol: expected a finite number"),
                           ({"max_iterations": 2.5}, "algorithm.max_iterations: expected a whole number >= 1"),
                           ({"extrapolation": "cubic"}, "algorithm.extrapolation: expected one of constant, linear"),
                           ({"atol": 1.0}, "algorithm.atol: not an option of algorithm 'watching' "
                                           r"\(its options: rtol, max_iterations, extrapolation\)")):
        with pytest.raises(UserError, match=message):
            cls.check_options(given, "s.toml: algorithm")
    with pytest.raises(UserError, match=r"--rtol: not an option of algorithm 'gauss-seidel' \(its options: none\)"):
        algorithm_class("gauss-seidel").check_options({"rtol": 1e-4}, "x", {"rtol": "--rtol"})


def test_a_scenario_file_gives_the_options_of_its_algorithm(fmu_dir, tmp_path, more_algorithms):
    text = (copy_scenario("open_loop", tmp_path, fmu_dir).read_text()
            .replace('method = "gauss-seidel"', 'method = "watching"\nrtol = 1e-5'))
    sc = load_scenario(write_scenario(tmp_path, text, fmu_dir, "w.toml"))
    assert sc.algorithm.options == {"rtol": 1e-5}
    assert sc.algorithm.all_options == {"rtol": 1e-5, "max_iterations": 10, "extrapolation": "constant"}
    bad = {'rtol = 1e-5': "algorithm.rtol: expected a finite number > 0, got -1",
           'tolerance = 1': "algorithm.tolerance: expected one of extrapolation, iterate_loops, "
                            "max_iterations, method, order, record_stride, rtol, start_time_s, "
                            "step_s, stop_time_s (unknown key)"}
    for key, message in bad.items():
        wrong = text.replace("rtol = 1e-5", key if key != "rtol = 1e-5" else "rtol = -1")
        with pytest.raises(UserError, match=re.escape(message)):
            load_scenario(write_scenario(tmp_path, wrong, fmu_dir, "bad.toml"))
    gs = text.replace('method = "watching"', 'method = "gauss-seidel"')
    with pytest.raises(UserError, match=r"bad.toml: algorithm.rtol: only used with method = "
                                        r"'watching' \(method is 'gauss-seidel'\)"):
        load_scenario(write_scenario(tmp_path, gs, fmu_dir, "bad.toml"))


def test_another_algorithm_leaves_out_the_options_it_does_not_take_with_a_note(
        fmu_dir, tmp_path, more_algorithms):
    text = (copy_scenario("open_loop", tmp_path, fmu_dir).read_text()
            .replace('method = "gauss-seidel"', 'method = "watching"\nrtol = 1e-5'))
    sc = load_scenario(write_scenario(tmp_path, text, fmu_dir, "w.toml"))
    jacobi = sc.with_algorithm("jacobi")
    assert jacobi.algorithm.method == "jacobi" and jacobi.algorithm.options == {}
    assert jacobi.notes == ("--algorithm jacobi: the scenario's algorithm.rtol = 1e-05 is not an "
                            "option of jacobi; left out",)
    with pytest.raises(UserError, match=r"algorithm_options= 'rtol': expected a finite number > 0"):
        simulate(sc, algorithm_options={"rtol": -1.0})
    with pytest.raises(UserError, match=r"^algorithm=: expected one of gauss-seidel, jacobi, .*got 'rk4'$"):
        simulate(sc, algorithm="rk4")


# ------------------------------------------------------------------ what the master tells it
def test_the_algorithm_learns_of_inputs_the_master_changed_before_the_step(
        velocity_step, more_algorithms):
    """The reference step at 1 s is written once, before the step from 1 s; a value set by
    hand between steps is told at the next step; the start and the end are told too."""
    seen = more_algorithms
    sc = velocity_step.with_algorithm("watching").with_stop_time(2.0)
    result = simulate(sc)
    told = [s for s in seen if s[0] == "inputs_changed"]
    assert told == [("inputs_changed", pytest.approx(1.0), ("autopilot.airspeed_ref_mps",))]
    assert seen[0] == ("start", 0.0) and seen[-1] == ("close", 3)
    assert result.algorithm_report == {"steps": 200, "inputs_changed": 1}
    plain = simulate(velocity_step, stop_time=2.0)
    for name in plain.names:   # Gauss-Seidel underneath: the same numbers
        assert np.array_equal(plain[name], result[name]), name
    seen.clear()
    with open_system(velocity_step, algorithm="watching", stop_time=0.5) as m:
        m.step()
        m.set("autopilot.flight_path_ref_rad", 0.01)
        m.step()
        assert [s for s in seen if s[0] == "inputs_changed"] == [
            ("inputs_changed", pytest.approx(0.01), ("autopilot.flight_path_ref_rad",))]


def test_an_algorithm_that_knows_when_inside_a_step_the_run_ended_moves_the_time_there(
        velocity_step, more_algorithms):
    sc = velocity_step.with_algorithm("ends-inside-a-step", {"end_at_s": 0.5}, "algorithm=")
    result = simulate(sc, stop_time=1.0)
    assert result.status == "terminated" and "ended by the test algorithm" in result.message
    assert result.state.time_s == pytest.approx(0.505)
    assert result.time_s[-1] == pytest.approx(0.505) and result.time_s[-2] == pytest.approx(0.5)


def test_an_algorithm_refuses_a_system_it_cannot_run_before_anything_loads(
        velocity_step, more_algorithms):
    with pytest.raises(UserError, match="algorithm 'refusing': runs one instance, the system has 3"):
        build_system(velocity_step.with_algorithm("refusing"))


def test_a_new_algorithm_is_one_class_over_the_interface():
    for name in ALGORITHMS:
        cls = algorithm_class(name)
        assert issubclass(cls, Algorithm) and cls.name == name
        assert cls.do_step is not Algorithm.do_step


# ------------------------------------------------------------------ choosing it, its report
def test_run_algorithm_jacobi_records_it_and_its_report_in_run_json(fmu_dir, tmp_path, capsys,
                                                                    monkeypatch):
    scenario = copy_scenario("velocity_step", tmp_path, fmu_dir)
    monkeypatch.chdir(tmp_path)
    status, out, err = cli(capsys, "run", scenario, "--algorithm", "jacobi", "--stop-time", 1.5,
                           "--quiet", "--no-plots")
    assert status == 0, err
    folder = tmp_path / "out" / "velocity_step.stop-1.5s.jacobi"   # not over the Gauss-Seidel run's
    record = json.loads((folder / "run.json").read_text())
    assert record["algorithm"]["method"] == "jacobi" and record["algorithm"]["options"] == {}
    assert record["algorithm_report"] == {"steps": 150}
    assert read_results(folder / "results.csv").algorithm_report == {"steps": 150}
    sc = load_scenario(scenario)
    same = simulate(replace(sc, algorithm=replace(sc.algorithm, method="jacobi")), stop_time=1.5)
    data = read_results(folder / "results.csv")
    assert np.array_equal(data["airframe.airspeed_mps"], same["airframe.airspeed_mps"])


def test_an_unknown_algorithm_is_one_line_and_exit_status_2(fmu_dir, tmp_path, capsys):
    scenario = copy_scenario("open_loop", tmp_path, fmu_dir)
    for command in (["run", scenario, "--no-plots"], ["compare", scenario, "--swap-each",
                                                      f"engine={fmu_dir / 'EngineSimple.fmu'}"]):
        status, _, err = cli(capsys, *command, "--algorithm", "rk4")
        assert status == 2
        assert err.strip().splitlines() == [
            f"cruisefmu {command[0]}: error: --algorithm: expected one of gauss-seidel, jacobi, got 'rk4'"]


def test_the_master_runs_the_algorithm_the_api_names(velocity_step):
    with open_system(velocity_step, algorithm="jacobi", stop_time=0.2) as m:
        assert m.algorithm.name == "jacobi"
        m.simulate_until(0.2)
        assert m.algorithm.report() == {"steps": 20}
    assert m.state.algorithm_report == {"steps": 20}
    state = Master(build_system(velocity_step.with_stop_time(0.1))).run()
    assert state.algorithm_report == {"steps": 10}


def test_export_fmu_refuses_an_algorithm_its_container_cannot_step(velocity_step, tmp_path,
                                                                  more_algorithms):
    from cruisefmu.api import export_fmu
    with pytest.raises(UserError, match="export: the FMU container steps its children by "
                                        "Gauss-Seidel or Jacobi at a fixed step, with no options; "
                                        ".* uses 'watching'"):
        export_fmu(velocity_step.with_algorithm("watching"), tmp_path / "x.fmu")


def test_the_algorithm_and_its_options_go_through_an_ssp_package(velocity_step, tmp_path,
                                                                 more_algorithms):
    from cruisefmu.cosim.ssp.write import export_ssp
    sc = velocity_step.with_algorithm("watching", {"rtol": 1e-6, "extrapolation": "linear"})
    path = export_ssp(sc.with_stop_time(0.1), tmp_path / "w.ssp")
    back = load_scenario(path).algorithm
    assert back.method == "watching" and back.options == {"rtol": 1e-6, "extrapolation": "linear"}
