"""What the master checks against the FMUs' model descriptions before and while it runs
(the generic layer: it knows no aircraft, the ranges and dependencies come from the XML):

* an algebraic loop of direct feedthrough (ModelStructure/Outputs) among the connections is
  one line naming the variables around it, before any FMU is loaded (exit 2 from the CLI),
  unless the scenario says ``algorithm.iterate_loops = true``: then the initialization's
  bounded propagation iterates it;
* parameter and start values (parameter file, inline, ``--set``/``set=``,
  ``initial.start_values``) outside the min/max an FMU declares: one line naming the
  variable and its range, exit 2;
* ``Master.set`` between steps: a fixed parameter, an output, a value outside the range:
  one-line UserErrors instead of an FMU error."""
from __future__ import annotations

import pytest

from cruisefmu.api import SystemBuilder, open_system
from cruisefmu.cli import main
from cruisefmu.errors import UserError
from helpers.scenario_files import copy_scenario, write_scenario

LOOP = """
name = "loop"
[algorithm]
step_s = 0.01
stop_time_s = 0.05
{iterate}
[instances.ap]
fmu = "{fmus}/Autopilot.fmu"
[[connections]]
from = "ap.elevator_cmd_rad"
to = "ap.alpha_rad"
"""


def _autopilots(fmu_dir, *names) -> SystemBuilder:
    b = SystemBuilder("loop", stop_time_s=0.05)
    for name in names:
        b.add(name, fmu_dir / "Autopilot.fmu")
    return b


def test_a_self_loop_is_refused_before_the_run_naming_its_variables(fmu_dir):
    b = _autopilots(fmu_dir, "ap").connect("ap.elevator_cmd_rad", "ap.alpha_rad")
    with pytest.raises(UserError) as exc:
        b.system()
    message = str(exc.value)
    assert "an algebraic loop of direct feedthrough, ap.elevator_cmd_rad -> ap.alpha_rad -> " \
           "ap.elevator_cmd_rad" in message
    assert "algorithm.iterate_loops = true" in message and "\n" not in message


def test_a_loop_through_two_autopilots_is_refused_naming_every_variable_in_it(fmu_dir):
    b = _autopilots(fmu_dir, "ap1", "ap2")
    b.connect("ap1.elevator_cmd_rad", "ap2.alpha_rad").connect("ap2.elevator_cmd_rad",
                                                               "ap1.alpha_rad")
    with pytest.raises(UserError, match="ap1.elevator_cmd_rad -> ap2.alpha_rad -> "
                       "ap2.elevator_cmd_rad -> ap1.alpha_rad -> ap1.elevator_cmd_rad"):
        b.system()


def test_connections_through_inputs_without_feedthrough_are_no_loop(fmu_dir):
    """ap.aileron_cmd_rad depends on p and phi only: fed back into theta it closes no loop;
    nor does a chain through both instances and back that ends at an output nothing reads."""
    b = _autopilots(fmu_dir, "ap1", "ap2")
    b.connect("ap1.aileron_cmd_rad", "ap1.theta_rad").connect("ap1.elevator_cmd_rad",
                                                              "ap2.phi_rad")
    b.connect("ap2.aileron_cmd_rad", "ap1.beta_rad")   # feeds ap1.rudder_cmd_rad, unconnected
    assert b.system().order == ("ap1", "ap2")


def test_the_cli_refuses_a_scenario_with_a_loop_in_one_line_with_exit_status_2(fmu_dir, tmp_path,
                                                                               capsys):
    path = write_scenario(tmp_path, LOOP.replace("{iterate}", ""), fmu_dir)
    code = main(["run", str(path), "--quiet", "--no-plots", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert f"{path}: connections: an algebraic loop" in err
    assert "ap.elevator_cmd_rad -> ap.alpha_rad -> ap.elevator_cmd_rad" in err
    assert not (tmp_path / "out").exists()          # refused before anything ran


def test_a_loop_the_scenario_says_to_iterate_runs_with_the_bounded_settle(fmu_dir, tmp_path, capsys):
    """(tests/test_cosim.py: a loop that does not settle within the bound is a warning.)"""
    path = write_scenario(tmp_path, LOOP.replace("{iterate}", "iterate_loops = true"), fmu_dir)
    assert main(["run", str(path), "--quiet", "--no-plots", "--out", str(tmp_path / "out")]) == 0
    bad = write_scenario(tmp_path, LOOP.replace("{iterate}", "iterate_loops = 1"), fmu_dir,
                         "bad.toml")
    capsys.readouterr()
    assert main(["run", str(bad), "--quiet", "--no-plots", "--out", str(tmp_path / "o2")]) == 2
    assert "algorithm.iterate_loops: expected true or false, got 1" in capsys.readouterr().err


def test_a_set_value_outside_the_fmus_range_exits_2_naming_the_variable_and_range(
        fmu_dir, tmp_path, capsys):
    path = copy_scenario("cruise", tmp_path, fmu_dir)
    code = main(["run", str(path), "--set", "airframe.mass_kg=-5", "--quiet", "--no-plots",
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "--set airframe.mass_kg: airframe.mass_kg=-5.0 is outside its range [1, 10000] kg " \
           "(Airframe.fmu)" in err
    assert not (tmp_path / "out").exists()


def test_scenario_values_outside_the_fmus_range_are_refused_before_the_run(fmu_dir):
    """The SystemBuilder refuses them at the call that gives them."""
    with pytest.raises(UserError, match=r"add\('engine', .*\): parameters "
                                        r"'throttle_time_constant_s': "
                                        r"engine.throttle_time_constant_s=0.0 is outside its range "
                                        r"\[0.001, 10\] s \(EngineSimple.fmu\)"):
        SystemBuilder("ranges").add("engine", fmu_dir / "EngineSimple.fmu",
                                    parameters={"throttle_time_constant_s": 0.0})
    b = SystemBuilder("ranges").add("airframe", fmu_dir / "Airframe.fmu")
    with pytest.raises(UserError, match=r"start\('airframe.elevator_max_rad', 2.0\): "
                                        r"airframe.elevator_max_rad=2.0 is outside its range "
                                        r"\[-1.5707963267948966, 1.5707963267948966\] rad"):
        b.start("airframe.elevator_max_rad", 2.0)


def test_setting_a_fixed_parameter_after_initialization_or_an_output_is_a_user_error(fmu_dir,
                                                                                    tmp_path):
    path = copy_scenario("cruise", tmp_path, fmu_dir)
    with open_system(path, stop_time=0.05) as m:
        with pytest.raises(UserError) as exc:
            m.set("airframe.mass_kg", 300.0)
        assert str(exc.value) == ("airframe.mass_kg is a fixed parameter: set it before "
                                  "initialization (--set, set=)")
        with pytest.raises(UserError, match="airframe.altitude_m is an output: its value comes "
                                            "from the FMU"):
            m.set("airframe.altitude_m", 100.0)
        with pytest.raises(UserError, match=r"setting autopilot.throttle_trim_norm: "
                                            r"autopilot.throttle_trim_norm=1.5 is outside its "
                                            r"range \[0, 1\]"):
            m.set("autopilot.throttle_trim_norm", 1.5)
        before = m.get("autopilot.elevator_cmd_rad")
        trim = m.get("autopilot.elevator_trim_rad")
        m.set("autopilot.elevator_trim_rad", trim + 0.001)        # a tunable one: accepted
        m.step()
        assert m.get("autopilot.elevator_cmd_rad") != before
