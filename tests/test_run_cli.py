"""``cruisefmu run`` and ``cruisefmu compare`` end to end (short stop times), and a
one-line error with exit status 2 for every bad input."""
import hashlib
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from cruisefmu.cli import main
from cruisefmu.cosim.results import read_results

from helpers.scenario_files import OPEN_LOOP, ROOT, SHIPPED, copy_scenario, write_scenario

RUN_KEYS = {"cruisefmu_version", "scenario", "status", "message", "time_reached_s", "steps",
            "wall_time_s", "algorithm", "instances", "settings", "connections", "initialization",
            "start_values", "warnings", "references", "fmu_log", "results", "machine"}
ENGINES = {"complex": "EngineComplex.fmu", "simple": "EngineSimple.fmu"}


def run(capsys, *argv):
    status = main([str(a) for a in argv])
    out = capsys.readouterr()
    return status, out.out, out.err


# ------------------------------------------------------------------ runs
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenarios_run_with_both_engines(name, engine, tmp_path, fmu_dir, capsys):
    scenario = copy_scenario(name, tmp_path, fmu_dir)
    out = tmp_path / "out"
    status, stdout, err = run(capsys, "run", scenario, "--swap", f"engine={fmu_dir / ENGINES[engine]}",
                              "--stop-time", 1.5, "--out", out, "--quiet", "--no-plots")
    assert status == 0, err
    assert "status: completed" in stdout and str(out / "results.csv") in stdout
    data = read_results(out / "results.csv")
    assert data["time_s"][-1] == pytest.approx(1.5) and len(data["time_s"]) == 151
    assert all(np.all(np.isfinite(v)) for v in data.values())
    assert abs(data["airframe.airspeed_mps"][-1] - 54.0) < 1.0  # short: near the trim
    rec = json.loads((out / "run.json").read_text())
    assert rec["status"] == "completed" and rec["instances"]["engine"]["fmu_file"] == ENGINES[engine]


def test_run_writes_results_record_and_figures(tmp_path, fmu_dir, capsys, monkeypatch):
    scenario = copy_scenario("velocity_step", tmp_path, fmu_dir)
    monkeypatch.chdir(tmp_path)
    status, stdout, err = run(capsys, "run", scenario, "--stop-time", 2.0, "--quiet")
    assert status == 0, err
    out = tmp_path / "out" / "velocity_step.stop-2s"   # default: out/<scenario name>.<changes>
    for f in ("results.csv", "run.json", "outputs.png", "commands.png"):
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    assert (out / "outputs.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time_s [s]"
    assert "airframe.airspeed_mps [m/s]" in header and "engine.thrust_N [N]" in header
    assert "autopilot.throttle_cmd_norm [1]" in header
    rec = json.loads((out / "run.json").read_text())
    assert RUN_KEYS <= set(rec)
    assert rec["steps"] == 200 and rec["algorithm"]["order"] == ["airframe", "engine", "autopilot"]
    ap = rec["instances"]["autopilot"]
    assert ap["parameter_file"]["path"].endswith("designs/autopilot_complex.toml")
    assert ap["parameter_file"]["parameters"]["k_aileron_phi"] == 0.5
    assert rec["initialization"]["throttle_norm"] == pytest.approx(rec["start_values"]["engine.throttle_start_norm"])
    assert rec["references"][0]["variable"] == "autopilot.airspeed_ref_mps"
    for inst in rec["instances"].values():
        assert len(inst["sha256"]) == 64 and inst["guid"].startswith("{")


def test_swap_without_editing_the_scenario(tmp_path, fmu_dir, capsys):
    scenario = copy_scenario("velocity_step", tmp_path, fmu_dir)
    before = scenario.read_bytes()
    runs = {}
    for engine, fmu in ENGINES.items():
        out = tmp_path / engine
        argv = ["run", scenario, "--stop-time", 2.0, "--out", out, "--quiet", "--no-plots"]
        if engine == "simple":
            argv += ["--swap", f"engine={fmu_dir / fmu}"]
        assert run(capsys, *argv)[0] == 0
        runs[engine] = (read_results(out / "results.csv"), json.loads((out / "run.json").read_text()))
    assert scenario.read_bytes() == before
    (c, c_rec), (s, s_rec) = runs["complex"], runs["simple"]
    # same trim thrust, different engine: different trim throttle and thrust response
    assert c["engine.thrust_N"][0] == pytest.approx(s["engine.thrust_N"][0], rel=1e-9)
    assert abs(c["engine.throttle_position_norm"][0] - s["engine.throttle_position_norm"][0]) > 0.05
    assert np.max(np.abs(c["engine.thrust_N"] - s["engine.thrust_N"])) > 1.0
    swapped = s_rec["instances"]["engine"]
    assert swapped["fmu"] == str(fmu_dir / "EngineSimple.fmu")
    assert swapped["sha256"] == hashlib.sha256((fmu_dir / "EngineSimple.fmu").read_bytes()).hexdigest()
    assert swapped["swapped_from"] == str(fmu_dir / "EngineComplex.fmu") and swapped["model"] == "EngineSimple"
    assert c_rec["instances"]["engine"]["swapped_from"] is None


def test_set_a_parameter(tmp_path, fmu_dir, capsys):
    scenario = write_scenario(tmp_path, OPEN_LOOP, fmu_dir)
    out = tmp_path / "out"
    assert run(capsys, "run", scenario, "--set", "airframe.mass_kg=200", "--out", out,
               "--quiet", "--no-plots")[0] == 0
    rec = json.loads((out / "run.json").read_text())
    assert rec["instances"]["airframe"]["parameters"]["mass_kg"] == 200.0
    assert rec["settings"] == {"airframe.mass_kg": 200.0}
    assert rec["initialization"]["thrust_N"] > 155  # trimmed heavier than the 182 kg default (152 N)


def test_compare_writes_each_variant_and_one_figure(tmp_path, fmu_dir, capsys):
    scenario = copy_scenario("velocity_step", tmp_path, fmu_dir)
    out = tmp_path / "cmp"
    status, stdout, err = run(capsys, "compare", scenario, "--swap-each",
                              f"engine={fmu_dir / 'EngineComplex.fmu'},{fmu_dir / 'EngineSimple.fmu'}",
                              "--stop-time", 2.0, "--out", out, "--quiet")
    assert status == 0, err
    assert (out / "compare.png").stat().st_size > 10000 and str(out / "compare.png") in stdout
    for variant in ("EngineComplex", "EngineSimple"):
        rec = json.loads((out / variant / "run.json").read_text())
        assert rec["status"] == "completed" and rec["instances"]["engine"]["model"] == variant


# ------------------------------------------------------------------ failures in an FMU
def test_run_failing_in_an_fmu_exits_1_and_keeps_the_results(tmp_path, fmu_dir, capsys):
    scenario = copy_scenario("open_loop", tmp_path, fmu_dir)
    out = tmp_path / "out"
    status, stdout, err = run(capsys, "run", scenario, "--stop-time", 5.0, "--out", out, "--quiet",
                              "--set", "airframe.altitude_start_m=10985",
                              "--set", "airframe.altitude_max_m=11000",
                              "--set", "airframe.theta_start_rad=0.4")
    assert status == 1
    assert "status: failed" in stdout
    assert len(err.strip().splitlines()) == 1 and "instance 'airframe' at t=" in err and "11000" in err
    rec = json.loads((out / "run.json").read_text())
    assert rec["status"] == "failed" and "airframe" in rec["message"] and "t=0.8" in rec["message"]
    data = read_results(out / "results.csv")
    assert 50 < len(data["time_s"]) < 500 and (out / "outputs.png").is_file()


# ------------------------------------------------------------------ user errors
TYPE_MISMATCH_FMU = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Counter" guid="{00000000-0000-0000-0000-000000000001}"
  variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Counter"/>
  <ModelVariables>
    <ScalarVariable name="mode" valueReference="0" causality="output" variability="discrete"><Integer/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs><InitialUnknowns><Unknown index="1"/></InitialUnknowns></ModelStructure>
</fmiModelDescription>
"""

CONNECT = "\n[[connections]]\nfrom = '{src}'\nto = '{dst}'\n"


def _bad_cases(tmp, fmu_dir):
    """(scenario text, extra argv, expected fragments of the message)"""
    ol = OPEN_LOOP
    text_fmu = tmp / "Broken.fmu"
    text_fmu.write_text("this is not a zip file")
    counter = tmp / "Counter.fmu"
    with zipfile.ZipFile(counter, "w") as z:
        z.writestr("modelDescription.xml", TYPE_MISMATCH_FMU)
    with_counter = ol + f"[instances.counter]\nfmu = '{counter.as_posix()}'\n"
    return {
        "missing FMU": (ol.replace("Airframe.fmu", "Nope.fmu"), [], ["instances.airframe.fmu", "not found"]),
        "corrupt FMU": (ol, ["--swap", f"engine={text_fmu}"], ["--swap engine", "not a readable FMU"]),
        "unknown instance": (ol + CONNECT.format(src="wing.lift_N", dst="airframe.thrust_N"), [],
                             ["[[connections]] 4 (line ", "): from: ", "unknown instance 'wing'"]),
        "unknown variable": (ol + CONNECT.format(src="engine.torque_Nm", dst="airframe.rudder_cmd_rad"),
                             [], ["[[connections]] 4 (line ", "): from: ", "no variable 'torque_Nm'"]),
        "connected twice": (ol + CONNECT.format(src="engine.thrust_N", dst="airframe.thrust_N"), [],
                            ["[[connections]] 4 (line ", "): to: ", "already connected from engine.thrust_N"]),
        "output as input": (ol + CONNECT.format(src="engine.thrust_N", dst="airframe.alpha_rad"), [],
                            ["[[connections]] 4 (line ", "): to: ", "is an output, expected input"]),
        "unit mismatch": (ol.replace('from = "airframe.airspeed_mps"', 'from = "airframe.alpha_rad"'), [],
                          ["[[connections]] 1 (line ", "unit mismatch", "'rad'", "'m/s'"]),
        "type mismatch": (with_counter + CONNECT.format(src="counter.mode", dst="airframe.rudder_cmd_rad"),
                          [], ["[[connections]] 4 (line ", "type mismatch", "Integer", "Real"]),
        "unknown parameter": (ol.replace('fmu = "{fmus}/Airframe.fmu"',
                                         'fmu = "{fmus}/Airframe.fmu"\nparameters = { wingspan_m = 5 }'), [],
                              ["instances.airframe.parameters.wingspan_m", "no variable"]),
        "output as parameter": (ol.replace('fmu = "{fmus}/Airframe.fmu"',
                                           'fmu = "{fmus}/Airframe.fmu"\nparameters = { altitude_m = 5 }'),
                                [], ["instances.airframe.parameters.altitude_m", "not a tunable or fixed"]),
        "--set output": (ol, ["--set", "engine.thrust_N=100"], ["--set engine.thrust_N", "not a tunable"]),
        "--set unknown": (ol, ["--set", "engine.boost=1"], ["--set engine.boost", "no variable 'boost'"]),
        "--set not a number": (ol, ["--set", "airframe.mass_kg=heavy"], ["--set airframe.mass_kg=heavy",
                                                                          "not a number"]),
        "--set no value": (ol, ["--set", "airframe.mass_kg"], ["--set", "INSTANCE.VARIABLE=VALUE"]),
        "--set unknown instance": (ol, ["--set", "wing.x=1"], ["--set wing.x", "no instance 'wing'"]),
        "--swap unknown instance": (ol, ["--swap", "propeller=x.fmu"], ["--swap propeller", "no instance"]),
        "--swap no path": (ol, ["--swap", "engine"], ["--swap", "INSTANCE=PATH.fmu"]),
        "zero step": (ol.replace("step_s = 0.01", "step_s = 0.0"), [], ["algorithm.step_s", "> 0"]),
        "negative step": (ol.replace("step_s = 0.01", "step_s = -0.01"), [], ["algorithm.step_s"]),
        "stop before start": (ol.replace("stop_time_s = 1.0", "start_time_s = 2.0\nstop_time_s = 1.0"), [],
                              ["algorithm.stop_time_s", "after start_time_s=2"]),
        "--stop-time before start": (ol, ["--stop-time", "-1"], ["--stop-time", "after start_time_s=0"]),
        "malformed TOML": (ol + "\n[instances.broken\n", [], ["not valid TOML"]),
        "unknown key": (ol.replace("[algorithm]", "[algorithm]\nsolver = 'rk4'"), [],
                        ["algorithm.solver: expected one of"]),
        "missing parameter file": (ol.replace('fmu = "{fmus}/Airframe.fmu"',
                                              'fmu = "{fmus}/Airframe.fmu"\nparameter_file = "gone.toml"'),
                                   [], ["instances.airframe.parameter_file", "gone.toml", "not found"]),
        "reference on an output": (ol + "\n[[references]]\nvariable = 'airframe.alpha_rad'\ntime_s = 0.5\n"
                                   "value = 0.1\n", [], ["[[references]] 1 (line ", "): variable: ", "is an output"]),
        "record unknown": (ol + "\n[record]\nvariables = ['airframe.lift_N']\n", [],
                           ["record.variables", "no variable 'lift_N'"]),
        "trim impossible": (ol.replace("airspeed_mps = 54.0", "airspeed_mps = 120.0"), [],
                            ["power is insufficient"]),
    }


CASES = ["missing FMU", "corrupt FMU", "unknown instance", "unknown variable", "connected twice",
         "output as input", "unit mismatch", "type mismatch", "unknown parameter", "output as parameter",
         "--set output", "--set unknown", "--set not a number", "--set no value", "--set unknown instance",
         "--swap unknown instance", "--swap no path", "zero step", "negative step", "stop before start",
         "--stop-time before start", "malformed TOML", "unknown key", "missing parameter file",
         "reference on an output", "record unknown"]


@pytest.mark.parametrize("case", CASES)
def test_bad_input_is_one_line_and_exit_2(case, tmp_path, fmu_dir, capsys):
    text, argv, expected = _bad_cases(tmp_path, fmu_dir)[case]
    scenario = write_scenario(tmp_path, text, fmu_dir)
    status, stdout, err = run(capsys, "run", scenario, *argv, "--out", tmp_path / "out", "--quiet")
    assert status == 2, (stdout, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cruisefmu run: error: "), err
    for fragment in expected:
        assert fragment in lines[0], (fragment, lines[0])
    if "--" not in case:  # the scenario file is named
        assert str(scenario) in lines[0] or "--swap" in lines[0]
    assert not (tmp_path / "out" / "results.csv").exists()


@pytest.mark.parametrize("speed, altitude, blamed", [
    ("120.0", "2438.0", "power is insufficient for 120 m/s"),
    ("5.0", "2438.0", "speed 5 m/s is too slow"),
    ("54.0", "30000.0", "altitude_m=30000.0 is outside the engine models"),
])
def test_an_impossible_trim_is_bad_input_naming_the_file_and_keys(tmp_path, fmu_dir, capsys,
                                                                  speed, altitude, blamed):
    """Exit 2 with one line: the file, the initial.* keys and what limits the trim; run.json
    is final (failed, the same message)."""
    text = _bad_cases(tmp_path, fmu_dir)["trim impossible"][0].replace(
        "airspeed_mps = 120.0", f"airspeed_mps = {speed}").replace(
        "altitude_m = 2438.0", f"altitude_m = {altitude}")
    scenario = write_scenario(tmp_path, text, fmu_dir)
    status, stdout, err = run(capsys, "run", scenario, "--out", tmp_path / "out", "--quiet")
    failures = [line for line in err.strip().splitlines() if ": warning: " not in line]
    assert status == 2 and len(failures) == 1 and "Traceback" not in err, err
    for part in (str(scenario), f"initial.airspeed_mps = {float(speed):g}",
                 f"initial.altitude_m = {float(altitude):g}", "no steady flight", blamed):
        assert part in failures[0], (part, failures[0])
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["status"] == "failed" and blamed in record["message"]
    assert record["finished_utc"] is not None


def test_compare_checks_every_variant_before_running(tmp_path, fmu_dir, capsys):
    scenario = write_scenario(tmp_path, OPEN_LOOP, fmu_dir)
    status, _, err = run(capsys, "compare", scenario, "--swap-each",
                         f"engine={fmu_dir / 'EngineSimple.fmu'},{tmp_path / 'none.fmu'}",
                         "--out", tmp_path / "cmp", "--quiet")
    assert status == 2 and "none.fmu" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "cmp").exists()


def test_no_traceback_from_the_installed_command(tmp_path, fmu_dir):
    """Through the real entry point: a bad input is one line on stderr, status 2."""
    scenario = write_scenario(tmp_path, OPEN_LOOP.replace("step_s = 0.01", "step_s = 0"), fmu_dir)
    proc = subprocess.run([sys.executable, "-m", "cruisefmu", "run", str(scenario)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert "algorithm.step_s" in proc.stderr


def test_the_readmes_compare_runs_twice_into_its_folder(tmp_path, fmu_dir, capsys, monkeypatch):
    """`compare` replaces its own earlier runs (each variant's folder), as `run` does, with
    and without --out; a file where a variant's folder goes is still refused."""
    scenario = copy_scenario("velocity_step", tmp_path, fmu_dir)
    monkeypatch.chdir(tmp_path)
    each = f"engine={fmu_dir / 'EngineComplex.fmu'},{fmu_dir / 'EngineSimple.fmu'}"
    for out in ([], ["--out", "mine"]):
        for _ in range(2):
            status, stdout, err = run(capsys, "compare", scenario, "--swap-each", each,
                                      "--stop-time", 0.5, "--quiet", *out)
            assert status == 0, err
    for folder in (tmp_path / "out" / "velocity_step.stop-0.5s_compare", tmp_path / "mine"):
        assert (folder / "compare.png").is_file()
        for variant in ("EngineComplex", "EngineSimple"):
            assert json.loads((folder / variant / "run.json").read_text())["status"] == "completed"
    (tmp_path / "blocked").mkdir()
    (tmp_path / "blocked" / "EngineSimple").write_text("not a folder\n")
    status, _, err = run(capsys, "compare", scenario, "--swap-each", each, "--out", "blocked",
                         "--quiet")
    assert status == 2 and len(err.strip().splitlines()) == 1
    assert "blocked/EngineSimple is a file, in the way of the run folder EngineSimple" in err
    assert not (tmp_path / "blocked" / "EngineComplex").exists()


def test_a_stop_time_far_beyond_sense_is_refused_naming_the_numbers(tmp_path, fmu_dir, capsys,
                                                                   monkeypatch):
    """--stop-time 1e300 wrote 900 MB of results.csv in 10 minutes; now it is one line with
    the steps, the values and the way to run it anyway, and nothing is written."""
    scenario = copy_scenario("velocity_step", tmp_path, fmu_dir)
    out = tmp_path / "huge"
    status, _, err = run(capsys, "run", scenario, "--stop-time", "1e300", "--out", out, "--quiet")
    assert status == 2 and len(err.strip().splitlines()) == 1
    assert "stop time 1e+300 s: 1e+302 steps of 0.01 s" in err and "--allow-large" in err
    assert not out.exists()
    import cruisefmu
    from cruisefmu import runs
    with pytest.raises(cruisefmu.UserError, match="allow_large=True runs it anyway"):
        cruisefmu.simulate(scenario, stop_time=1e300)
    monkeypatch.setattr(runs, "MAX_STEPS", 10)   # the limit lifted, a short run shows it
    status, _, err = run(capsys, "compare", scenario, "--swap-each",
                         f"engine={fmu_dir / 'EngineSimple.fmu'}", "--stop-time", 0.2,
                         "--out", out, "--quiet")
    assert status == 2 and "20 steps of 0.01 s" in err
    for command in (["run"], ["compare", "--swap-each", f"engine={fmu_dir / 'EngineSimple.fmu'}"]):
        status, _, err = run(capsys, *command, scenario, "--stop-time", 0.2, "--out", out,
                             "--quiet", "--no-plots" if command == ["run"] else "--quiet",
                             "--allow-large")
        assert status == 0, err


def test_a_stop_time_of_zero_in_the_api_reads_stop_time_equals_zero(tmp_path, fmu_dir):
    import cruisefmu
    scenario = copy_scenario("velocity_step", tmp_path, fmu_dir)
    with pytest.raises(cruisefmu.UserError, match=r"^stop_time=0: expected a stop time after"):
        cruisefmu.simulate(scenario, stop_time=0)


def test_a_shorter_run_goes_to_a_folder_of_its_own(tmp_path, fmu_dir, capsys, monkeypatch):
    """`--stop-time 1` is a variant: it no longer overwrites the scenario's own results."""
    scenario = copy_scenario("velocity_step", tmp_path, fmu_dir)
    monkeypatch.chdir(tmp_path)
    assert run(capsys, "run", scenario, "--stop-time", 2.0, "--quiet", "--no-plots")[0] == 0
    assert run(capsys, "run", scenario, "--stop-time", 1.0, "--quiet", "--no-plots")[0] == 0
    two, one = (tmp_path / "out" / f"velocity_step.stop-{s}s" for s in (2, 1))
    assert len(read_results(two)["time_s"]) == 201 and len(read_results(one)["time_s"]) == 101
    status, _, err = run(capsys, "compare", scenario, "--swap-each",
                         f"engine={fmu_dir / 'EngineSimple.fmu'}", "--stop-time", 0.5, "--quiet")
    assert status == 0, err
    assert (tmp_path / "out" / "velocity_step.stop-0.5s_compare" / "EngineSimple").is_dir()


def test_set_initial_changes_the_trim_from_the_command_line(tmp_path, fmu_dir, capsys,
                                                            monkeypatch):
    """--set initial.airspeed_mps=60 trims at 60 m/s, as a sweep's trim axis does; the run
    has a folder of its own and run.json records the setting."""
    scenario = write_scenario(tmp_path, OPEN_LOOP, fmu_dir)
    monkeypatch.chdir(tmp_path)
    status, stdout, err = run(capsys, "run", scenario, "--set", "initial.airspeed_mps=60",
                              "--stop-time", 0.5, "--quiet", "--no-plots")
    assert status == 0, err
    (folder,) = (tmp_path / "out").glob("*.set-*")
    rec = json.loads((folder / "run.json").read_text())
    assert rec["settings"] == {"initial.airspeed_mps": 60.0}
    assert rec["initialization"]["airspeed_mps"] == 60.0
    assert read_results(folder)["airframe.airspeed_mps"][0] == pytest.approx(60.0)
    for item, said in (("initial.mass_kg=3", "the trim initializer has no number 'mass_kg' "
                                             "(expected one of airspeed_mps, altitude_m, "
                                             "flight_path_deg)"),
                       ("initial.airspeed_mps=-1", "initial.airspeed_mps: expected a number > 0")):
        status, _, err = run(capsys, "run", scenario, "--set", item, "--quiet")
        assert status == 2 and said in err and len(err.strip().splitlines()) == 1, err
    import cruisefmu
    result = cruisefmu.simulate(scenario, set={"initial.altitude_m": 1000.0}, stop_time=0.1)
    assert result.state.initialization["altitude_m"] == 1000.0
