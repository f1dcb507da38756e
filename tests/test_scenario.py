"""Scenario files: the shipped ones, parameter files, references, and one-line errors
naming the file and key for every malformed input (parsing only, no FMU runs)."""
import math
import tomllib
from pathlib import Path

import pytest

from cruisefmu.errors import UserError
from cruisefmu.cosim.records import Port, Reference
from cruisefmu.api import load_scenario as load
from cruisefmu.cosim.scenario_file import parse
from cruisefmu.cosim.events import reference_level

from helpers.scenario_files import MANOEUVRES, SCENARIOS, SHIPPED, copy_scenario

MINIMAL = """
[instances.airframe]
fmu = "Airframe.fmu"
"""
TWO = MINIMAL + """
[instances.engine]
fmu = "EngineComplex.fmu"
"""


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def error_of(tmp_path, text) -> str:
    with pytest.raises(UserError) as info:
        load(write(tmp_path, text))
    message = str(info.value)
    assert "\n" not in message
    return message


# ------------------------------------------------------------------ the shipped scenarios
@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenarios_parse(name, tmp_path):
    sc = load(copy_scenario(name, tmp_path, tmp_path / "fmus"))
    assert sc.name == name and sc.description
    assert sc.initializer is not None and sc.initializer.airspeed_mps == 54.0 and sc.initializer.altitude_m == 2438.0
    assert sc.algorithm.stop_time_s == 30.0 and sc.algorithm.step_s == 0.01


@pytest.mark.parametrize("name", MANOEUVRES)
def test_manoeuvres_use_the_complex_engine_and_the_design_file(name):
    data = tomllib.loads((SCENARIOS / f"{name}.toml").read_text())
    assert data["instances"]["engine"]["fmu"] == "../fmus/EngineComplex.fmu"
    assert data["instances"]["autopilot"]["parameter_file"] == "designs/autopilot_complex.toml"
    assert data["initial"]["flight_path_deg"] == 0.0
    refs = data["references"]
    assert all(r["time_s"] == 1.0 and r["kind"] == "step" for r in refs)


def test_manoeuvre_references(tmp_path):
    by = {n: load(copy_scenario(n, tmp_path, tmp_path)) for n in MANOEUVRES}
    (v,) = by["velocity_step"].references
    assert v.port == Port("autopilot", "airspeed_ref_mps") and v.target(54.0) == 58.0
    (g,) = by["flight_path_step"].references
    assert g.port == Port("autopilot", "flight_path_ref_rad")
    assert g.target(0.0) == pytest.approx(math.radians(2.0)) and g.in_degrees
    refs = {r.port.variable: r for r in by["combined_step"].references}
    assert refs["airspeed_ref_mps"].target(54.0) == 56.0
    assert refs["flight_path_ref_rad"].target(0.0) == pytest.approx(math.radians(1.0))


def test_open_loop_has_no_autopilot_and_leaves_the_controls_unconnected(tmp_path):
    sc = load(copy_scenario("open_loop", tmp_path, tmp_path))
    assert set(sc.instances) == {"airframe", "engine"} and sc.initializer.autopilot is None
    targets = {t for c in sc.connections for t in c.targets}
    assert Port("airframe", "elevator_cmd_rad") not in targets
    assert Port("engine", "throttle_norm") not in targets


# ------------------------------------------------------------------ parameter files
def test_parameter_file_relative_to_the_scenario_and_overridden_inline(tmp_path):
    (tmp_path / "designs").mkdir()
    (tmp_path / "designs" / "ap.toml").write_text(
        "[parameters]\nk_a = 1.0\nk_b = 2\n\n[design]\nengine = 'complex'\n[design.tuning]\nx = 1\n")
    sc = load(write(tmp_path, """
[instances.autopilot]
fmu = "Autopilot.fmu"
parameter_file = "designs/ap.toml"
parameters = { k_b = 5.0, k_c = 3.0 }
"""))
    spec = sc.instances["autopilot"]
    assert spec.parameter_file == (tmp_path / "designs" / "ap.toml").resolve()
    assert spec.file_parameters == {"k_a": 1.0, "k_b": 2.0}
    assert spec.all_parameters == {"k_a": 1.0, "k_b": 5.0, "k_c": 3.0}
    assert len(spec.parameter_file_sha256) == 64


@pytest.mark.parametrize("content, expected", [
    (None, "parameter file"),
    ("not = [toml", "not valid TOML"),
    ("[other]\nx = 1\n", "[parameters]"),
    ("[parameters]\nk = 'one'\n", "parameters.k: expected a number"),
    ("[parameters]\nk = nan\n", "parameters.k: expected a finite number"),
])
def test_bad_parameter_files(tmp_path, content, expected):
    if content is not None:
        (tmp_path / "p.toml").write_text(content)
    message = error_of(tmp_path, MINIMAL + 'parameter_file = "p.toml"\n')
    assert expected in message and "p.toml" in message


def test_missing_design_file_says_who_writes_it(tmp_path):
    message = error_of(tmp_path, MINIMAL + 'parameter_file = "designs/autopilot_complex.toml"\n')
    assert "instances.airframe.parameter_file" in message and "cruisefmu design" in message


# ------------------------------------------------------------------ references
def test_reference_levels_of_several_events_on_one_input():
    port = Port("a", "x")
    events = (Reference(port, "step", 1.0, delta=2.0), Reference(port, "ramp", 2.0, 1.0, value=10.0),
              Reference(port, "step", 4.0, delta=0.0))
    level = lambda t: reference_level(events, t, 1.0)  # noqa: E731
    assert level(0.5) is None
    assert level(1.0) == 3.0 and level(1.99) == 3.0
    assert level(2.5) == pytest.approx(6.5)   # the ramp starts where the step left it
    assert level(3.0) == 10.0 and level(3.5) == 10.0
    assert level(4.0) == 1.0                  # delta is from the initial value


def test_ramp_interrupted_by_a_later_event():
    port = Port("a", "x")
    events = (Reference(port, "ramp", 0.0, 2.0, value=2.0), Reference(port, "step", 1.0, delta=5.0))
    assert reference_level(events, 0.5, 0.0) == pytest.approx(0.5)
    assert reference_level(events, 1.0, 0.0) == 5.0


def test_degree_references_are_stored_in_radians(tmp_path):
    sc = load(write(tmp_path, MINIMAL + """
[[references]]
variable = "airframe.elevator_cmd_rad"
time_s = 0.5
delta_deg = -2.0
"""))
    (r,) = sc.references
    assert r.delta == pytest.approx(math.radians(-2.0)) and r.in_degrees and r.kind == "step"


# ------------------------------------------------------------------ command-line changes
def test_with_stop_time_checks_the_time(tmp_path):
    sc = load(write(tmp_path, MINIMAL))
    assert sc.with_stop_time(2.5).algorithm.steps == 250
    for bad in (0.0, -1.0, 0.005):
        with pytest.raises(UserError, match="--stop-time"):
            sc.with_stop_time(bad)


def test_with_setting_and_with_fmu_check_the_instance(tmp_path):
    sc = load(write(tmp_path, MINIMAL))
    assert sc.with_setting(Port("airframe", "mass_kg"), 190).settings == {Port("airframe", "mass_kg"): 190.0}
    with pytest.raises(UserError, match="no instance 'engine'"):
        sc.with_setting(Port("engine", "x"), 1.0)
    with pytest.raises(UserError, match="finite"):
        sc.with_setting(Port("airframe", "mass_kg"), math.nan)
    with pytest.raises(UserError, match="no instance 'engine'"):
        sc.with_fmu("engine", "x.fmu")
    swapped = sc.with_fmu("airframe", tmp_path / "Other.fmu")
    assert swapped.instances["airframe"].original_fmu == (tmp_path / "Airframe.fmu").resolve()
    assert swapped.instances["airframe"].fmu == (tmp_path / "Other.fmu").resolve()


# ------------------------------------------------------------------ malformed input
BAD = [
    ("name = 'x'\n[instances.a\n", "not valid TOML"),
    ("colour = 1\n" + MINIMAL, "colour: expected one of"),
    (MINIMAL + "fmu_file = 'x'\n", "instances.airframe.fmu_file: expected one of"),
    ("[instances]\n", "instances: expected at least one instance"),
    ("[instances.'a.b']\nfmu = 'x.fmu'\n", "no dots"),
    (MINIMAL + "[algorithm]\nstep_s = 0\n", "algorithm.step_s: expected a communication step > 0"),
    (MINIMAL + "[algorithm]\nstep_s = -0.01\n", "algorithm.step_s"),
    (MINIMAL + "[algorithm]\nstop_time_s = -1\n", "algorithm.stop_time_s: expected a stop time after"),
    (MINIMAL + "[algorithm]\nstart_time_s = 5\nstop_time_s = 5\n", "algorithm.stop_time_s"),
    (MINIMAL + "[algorithm]\nstep_s = 0.03\nstop_time_s = 1\n", "whole number of steps"),
    (MINIMAL + "[algorithm]\nmethod = 'rk4'\n", "algorithm.method: expected one of"),
    (MINIMAL + "[algorithm]\ntolerance = 1e-6\n", "algorithm.tolerance: expected one of"),
    (MINIMAL + "[algorithm]\norder = ['airframe', 'airframe']\n", "algorithm.order"),
    (MINIMAL + "[algorithm]\norder = ['engine']\n", "algorithm.order"),
    (MINIMAL + "[initial]\ntrim = 'yes'\n", "initial.trim: expected true or false"),
    (TWO + "[initial]\ntrim = true\naltitude_m = 2438\n", "initial.airspeed_mps: expected a number"),
    (TWO + "[initial]\ntrim = true\nairspeed_mps = -3\naltitude_m = 1\n", "initial.airspeed_mps"),
    (TWO + "[initial]\ntrim = true\nairspeed_mps = 54\naltitude_m = 1\nautopilot = 'ap'\n",
     "initial.autopilot: expected an instance name"),
    (MINIMAL + "[initial]\ntrim = true\nairspeed_mps = 54\naltitude_m = 1\n", "initial.engine"),
    (MINIMAL + "[initial]\nairspeed_mps = 54\n", "initial.airspeed_mps: only used with trim = true"),
    (MINIMAL + "[initial]\nspeed = 54\n", "initial.speed: expected one of"),
    (MINIMAL + "[initial.start_values]\nalpha = 1\n", "initial.start_values.alpha"),
    (MINIMAL + "[[connections]]\nfrom = 'airframe.alpha_rad'\n", "[[connections]] 1 (line 4): to"),
    (MINIMAL + "[[connections]]\nfrom = 'alpha'\nto = 'x.y'\n", "[[connections]] 1 (line 4): from"),
    (MINIMAL + "[[connections]]\nfrom = 'a.b'\nto = 'x.y'\nvia = 1\n", "[[connections]] 1 (line 4): via: expected one of"),
    (MINIMAL + "[[references]]\nvariable = 'airframe.x'\ntime_s = 0.005\nvalue = 1\n",
     "[[references]] 1 (line 4): time_s: expected a communication point"),
    (MINIMAL + "[[references]]\nvariable = 'airframe.x'\ntime_s = -1\nvalue = 1\n", "[[references]] 1 (line 4): time_s"),
    (MINIMAL + "[[references]]\nvariable = 'airframe.x'\nvalue = 1\ndelta = 1\n", "exactly one of"),
    (MINIMAL + "[[references]]\nvariable = 'airframe.x'\nkind = 'ramp'\nvalue = 1\n",
     "[[references]] 1 (line 4): duration_s"),
    (MINIMAL + "[[references]]\nvariable = 'airframe.x'\nkind = 'pulse'\nvalue = 1\n",
     "[[references]] 1 (line 4): kind"),
    (MINIMAL + "[[references]]\nvariable = 'airframe.x'\nvalue = 1\nunit = 'deg'\n",
     "[[references]] 1 (line 4): unit: expected one of"),
    (MINIMAL + "[record]\nvariables = 'airframe.alpha_rad'\n", "record.variables"),
    (MINIMAL + "[record]\nevery = 2\n", "record.every: expected one of"),
    ("name = 'a/b'\n" + MINIMAL, "name: expected a name usable as a folder name"),
]


@pytest.mark.parametrize("text, expected", BAD, ids=[e for _, e in BAD])
def test_malformed_scenarios_give_one_line_naming_the_file_and_key(tmp_path, text, expected):
    message = error_of(tmp_path, text)
    assert expected in message
    assert str(tmp_path / "s.toml") in message


def test_a_typo_in_a_scenario_file_reads_as_one_in_a_sweep_file(tmp_path):
    """The same mistake, a misspelt key, gives the same sentence in both kinds of file."""
    import re
    from cruisefmu.studies.sweep.spec import load_sweep
    form = r"^(?P<file>.+\.toml): (?P<key>\w+): expected one of [\w, ]+ \(unknown key\)$"
    scenario = error_of(tmp_path, "algoritm = 1\n" + MINIMAL)
    sweep_file = tmp_path / "w.toml"
    sweep_file.write_text('name = "w"\nbase = "s.toml"\naxess = []\n')
    with pytest.raises(UserError) as info:
        load_sweep(sweep_file)
    for message, key in ((scenario, "algoritm"), (str(info.value), "axess")):
        found = re.match(form, message)
        assert found and found["key"] == key, message


def test_missing_scenario_file(tmp_path):
    with pytest.raises(UserError, match="scenario file not found"):
        load(tmp_path / "nope.toml")


def test_parse_accepts_a_dict(tmp_path):
    sc = parse({"instances": {"a": {"fmu": "A.fmu"}}}, Path(tmp_path / "x.toml"))
    assert sc.name == "x" and sc.instances["a"].fmu == (tmp_path / "A.fmu").resolve()


def test_the_documented_example_parses(tmp_path):
    text = (SCENARIOS.parent / "docs" / "scenarios.md").read_text(encoding="utf-8")
    blocks = [b.split("```", 1)[0] for b in text.split("```toml\n")[1:]]
    (tmp_path / "designs").mkdir()
    (tmp_path / "designs" / "autopilot_complex.toml").write_text("[parameters]\nk_rudder_r = 0.3\n")
    sc = load(write(tmp_path, blocks[0]))
    assert sc.name == "velocity_step" and len(sc.connections) == 2 and sc.initializer.autopilot == "autopilot"
    assert sc.instances["autopilot"].file_parameters == {"k_rudder_r": 0.3}
    doublet = load(write(tmp_path, MINIMAL + blocks[1], "d.toml")).references
    assert [round(math.degrees(r.delta), 9) for r in doublet] == [-2.0, 2.0, 0.0]
