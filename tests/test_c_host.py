"""The FMUs in a host that is not Python: tests/c_host/fmu_host.c, a plain C
FMI 2.0 host (dlopen, fmi2Instantiate ... fmi2FreeInstance, dlclose), run as a
separate process with an empty environment (``env -i PATH=/usr/bin:/bin``)
from a temporary working directory: the FMUs' binary (cruisefmu's runtime,
cruisefmu/native) starts the Python they were built with by itself."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from components.engines import ComplexEngine
from cruisefmu.build import RECORD_NAME
from cruisefmu.hostenv import host_environment

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")

SOURCE = Path(__file__).with_name("c_host") / "fmu_host.c"
ENGINE = ComplexEngine()
MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
CLEAN_ENV = {"PATH": "/usr/bin:/bin"}
STEP_S, STEPS = 0.05, 40  # 2 s
INPUTS = {  # start values set in initialization mode, per FMU
    "EngineSimple": {"throttle_start_norm": 0.4, "throttle_norm": 0.7, "airspeed_mps": 50.0,
                     "altitude_m": 2000.0},
    "EngineComplex": {"throttle_start_norm": 0.4, "throttle_norm": 0.7, "airspeed_mps": 50.0,
                      "altitude_m": 2000.0},
    "Airframe": {"thrust_N": 40.0, "elevator_cmd_rad": -0.02},
    "Autopilot": {"airspeed_mps": 52.0, "theta_rad": 0.05, "flight_path_rad": 0.01,
                  "airspeed_ref_mps": 54.0},
}


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("c_host") / "fmu_host"
    res = subprocess.run(["gcc", "-std=c11", "-Wall", "-Wextra", "-Werror", "-O1", "-o", str(exe),
                          str(SOURCE), "-ldl"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return exe


@pytest.fixture(scope="module")
def fmus(fmu_dir, tmp_path_factory):
    """model -> (unzip folder, model description); the folders' names hold a space (URI %20)."""
    root = tmp_path_factory.mktemp("c host fmus")
    out = {}
    for model in MODELS:
        folder = root / f"{model} unzipped"
        with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as z:
            z.extractall(folder)
        for so in folder.glob("binaries/*/*"):
            so.chmod(0o755)
        out[model] = (folder, read_model_description(str(fmu_dir / f"{model}.fmu")))
    return out


def fmu_args(folder: Path, md, sets: dict, gets) -> list[str]:
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return ([str(folder), md.coSimulation.modelIdentifier, md.guid]
            + [f"{vr[k]}={v!r}" for k, v in sets.items()] + [f"?{vr[k]}" for k in gets])


def run_host(host, groups: list[list[str]], steps: int, h: float, cwd: Path, env=None,
             timeout: float = 120) -> subprocess.CompletedProcess:
    args = [str(host), str(steps), repr(h)]
    for i, group in enumerate(groups):
        args += (["--"] if i else []) + group
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout, cwd=cwd,
                          env=CLEAN_ENV if env is None else env)


def outputs(stdout: str, index: int = 0) -> list[list[float]]:
    return [[float(x) for x in line.split()[4:]] for line in stdout.splitlines()
            if line.startswith(f"out {index} ")]


def output_names(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.causality == "output"]


def fmpy_rows(folder: Path, md, sets: dict, steps: int, h: float) -> list[list[float]]:
    """The same run through fmpy in this (Python) process."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    gets = [vr[n] for n in output_names(md)]
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(folder),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="fmpy")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr[k] for k in sets], list(sets.values()))
    s.exitInitializationMode()
    rows = [list(s.getReal(gets))]
    for k in range(steps):
        s.doStep(k * h, h)
        rows.append(list(s.getReal(gets)))
    s.terminate()
    s.freeInstance()
    return rows


def test_all_four_fmus_run_in_a_clean_environment_and_equal_fmpy(host, fmus, tmp_path):
    groups = [fmu_args(*fmus[m], INPUTS[m], output_names(fmus[m][1])) for m in MODELS]
    res = run_host(host, groups, STEPS, STEP_S, tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr
    assert "log 3" not in res.stdout and "log 4" not in res.stdout, res.stdout
    for i, model in enumerate(MODELS):
        got = outputs(res.stdout, i)
        want = fmpy_rows(*fmus[model], INPUTS[model], STEPS, STEP_S)
        assert len(got) == len(want) == STEPS + 1
        for k, (g, w) in enumerate(zip(got, want)):
            assert g == pytest.approx(w, rel=1e-12, abs=1e-12), (model, k)
    assert list(tmp_path.iterdir()) == []  # nothing written to the working directory


@pytest.mark.parametrize("start,command,speed,altitude", [
    (0.6, 0.6, 54.0, 2438.0), (0.2, 0.9, 35.0, 500.0), (1.0, 0.3, 5.0, 7000.0)])
def test_c_host_gets_the_python_models_thrust_and_exits_cleanly(host, fmus, tmp_path, start,
                                                                 command, speed, altitude):
    sets = {"throttle_start_norm": start, "throttle_norm": command, "airspeed_mps": speed,
            "altitude_m": altitude}
    res = run_host(host, [fmu_args(*fmus["EngineComplex"], sets, (
        "thrust_N", "throttle_position_norm", "propeller_efficiency_norm"))], 10, 0.05, tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    rows = outputs(res.stdout)
    assert len(rows) == 11
    assert rows[0][1] == start                      # valid right after initialization
    for thrust, position, efficiency in rows:
        want = ENGINE.evaluate(position, speed, altitude)
        assert thrust == pytest.approx(want.thrust_N, rel=1e-12)
        assert efficiency == pytest.approx(want.propeller_efficiency, rel=1e-12)
    assert (rows[-1][1] != start) == (command != start)


def test_c_host_logger_receives_the_discard_message_of_a_bad_input(host, fmus, tmp_path):
    # no outputs asked for: fmi2GetReal of them would be fmi2Error before the step
    res = run_host(host, [fmu_args(*fmus["EngineComplex"], {"airspeed_mps": -1.0}, ())],
                   3, 0.1, tmp_path)
    assert res.returncode == 3, res.stdout + res.stderr
    assert "status doStep 2" in res.stdout
    assert "log 2 logStatusDiscard c_host at t=0 s: airspeed_mps=-1.0 must be >= 0" in res.stdout


def test_the_binary_links_no_libpython_and_only_libc(fmus):
    readelf = shutil.which("readelf")
    if readelf is None:
        pytest.skip("readelf is not installed")
    folder, md = fmus["EngineSimple"]
    dyn = subprocess.run([readelf, "-d", str(folder / "binaries/linux64/EngineSimple.so")],
                         capture_output=True, text=True, check=True).stdout
    needed = sorted(line.split("[")[1].rstrip("]") for line in dyn.splitlines() if "(NEEDED)" in line)
    assert needed == ["libc.so.6"], needed


def _copy_with_record(fmus, tmp_path, model: str, key: str, value: str) -> tuple[Path, object]:
    """A copy of the unzipped FMU whose recorded ``key`` lines say ``value`` instead."""
    folder, md = fmus[model]
    copy = tmp_path / f"{model} copy"
    shutil.copytree(folder, copy)
    record = copy / "resources" / RECORD_NAME
    lines = record.read_text().splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith(key + " "))
    lines = [line for line in lines if not line.startswith(key + " ")]
    lines.insert(first, f"{key} {value}")
    record.write_text("\n".join(lines) + "\n")
    return copy, md


@pytest.mark.parametrize("key,value,named", [
    ("libpython", "/nonexistent/lib/libpython3.11.so.1.0", "/nonexistent/lib/libpython3.11.so.1.0"),
    ("home", "/nonexistent/python", "/nonexistent/python"),
    ("stdlib", "/nonexistent/python/lib/python3.11", "/nonexistent/python/lib/python3.11"),
    ("site", "/nonexistent/site-packages", "/nonexistent/site-packages"),
])
def test_a_missing_recorded_python_fails_instantiate_with_one_message_naming_it(
        host, fmus, tmp_path, key, value, named):
    copy, md = _copy_with_record(fmus, tmp_path, "EngineSimple", key, value)
    res = run_host(host, [fmu_args(copy, md, {}, ("thrust_N",))], 1, 0.1, tmp_path)
    assert res.returncode == 2, res.stdout + res.stderr
    assert "fmi2Instantiate failed" in res.stderr          # NULL from fmi2Instantiate
    logs = [line for line in res.stdout.splitlines() if line.startswith("log ")]
    assert len(logs) == 1, res.stdout
    assert logs[0].startswith("log 4 logStatusFatal c_host: fmi2Instantiate: "), logs[0]
    assert named in logs[0] and RECORD_NAME in logs[0], logs[0]


def test_missing_packages_fail_instantiate_with_the_import_error_and_the_search_path(
        host, fmus, tmp_path):
    empty = tmp_path / "empty site-packages"
    empty.mkdir()
    copy, md = _copy_with_record(fmus, tmp_path, "EngineComplex", "site", str(empty))
    res = run_host(host, [fmu_args(copy, md, {}, ("thrust_N",))], 1, 0.1, tmp_path)
    assert res.returncode == 2, res.stdout + res.stderr
    logs = [line for line in res.stdout.splitlines() if line.startswith("log ")]
    assert len(logs) == 1, res.stdout
    assert "No module named 'numpy'" in logs[0] and str(empty) in logs[0], logs[0]


def test_environment_variables_override_the_recorded_python(host, fmus, tmp_path):
    copy, md = _copy_with_record(fmus, tmp_path, "EngineSimple", "libpython", "/nonexistent/libpy.so")
    record = (copy / "resources" / RECORD_NAME).read_text()
    copy_site = next(line.split(" ", 1)[1] for line in record.splitlines() if line.startswith("site "))
    (copy / "resources" / RECORD_NAME).write_text(record.replace(copy_site, "/nonexistent/site"))
    env = host_environment()
    args = [fmu_args(copy, md, {}, ("thrust_N",))]
    res = run_host(host, args, 1, 0.1, tmp_path)
    assert res.returncode == 2 and "/nonexistent/libpy.so" in res.stdout
    overrides = {**CLEAN_ENV, "CRUISEFMU_LIBPYTHON": env["LD_PRELOAD"],
                 "PYTHONHOME": env["PYTHONHOME"], "PYTHONPATH": env["PYTHONPATH"]}
    res = run_host(host, args, 1, 0.1, tmp_path, env=overrides)
    assert res.returncode == 0, res.stdout + res.stderr
    preloaded = {**CLEAN_ENV, **env}  # what `cruisefmu env` prints works as well
    res = run_host(host, args, 1, 0.1, tmp_path, env=preloaded)
    assert res.returncode == 0, res.stdout + res.stderr
    assert len(outputs(res.stdout)) == 2


def _repeat(host, fmus, tmp_path, count: int) -> None:
    groups = [fmu_args(*fmus[m], INPUTS[m], output_names(fmus[m][1])[:1]) for m in MODELS]
    failures = []
    for i in range(count):
        res = run_host(host, groups, 1, STEP_S, tmp_path)
        if res.returncode != 0 or len(outputs(res.stdout, 3)) != 2:
            failures.append((i, res.returncode, res.stderr[-500:]))
    assert failures == [], f"{len(failures)} of {count} processes failed: {failures[:3]}"


def test_10_host_processes_in_a_row_each_with_all_four_fmus_exit_0(host, fmus, tmp_path):
    """10 here (each process pays Python's start and the Autopilot's scipy import,
    1.5..5 s on the shared 2-core machine); 200 in the slow test below."""
    _repeat(host, fmus, tmp_path, 10)


@pytest.mark.slow
def test_200_host_processes_in_a_row_each_with_all_four_fmus_exit_0(host, fmus, tmp_path):
    _repeat(host, fmus, tmp_path, 200)


def test_host_environment_points_at_this_interpreter_and_env_prints_it_for_sh():
    env = host_environment()
    assert set(env) == {"LD_PRELOAD", "PYTHONHOME", "PYTHONPATH"}
    assert Path(env["LD_PRELOAD"]).is_file() and "libpython3" in Path(env["LD_PRELOAD"]).name
    assert (Path(env["PYTHONHOME"]) / "lib" / "python3.11" / "os.py").is_file()
    site = Path(env["PYTHONPATH"])
    assert (site / "numpy").is_dir() and (site / "scipy").is_dir()
    res = subprocess.run([sys.executable, "-m", "cruisefmu", "env"], capture_output=True, text=True)
    assert res.returncode == 0
    script = res.stdout + "\nprintf '%s\\n' \"$LD_PRELOAD\" \"$PYTHONHOME\" \"$PYTHONPATH\"\n"
    shown = subprocess.run(["sh", "-c", script], capture_output=True, text=True,
                           env={"PATH": os.environ["PATH"]}).stdout.splitlines()
    assert shown == [env["LD_PRELOAD"], env["PYTHONHOME"], env["PYTHONPATH"]]
    assert all(line.startswith(("#", "export ")) for line in res.stdout.splitlines())
