"""What a script writer relies on: errors that name the Python argument and share one
base class, exceptions of their own callbacks coming back with their traceback, results
read back as the same Result, the system's variables before a run, provenance in
run.json, references recorded and drawn, times checked, progress in a log."""
from __future__ import annotations

import io
import json
import math
import re
import subprocess
import sys
import traceback
from pathlib import Path

import pytest

import cruisefmu
from cruisefmu.cli import main
from cruisefmu.cosim.observers import Progress
from cruisefmu.cosim.results import Result
from helpers.scenario_files import ROOT, copy_scenario


@pytest.fixture(scope="module")
def cruise(fmu_dir, tmp_path_factory) -> Path:
    return copy_scenario("cruise", tmp_path_factory.mktemp("cruise"), fmu_dir)


@pytest.fixture(scope="module")
def velocity_step(fmu_dir, tmp_path_factory) -> Path:
    return copy_scenario("velocity_step", tmp_path_factory.mktemp("vs"), fmu_dir)


# ---------------------------------------------------------------- errors speak Python
@pytest.mark.parametrize("changes, named", [
    (dict(set={"airframe.mass_kg": math.nan}), "set= airframe.mass_kg=nan"),
    (dict(set={"airframe.lift_N": 1.0}), "set= airframe.lift_N: Airframe.fmu has no variable"),
    (dict(set={"airframe": 1.0}), "set= 'airframe': expected 'instance.variable'"),
    (dict(stop_time=0.0), "stop_time=0: expected a stop time after"),
    (dict(record=["engine.foo"]), "record= 'engine.foo': EngineComplex.fmu has no variable 'foo'"),
    (dict(swap={"engine": "."}), "swap= engine=...: "),
    (dict(swap={"wing": "x.fmu"}), "swap= wing=...: no instance 'wing'"),
    (dict(signals={"autopilot.foo": math.sin}), "signals= autopilot.foo: Autopilot.fmu has no"),
])
def test_api_errors_name_the_argument(cruise, changes, named):
    with pytest.raises(cruisefmu.UserError) as caught:
        cruisefmu.simulate(cruise, **{"stop_time": 1.0, **changes})
    assert isinstance(caught.value, cruisefmu.CruisefmuError)
    message = str(caught.value)
    assert message.startswith(named) or named in message, message
    assert "--" not in message.split(":")[0]  # no command-line option in the Python API


def test_a_folder_given_as_an_fmu_is_named_as_a_folder(cruise, fmu_dir, capsys):
    with pytest.raises(cruisefmu.UserError, match=rf"{fmu_dir} is a folder, expected an FMU file"):
        cruisefmu.simulate(cruise, swap={"engine": fmu_dir})
    assert main(["run", str(cruise), "--swap", f"engine={fmu_dir}", "--quiet"]) == 2
    assert "--swap engine=...: " in capsys.readouterr().err
    assert main(["compare", str(cruise), "--swap-each",
                 f"engine={fmu_dir / 'EngineSimple.fmu'},{fmu_dir}", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--swap-each engine=...: {fmu_dir} is a folder, expected an FMU file" in err


def test_an_fmu_given_as_a_scenario_is_named_as_an_fmu(fmu_dir, tmp_path, capsys):
    fmu = fmu_dir / "Airframe.fmu"
    assert main(["run", str(fmu), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{fmu}: is an FMU, expected a scenario file" in err and "codec" not in err
    renamed = tmp_path / "airframe.toml"
    renamed.write_bytes(fmu.read_bytes())
    assert main(["run", str(renamed), "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert "is a zip file, expected a scenario file" in capsys.readouterr().err
    assert main(["run", str(tmp_path), "--quiet"]) == 2
    assert "is a folder, expected a scenario file" in capsys.readouterr().err


def test_connection_blocks_are_numbered_from_1_with_their_line(cruise, tmp_path):
    text = cruise.read_text().replace('from = "airframe.theta_rad"', 'from = "airframe.theta"')
    path = cruise.with_name("theta.toml")  # beside the design the scenario names
    path.write_text(text)
    headers = [n for n, line in enumerate(text.splitlines(), 1) if line == "[[connections]]"]
    block = next(k for k, n in enumerate(headers)
                 if 'airframe.theta"' in text.splitlines()[n])  # the line after the header
    with pytest.raises(cruisefmu.UserError) as caught:
        cruisefmu.simulate(path)
    assert f"[[connections]] {block + 1} (line {headers[block]}): from: " in str(caught.value)
    assert block + 1 == 14


@pytest.mark.parametrize("speed, altitude, blamed", [(5.0, 2438.0, "speed 5 m/s is too slow"),
                                                     (54.0, 30000.0, "altitude_m=30000.0"),
                                                     (54.0, 10500.0, "power is insufficient")])
def test_an_impossible_trim_raises_naming_the_keys_and_the_limit(cruise, fmu_dir, speed,
                                                                 altitude, blamed):
    """From a file: the file and its initial.* keys; from Python: the TrimInitializer."""
    text = cruise.read_text().replace("airspeed_mps = 54.0", f"airspeed_mps = {speed}").replace(
        "altitude_m = 2438.0", f"altitude_m = {altitude}")
    path = cruise.with_name(f"trim_{speed:g}_{altitude:g}.toml")
    path.write_text(text)
    with pytest.raises(cruisefmu.UserError) as caught:
        cruisefmu.simulate(path, stop_time=1.0)
    message = str(caught.value)
    assert message.startswith(f"{path}: initial.airspeed_mps = {speed:g}, initial.altitude_m = "
                              f"{altitude:g}, initial.flight_path_deg = 0: no steady flight: ")
    assert blamed in message and caught.value.result.status == "failed"
    builder = cruisefmu.SystemBuilder("ol", stop_time_s=1.0)
    builder.add("airframe", fmu_dir / "Airframe.fmu").add("engine", fmu_dir / "EngineComplex.fmu")
    builder.connect("engine.thrust_N", "airframe.thrust_N")
    builder.initializer(cruisefmu.TrimInitializer(speed, altitude, autopilot=None))
    with pytest.raises(cruisefmu.UserError, match=rf"TrimInitializer\(airspeed_mps={speed:g}, "
                                                  rf"altitude_m={altitude:g}.*: no steady flight: "):
        cruisefmu.simulate(builder)


# ---------------------------------------------------------------- the caller's own code
def test_an_exception_in_a_signal_function_propagates_with_its_traceback(cruise):
    def reference(t_s):
        if t_s >= 1.0:
            return {}["missing"]
        return 0.0

    with pytest.raises(KeyError) as caught:
        cruisefmu.simulate(cruise, stop_time=2.0,
                           signals={"autopilot.flight_path_ref_rad": reference})
    frames = traceback.extract_tb(caught.value.__traceback__)
    assert frames[-1].name == "reference"  # the caller's own line
    result = caught.value.result
    assert result.status == "failed" and "KeyError" in result.message
    assert result.time_s[-1] == pytest.approx(1.0) and len(result.time_s) == 101


def test_an_exception_in_an_event_action_propagates_and_run_json_says_failed(cruise, tmp_path):
    def action(master):
        raise RuntimeError("the action failed")

    with pytest.raises(RuntimeError, match="the action failed") as caught:
        cruisefmu.run(cruise, tmp_path / "out", stop_time=2.0,
                      events=[cruisefmu.TimedEvent(0.5, action)])
    assert traceback.extract_tb(caught.value.__traceback__)[-1].name == "action"
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["status"] == "failed" and "RuntimeError" in record["message"]
    rows = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 51  # t = 0 .. 0.5 s, the rows so far kept


def test_times_off_the_run_are_errors_with_the_values(cruise):
    with pytest.raises(cruisefmu.UserError, match=r"TimedEvent\(1.005\): not a communication "
                                                  r"point .* the nearest are 1 and 1.01 s"):
        cruisefmu.simulate(cruise, stop_time=2.0, events=[cruisefmu.TimedEvent(1.005, print)])
    with pytest.raises(cruisefmu.UserError, match=r"TimedEvent\(3.0\): outside the run, 0..2 s"):
        cruisefmu.simulate(cruise, stop_time=2.0, events=[cruisefmu.TimedEvent(3.0, print)])
    with cruisefmu.open_system(cruise, stop_time=2.0) as system:
        with pytest.raises(cruisefmu.UserError, match=r"simulate_until\(3\): past the stop time, "
                                                      r"stop_time_s=2"):
            system.simulate_until(3.0)
        assert system.time_s == 0.0
        assert system.simulate_until(2.0) == pytest.approx(2.0)
        with pytest.raises(cruisefmu.UserError, match=r"step\(\): the system is at its stop time"):
            system.step()


def test_a_system_stepped_by_hand_records_what_simulate_records(cruise):
    """record() then result(): the samples of stepping by hand, setting the reference at
    1 s, are those of simulate with the same change as a timed event, bit for bit."""
    ref = "autopilot.airspeed_ref_mps"
    with cruisefmu.open_system(cruise, stop_time=1.5) as system:
        system.record("airframe.airspeed_mps", "engine.thrust_N")
        system.simulate_until(1.0)
        system.set(ref, 58.0)
        assert system.step(0.25) == pytest.approx(1.25)
        system.step()
        system.step(0.24)
    by_hand = system.result()
    want = cruisefmu.simulate(cruise, stop_time=1.5, record=["airframe.airspeed_mps",
                                                             "engine.thrust_N"],
                              events=[cruisefmu.TimedEvent(1.0, lambda m: m.set(ref, 58.0))])
    assert by_hand.status == "completed" and len(by_hand.time_s) == 151
    assert by_hand.units == want.units
    for name in want:
        assert (by_hand[name] == want[name]).all(), name


def test_stepping_by_hand_refuses_going_back_odd_steps_and_calls_after_the_with_block(cruise):
    with cruisefmu.open_system(cruise, stop_time=1.0) as system:
        system.simulate_until(0.5)
        with pytest.raises(cruisefmu.UserError, match=r"simulate_until\(0.2\): behind the "
                                                      r"current time, t=0.5 s"):
            system.simulate_until(0.2)
        with pytest.raises(cruisefmu.UserError, match=r"step\(0.005\): expected a whole number "
                                                      r"of communication steps of step_s=0.01 s"):
            system.step(0.005)
        with pytest.raises(cruisefmu.UserError, match="Airframe.fmu has no variable 'nothing'"):
            system.record("airframe.nothing")
        system.record()
        system.step(0.1)
    assert system.result().status == "stopped" and system.result().time_s[-1] == pytest.approx(0.6)
    for call in (lambda: system.get("airframe.airspeed_mps"), lambda: system.step(),
                 lambda: system.simulate_until(0.8), lambda: system.set("autopilot.airspeed_ref_mps", 1.0)):
        with pytest.raises(cruisefmu.UserError, match="the system is closed .* at t=0.6 s"):
            call()


# ---------------------------------------------------------------- results
def test_read_results_gives_the_same_result_as_the_run(velocity_step, tmp_path):
    done = cruisefmu.run(velocity_step, tmp_path / "out", stop_time=2.0, figures=False)
    back = cruisefmu.read_results(tmp_path / "out" / "results.csv")
    assert isinstance(back, Result)
    assert back.names == done.result.names and back.units == done.result.units
    assert back.status == "completed" and back.name == "velocity_step"
    for name in back:
        assert (back[name] == done.result[name]).all(), name
    figure = back.plot(["airframe.airspeed_mps"], path=tmp_path / "v.png")
    assert (tmp_path / "v.png").stat().st_size > 0 and figure.axes[0].get_ylabel().endswith("[m/s]")
    back.to_csv(tmp_path / "again.csv")
    assert (tmp_path / "again.csv").read_text() == (tmp_path / "out" / "results.csv").read_text()


def test_read_results_takes_the_run_folder_run_returns(velocity_step, tmp_path):
    done = cruisefmu.run(velocity_step, tmp_path / "out", stop_time=0.5, figures=False)
    back = cruisefmu.read_results(done.out_dir)
    assert back.status == "completed" and back.names == done.result.names
    assert (back["airframe.airspeed_mps"] == done.result["airframe.airspeed_mps"]).all()


def test_results_without_their_run_json_have_an_unknown_status(velocity_step, tmp_path):
    cruisefmu.simulate(velocity_step, stop_time=0.2).to_csv(tmp_path / "results.csv")
    back = cruisefmu.read_results(tmp_path / "results.csv")
    assert back.status == "unknown" and not back.ok and "no run.json" in back.message


@pytest.mark.parametrize("make, why", [
    (lambda p: p.mkdir(), "a folder without results.csv, expected a run folder"),
    (lambda p: p.write_bytes(b"\xff\xfe\x00"), "not a results.csv (not UTF-8 text)"),
    (lambda p: p.write_text("time_s [s],a [m]\n0.0,1.0\n0.1\n"), "a row without 2 values"),
])
def test_read_results_of_anything_else_is_one_line_naming_it(tmp_path, make, why):
    make(tmp_path / "thing")
    with pytest.raises(cruisefmu.UserError, match=re.escape(why)) as caught:
        cruisefmu.read_results(tmp_path / "thing")
    assert str(tmp_path / "thing") in str(caught.value) and "\n" not in str(caught.value)


def test_a_signal_that_is_not_a_function_names_signals_and_what_it_expects(velocity_step):
    with pytest.raises(cruisefmu.UserError, match=r"signals= \{'autopilot.airspeed_ref_mps': "
                       r"58.0\}: expected a function of the time t_s .* a constant is set="):
        cruisefmu.simulate(velocity_step, signals={"autopilot.airspeed_ref_mps": 58.0})


def test_to_dataframe_needs_the_pandas_extra_and_says_so(velocity_step, monkeypatch):
    result = cruisefmu.simulate(velocity_step, stop_time=0.5, record=["airframe.airspeed_mps"])
    pytest.importorskip("pandas")
    frame = result.to_dataframe()
    assert list(frame.columns) == ["airframe.airspeed_mps"] and frame.index.name == "time_s"
    assert frame.attrs["units"]["airframe.airspeed_mps"] == "m/s"
    monkeypatch.setitem(sys.modules, "pandas", None)  # as if not installed
    with pytest.raises(ImportError, match=r"pip install 'cruisefmu\[pandas\]'"):
        result.to_dataframe()


def test_the_pandas_extra_is_pinned():
    text = (ROOT / "pyproject.toml").read_text()
    assert re.search(r'^pandas = \["pandas==[0-9.]+"\]$', text, re.M)


def test_run_json_holds_the_times_version_and_commit(cruise, tmp_path):
    cruisefmu.run(cruise, tmp_path / "out", stop_time=0.5, figures=False)
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    stamp = r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ$"
    assert re.match(stamp, record["started_utc"]) and re.match(stamp, record["finished_utc"])
    assert record["started_utc"] <= record["finished_utc"]
    assert record["cruisefmu_version"] == cruisefmu.__version__
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True)
    if head.returncode == 0:
        assert record["commit"].startswith(head.stdout.strip())


def test_references_are_recorded_and_drawn_dashed(velocity_step, tmp_path, monkeypatch):
    from cruisefmu.flight import figures
    drawn = {}
    outputs_figure = figures.outputs_figure

    def spy(variants, path, title=None, references=None, svg=False):
        drawn["references"] = references
        return outputs_figure(variants, path, title=title, references=references, svg=svg)

    monkeypatch.setattr(figures, "outputs_figure", spy)
    done = cruisefmu.run(velocity_step, tmp_path / "out", stop_time=2.0)
    ref = done.result["autopilot.airspeed_ref_mps"]  # recorded without a record list
    assert ref[0] == pytest.approx(54.0) and ref[-1] == pytest.approx(58.0)
    t, values = drawn["references"]["airspeed_mps"]
    assert (values == ref).all()
    fig, axes = figures.build_outputs({"run": done.result}, drawn["references"])
    lines = [ln for ln in axes[0].get_lines() if ln.get_gid() == "reference"]
    assert len(lines) == 1 and lines[0].get_linestyle() == "--"


def test_system_variables_lists_every_instance_with_causality_and_units(cruise, capsys):
    from cruisefmu.cosim.system import build_system
    variables = build_system(cruisefmu.load_scenario(cruise)).variables()
    instances = {r["instance"] for r in variables}
    assert instances == {"airframe", "engine", "autopilot"}
    by_port = {r["port"]: r for r in variables}
    thrust = by_port["airframe.thrust_N"]
    assert (thrust["causality"], thrust["variability"], thrust["unit"]) == ("input", "continuous", "N")
    assert thrust["connected_from"] == "engine.thrust_N"
    assert by_port["airframe.mass_kg"]["start"] is not None
    assert main(["inspect", str(cruise), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(variables))
    assert main(["inspect", str(cruise)]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split()[:5] == ["port", "causality", "variability", "unit", "start"]
    assert any(line.split()[:4] == ["engine.thrust_N", "output", "continuous", "N"]
               for line in table)


def test_progress_off_a_terminal_is_one_line_per_ten_percent():
    stream = io.StringIO()
    progress = Progress(3000, "vs", stream=stream)
    progress.started([], [])
    for k in range(3000):
        progress.stepped(0.01 * (k + 1))
    lines = stream.getvalue().splitlines()
    assert [int(line.split()[1].rstrip("%")) for line in lines] == list(range(10, 101, 10))
    assert "\r" not in stream.getvalue()


def test_run_progress_in_a_log_has_no_carriage_returns(cruise, tmp_path, capsys):
    assert main(["run", str(cruise), "--stop-time", "1", "--no-plots", "--out",
                 str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert "\r" not in err and err.count("%") == 10
