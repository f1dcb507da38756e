"""``cruisefmu export-fmu``: the velocity-step system as one FMU (an FMU container of
fmu-manipulation-toolbox with our three FMUs inside), run alone in fmpy and in the C host
of tests/c_host, against ``cruisefmu run`` of the same scenario.

The container steps the children with the master's own scheduling (Gauss-Seidel in the
master's call order, or Jacobi), from the start values the master computed: the same
floating-point operations in the same order, so the outputs are required equal to 1e-9
relative (they come out bit for bit equal).
"""
from __future__ import annotations

import html
import re
import shutil
import subprocess
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from cruisefmu.api import SystemBuilder, export_fmu, inspect_fmu, load_scenario, simulate
from cruisefmu.cli import main
from cruisefmu.cosim.master import initial_values
from cruisefmu.cosim.system import build_system
from cruisefmu.errors import UserError
from cruisefmu.export.container import keep_host_inputs

from helpers.fmu_checks import assert_checkers_clean
from helpers.hidden_python import no_python_available, run_without_python
from helpers.scenario_files import SCENARIOS, copy_scenario
from test_c_host import compile_host, unzip

ROOT = Path(__file__).resolve().parents[1]
REL = 1e-9
STEP_AT_S, STEP_TO = 1.0, 58.0


@pytest.fixture(scope="module")
def velocity_step(fmu_dir, tmp_path_factory) -> Path:
    """scenarios/velocity_step.toml on the session's FMUs, with the shipped design."""
    dest = tmp_path_factory.mktemp("export scenario")
    (dest / "designs").mkdir()
    shutil.copy(SCENARIOS / "designs" / "autopilot_complex.toml", dest / "designs")
    return copy_scenario("velocity_step", dest, fmu_dir)


@pytest.fixture(scope="module")
def exported(velocity_step, tmp_path_factory):
    return export_fmu(velocity_step, tmp_path_factory.mktemp("export") / "ance_cruise.fmu")


@pytest.fixture(scope="module")
def reference(velocity_step):
    """``cruisefmu run scenarios/velocity_step.toml``, in memory."""
    result = simulate(velocity_step)
    assert result.status == "completed", result.message
    return result


def step_signal(name: str, before: float, after: float, at_s: float, h: float) -> np.ndarray:
    """fmpy input: a step half a communication step before ``at_s``, so fmpy holds each level
    exactly (it interpolates between its points, and at a point with two values takes the
    left one) and the FMU sees ``after`` from the doStep at ``at_s`` on."""
    t = at_s - h / 2
    return np.array([(t, before), (t, after)], dtype=[("time", float), (name, float)])


def assert_equal_to_run(res, exported, reference, stride: int = 1) -> None:
    """Every exposed output equals the run's (its first samples, for a shorter run)."""
    n = len(res)
    assert np.allclose(res["time"], reference.time_s[::stride][:n], rtol=0, atol=1e-9)
    for e in exported.plan.outputs:
        want = np.asarray(reference[str(e.port)])[::stride][:n]
        scale = max(1.0, float(np.max(np.abs(want))))
        assert np.max(np.abs(res[e.name] - want)) <= REL * scale, e.name


def fmpy_run(exported, stop_s: float, h: float, **kw):
    return simulate_fmu(str(exported.path), stop_time=stop_s, output_interval=h,
                        output=[e.name for e in exported.plan.outputs], **kw)


# --------------------------------------------------------------------------- numbers
def test_the_fmu_in_fmpy_gives_the_numbers_of_cruisefmu_run(exported, reference):
    sig = step_signal("airspeed_ref_mps", 54.0, STEP_TO, STEP_AT_S, 0.01)
    res = fmpy_run(exported, 30.0, 0.01, input=sig)
    assert_equal_to_run(res, exported, reference)
    assert res["airspeed_mps"][-1] == pytest.approx(STEP_TO, abs=0.5)  # it did climb to 58 m/s


def test_an_fmi3_export_of_fmi3_fmus_is_an_fmi3_fmu_with_the_numbers_of_cruisefmu_run(
        fmu3_dir, tmp_path):
    dest = tmp_path / "scenario"
    (dest / "designs").mkdir(parents=True)
    shutil.copy(SCENARIOS / "designs" / "autopilot_complex.toml", dest / "designs")
    scenario = copy_scenario("velocity_step", dest, fmu3_dir)
    exported = export_fmu(scenario, tmp_path / "ance_cruise3.fmu", fmi_version="3.0")
    md = read_model_description(str(exported.path))
    assert md.fmiVersion == "3.0" and md.guid == exported.guid
    assert validate_fmu(str(exported.path)) == []
    with zipfile.ZipFile(exported.path) as z:
        assert "binaries/x86_64-linux/ance_cruise3.so" in z.namelist()
        assert "fmi3DoStep" in z.read("documentation/index.html").decode()
    sig = step_signal("airspeed_ref_mps", 54.0, STEP_TO, STEP_AT_S, 0.01)
    assert_equal_to_run(fmpy_run(exported, 5.0, 0.01, input=sig), exported,
                        simulate(scenario, stop_time=5.0))


def test_an_outer_step_of_ten_inner_steps_gives_the_same_samples(exported, reference):
    sig = step_signal("airspeed_ref_mps", 54.0, STEP_TO, STEP_AT_S, 0.1)
    assert_equal_to_run(fmpy_run(exported, 10.0, 0.1, input=sig), exported, reference, stride=10)


def test_it_starts_trimmed_and_holds_the_trim_for_10_s(exported):
    res = fmpy_run(exported, 10.0, 0.01)
    trim = exported.plan.initialization
    start = {e.name: e.start for e in exported.plan.outputs}
    assert start["airspeed_mps"] == pytest.approx(trim["airspeed_mps"], abs=1e-9)
    assert start["altitude_m"] == pytest.approx(trim["altitude_m"], abs=1e-9)
    assert np.degrees(start["alpha_rad"]) == pytest.approx(trim["alpha_deg"], abs=1e-9)
    assert start["thrust_N"] == pytest.approx(trim["thrust_N"], rel=1e-9)
    assert start["throttle_position_norm"] == pytest.approx(trim["throttle_norm"], rel=1e-9)
    for e in exported.plan.outputs:
        if e.name == "north_m":   # the position moves on at the trim speed
            assert res[e.name] == pytest.approx(trim["airspeed_mps"] * res["time"], rel=1e-6)
            continue
        assert res[e.name][0] == e.start
        assert np.max(np.abs(res[e.name] - e.start)) <= 1e-6 * max(1.0, abs(e.start)), e.name


def test_a_jacobi_scenario_is_the_parallel_container_equal_to_the_jacobi_master(
        velocity_step, tmp_path):
    sc = load_scenario(velocity_step).with_stop_time(5.0)
    sc = replace(sc, algorithm=replace(sc.algorithm, method="jacobi"))
    want = simulate(sc)
    sig = step_signal("airspeed_ref_mps", 54.0, STEP_TO, STEP_AT_S, 0.01)
    for threads in (False, True):
        exported = export_fmu(sc, tmp_path / f"jacobi_{int(threads)}.fmu", threads=threads)
        txt = zipfile.ZipFile(exported.path).read("resources/container.txt").decode()
        assert txt.splitlines()[2] == f"{int(threads)} 0 0"   # <MT> <Profiling> <Sequential>
        assert_equal_to_run(fmpy_run(exported, 5.0, 0.01, input=sig), exported, want)


def test_a_swapped_engine_is_inside_and_trimmed_for_itself(velocity_step, fmu_dir, tmp_path):
    simple = fmu_dir / "EngineSimple.fmu"
    exported = export_fmu(velocity_step, tmp_path / "simple.fmu", swap={"engine": simple},
                          stop_time=5.0)
    _, trim = initial_values(build_system(load_scenario(velocity_step).with_fmu("engine", simple)))
    complex_trim = initial_values(build_system(load_scenario(velocity_step)))[1]["throttle_norm"]
    assert trim["throttle_norm"] != pytest.approx(complex_trim, rel=1e-3)
    assert exported.plan.initialization["throttle_norm"] == trim["throttle_norm"]
    with zipfile.ZipFile(exported.path) as z:
        inside = z.read("resources/01/modelDescription.xml").decode()
    assert 'modelName="EngineSimple"' in inside
    start = {e.name: e.start for e in exported.plan.outputs}
    assert start["throttle_position_norm"] == pytest.approx(trim["throttle_norm"], rel=1e-12)
    want = simulate(velocity_step, swap={"engine": simple}, stop_time=5.0)
    sig = step_signal("airspeed_ref_mps", 54.0, STEP_TO, STEP_AT_S, 0.01)
    assert_equal_to_run(fmpy_run(exported, 5.0, 0.01, input=sig), exported, want)


# --------------------------------------------------------------------------- other hosts
def readme_block(language: str, needle: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return next(b for b in re.findall(rf"```{language}\n(.*?)```", text, re.S) if needle in b)


@pytest.fixture(scope="module")
def in_c_host(exported, tmp_path_factory):
    """(the C host of tests/c_host compiled, the exported FMU unzipped into a folder whose
    name holds spaces, its model description)."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    work = tmp_path_factory.mktemp("c host")
    host = compile_host(work / "fmu_host")
    folder = unzip(exported.path, work / "ance cruise unzipped")
    return host, folder, read_model_description(str(exported.path))


@pytest.fixture(scope="module")
def run_at_58(velocity_step):
    """``cruisefmu run --set autopilot.airspeed_ref_mps=58`` for 2 s: the C host sets inputs in
    initialization mode only, so its reference is 58 m/s from the start."""
    return simulate(velocity_step, set={"autopilot.airspeed_ref_mps": STEP_TO}, stop_time=2.0)


def test_an_input_set_before_initialization_in_fmpy_reaches_58_mps(exported, run_at_58):
    """fmpy's ``start_values`` sets an input between instantiation and initialization (FMI 2.0
    allows it for an input with a start value): the container used to set its own start
    value over it in fmi2EnterInitializationMode, and the FMU flew on at 54 m/s."""
    res = fmpy_run(exported, 30.0, 0.01, start_values={"airspeed_ref_mps": STEP_TO})
    assert_equal_to_run(res[:201], exported, run_at_58)   # the run with the reference at 58
    assert res["airspeed_mps"][-1] == pytest.approx(STEP_TO, abs=0.1)


def test_an_input_set_in_instantiated_mode_is_what_the_fmu_reads_back_and_flies(exported):
    md = read_model_description(str(exported.path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(exported.path)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ance")
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        slave.setReal([vr["airspeed_ref_mps"]], [STEP_TO])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        assert slave.getReal([vr["airspeed_ref_mps"]]) == [STEP_TO]
        for k in range(100):
            slave.doStep(k * 0.01, 0.01)
        assert slave.getReal([vr["throttle_position_norm"]])[0] > 0.9   # it speeds up
    finally:
        slave.terminate()
        slave.freeInstance()


def test_a_container_configuration_of_another_format_is_refused():
    with pytest.raises(UserError, match="starts with '# Version 8', expected '# Version 7'"):
        keep_host_inputs(b"# Version 8\n", set())


def test_the_c_host_runs_it_with_an_empty_environment_as_the_readme_says(exported, in_c_host,
                                                                         run_at_58, tmp_path):
    """Two seconds in tests/c_host/fmu_host.c (no Python in the host, ``env -i``), with the
    README's value references, against ``cruisefmu run --set autopilot.airspeed_ref_mps=58``."""
    host, folder, md = in_c_host
    name_of = {v.valueReference: v.name for v in md.modelVariables}
    line = readme_block("sh", "fmu_host 3000").strip().splitlines()[-1].split()
    sets, gets = [a for a in line if re.fullmatch(r"\d+=\S+", a)], [a for a in line if a[0] == "?"]
    assert [name_of[int(a.split("=")[0])] for a in sets] == ["airspeed_ref_mps"]
    assert float(sets[0].split("=")[1]) == STEP_TO
    names = [name_of[int(a[1:])] for a in gets]
    assert names == ["airspeed_mps", "thrust_N"]
    args = [str(host), "200", "0.01", str(folder), md.coSimulation.modelIdentifier, md.guid,
            *sets, *gets]
    res = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=tmp_path,
                         env={"PATH": "/usr/bin:/bin"})
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    rows = np.array([[float(x) for x in line.split()[3:]] for line in res.stdout.splitlines()
                     if line.startswith("out ")])
    assert rows.shape == (201, 1 + len(names))
    ports = {e.name: str(e.port) for e in exported.plan.outputs}
    for k, name in enumerate(names):
        expected = np.asarray(run_at_58[ports[name]])
        assert np.max(np.abs(rows[:, 1 + k] - expected)) <= REL * max(1.0, np.max(np.abs(expected)))
    assert rows[-1, 1] > 54.5   # the reference of 58 m/s acts


def test_with_every_python_hidden_it_gives_the_numbers_of_cruisefmu_run(in_c_host, run_at_58,
                                                                         tmp_path):
    """As portable as the component FMUs (which carry their own CPython): in a private mount
    namespace with every Python of the machine hidden, the exported FMU in the C host gives
    cruisefmu run's numbers."""
    why = no_python_available()
    if why:
        pytest.skip(why)
    host, folder, md = in_c_host
    vr = {v.name: v.valueReference for v in md.modelVariables}
    run = run_without_python([str(host), "200", "0.01", str(folder), md.coSimulation.modelIdentifier,
                              md.guid, f"{vr['airspeed_ref_mps']}={STEP_TO!r}",
                              f"?{vr['airspeed_mps']}"], [], tmp_path)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr
    got = np.array([float(line.split()[-1]) for line in run.stdout.splitlines()
                    if line.startswith("out ")])
    assert got.shape == (201,)
    assert np.max(np.abs(got - run_at_58["airframe.airspeed_mps"])) <= REL * 58.0


def test_the_readme_fmpy_example_gives_the_numbers_of_cruisefmu_run(exported, reference):
    code = readme_block("python", "ance_cruise.fmu").replace('"out/ance_cruise.fmu"',
                                                             repr(str(exported.path)))
    assert "stop_time=30.0" in code
    code = code.replace("stop_time=30.0", "stop_time=5.0")   # the 30 s run is the test above
    space: dict = {}
    exec(compile(code, "README.md", "exec"), space)
    result = space["result"]
    ports = {e.name: str(e.port) for e in exported.plan.outputs}
    for name in result.dtype.names[1:]:
        want = np.asarray(reference[ports[name]])[:len(result)]
        assert np.max(np.abs(result[name] - want)) <= REL * max(1.0, np.max(np.abs(want))), name


def test_cruisefmu_run_uses_it_as_one_instance(exported, reference):
    b = SystemBuilder("aircraft", step_s=0.01, stop_time_s=5.0)
    b.add("aircraft", exported.path).step("aircraft.airspeed_ref_mps", STEP_AT_S, value=STEP_TO)
    result = simulate(b)
    assert result.status == "completed", result.message
    for e in exported.plan.outputs:
        want = np.asarray(reference[str(e.port)])[:len(result.time_s)]
        assert np.max(np.abs(np.asarray(result[f"aircraft.{e.name}"]) - want)) <= \
            REL * max(1.0, np.max(np.abs(want))), e.name
    # the container logs printf formats with arguments: the record has the formatted text
    log = result.state.fmu_log["aircraft"]
    assert any("ports and 0 clocked" in m for m in log) and not any(m.endswith(": %s") for m in log)


# --------------------------------------------------------------------------- the file
def test_fmpy_validate_and_fmutool_check_are_clean(exported):
    assert_checkers_clean(exported.path)


def test_inputs_and_outputs_carry_units_start_values_and_the_port_inside(exported):
    rows = {r["name"]: r for r in inspect_fmu(exported.path)}
    ref = rows["airspeed_ref_mps"]
    assert (ref["causality"], ref["unit"], float(ref["start"])) == ("input", "m/s", 54.0)
    assert "[autopilot.airspeed_ref_mps]" in ref["description"]
    assert rows["flight_path_ref_rad"]["unit"] == "rad"
    outputs = {n: r for n, r in rows.items() if r["causality"] == "output"}
    assert len(outputs) == 27   # every output of the three FMUs: the scenario records all
    units = {"airspeed_mps": "m/s", "thrust_N": "N", "q_radps": "rad/s", "altitude_m": "m",
             "power_available_W": "W", "throttle_cmd_norm": "1", "load_factor_z": "1"}
    for name, unit in units.items():
        assert outputs[name]["unit"] == unit, name
    md = read_model_description(str(exported.path))
    assert float(md.defaultExperiment.stepSize) == 0.01
    assert float(md.defaultExperiment.stopTime) == 30.0
    assert md.coSimulation.canHandleVariableCommunicationStepSize is False


def test_the_documentation_page_says_what_is_inside(exported):
    with zipfile.ZipFile(exported.path) as z:
        page = html.unescape(z.read("documentation/index.html").decode("utf-8"))
        names = z.namelist()
    assert "documentation/licenses/fmu-manipulation-toolbox.txt" in names
    text = " ".join(re.sub(r"<[^>]+>", " ", page).split())
    trim = exported.plan.initialization
    for needle in ("velocity_step", "h = 0.01 s", "airspeed_ref_mps", "flight_path_ref_rad",
                   "thrust_N", "Airframe.fmu", "EngineComplex.fmu", "Autopilot.fmu",
                   repr(trim["throttle_norm"]), repr(trim["alpha_deg"]), "sequential (Gauss-Seidel",
                   "step of input airspeed_ref_mps to 58.0 at t = 1.0 s", "BSD"):
        assert needle in text, needle


def test_exporting_twice_writes_the_same_bytes(exported, velocity_step, tmp_path):
    again = export_fmu(velocity_step, tmp_path / "ance_cruise.fmu")
    assert again.path.read_bytes() == exported.path.read_bytes()
    assert again.guid == exported.guid


# --------------------------------------------------------------------------- choices, errors
def test_the_export_table_chooses_the_ports(velocity_step, tmp_path):
    text = velocity_step.read_text() + (
        '\n[export]\ninputs = ["autopilot.airspeed_ref_mps"]\n'
        'outputs = ["airframe.airspeed_mps", "airframe.theta_rad", "engine.thrust_N"]\n')
    path = velocity_step.with_name("chosen.toml")
    path.write_text(text)
    exported = export_fmu(path, tmp_path / "chosen.fmu", stop_time=2.0)
    md = read_model_description(str(exported.path))
    by_causality = {c: [v.name for v in md.modelVariables if v.causality == c]
                    for c in ("input", "output")}
    assert by_causality == {"input": ["airspeed_ref_mps"],
                            "output": ["airspeed_mps", "theta_rad", "thrust_N"]}
    assert exported.plan.not_carried == ()


@pytest.mark.parametrize("table, message", [
    ('inputs = ["autopilot.airspeed_mps"]', "export.inputs: autopilot.airspeed_mps is connected "
                                            "from airframe.airspeed_mps"),
    ('outputs = ["autopilot.k_rudder_r"]', "export.outputs: autopilot.k_rudder_r is a parameter, "
                                           "expected an output"),
    ('outputs = ["wing.lift_N"]', "export.outputs: wing.lift_N: no such variable"),
    ('inputs = "autopilot.airspeed_ref_mps"', "export.inputs: expected a list"),
    ('colour = "red"', "export.colour: expected one of"),
])
def test_a_bad_export_table_is_one_line_naming_the_key(velocity_step, tmp_path, capsys, table,
                                                       message):
    path = velocity_step.with_name("bad.toml")
    path.write_text(velocity_step.read_text() + f"\n[export]\n{table}\n")
    assert main(["export-fmu", str(path), str(tmp_path / "x.fmu")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x.fmu").exists()


def test_bad_file_names_threads_with_gauss_seidel_and_a_misfit_swap_are_refused(
        velocity_step, fmu_dir, tmp_path, capsys):
    for out, message in (("x.zip", "must end in .fmu"), ("2cruise.fmu", "model identifier")):
        assert main(["export-fmu", str(velocity_step), str(tmp_path / out)]) == 2
        assert message in capsys.readouterr().err
    assert main(["export-fmu", str(velocity_step), str(tmp_path / "t.fmu"), "--threads"]) == 2
    assert "'jacobi' only" in capsys.readouterr().err
    with pytest.raises(UserError, match="does not fit instance 'engine'"):
        export_fmu(velocity_step, tmp_path / "y.fmu", swap={"engine": fmu_dir / "Autopilot.fmu"})


def test_the_cli_prints_the_inputs_the_trim_and_the_reference_to_apply(velocity_step, tmp_path,
                                                                       capsys):
    out = tmp_path / "cli_cruise.fmu"
    assert main(["export-fmu", str(velocity_step), str(out), "--stop-time", "2"]) == 0
    text = capsys.readouterr().out
    assert "inputs (start values): airspeed_ref_mps = 54 m/s, flight_path_ref_rad = 0 rad" in text
    assert "start state (trim): airspeed_mps 54, altitude_m 2438" in text
    assert "step of autopilot.airspeed_ref_mps to 58 at t = 1 s" in text
    assert float(read_model_description(str(out)).defaultExperiment.stopTime) == 2.0
