"""The FMUs in a host that is not Python: tests/c_host/fmu_host.c, a plain C
FMI 2.0 host (dlopen, fmi2Instantiate ... fmi2FreeInstance, dlclose), run as a
separate process with an empty environment (``env -i PATH=/usr/bin:/bin``)
from a temporary working directory: the FMUs' binary (cruisefmu's runtime,
cruisefmu/native) starts the CPython each FMU carries (resources/python/).
The same runs with every Python installation of the machine hidden: in a
private mount namespace (``unshare -m``; root only)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from cruisefmu_components.engines import ComplexEngine
from cruisefmu.fmu_build.carried_python import libpython_path
from cruisefmu.hostenv import host_environment
from helpers.c_hosts import compile_c, fmpy_initialized, record, run_hidden, unzip
from helpers.hidden_python import CLEAN_ENV, python_installations

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")

REPO = Path(__file__).resolve().parents[1]
ENGINE = ComplexEngine()
MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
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


def compile_host(dest: Path) -> Path:
    return compile_c("fmu_host.c", dest)


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_host(tmp_path_factory.mktemp("c_host") / "fmu_host")


@pytest.fixture(scope="module")
def fmus(fmu_dir, tmp_path_factory):
    """model -> (unzip folder, model description); the folders' names hold a space (URI %20)."""
    root = tmp_path_factory.mktemp("c host fmus")
    return {m: (unzip(fmu_dir / f"{m}.fmu", root / f"{m} unzipped"),
                read_model_description(str(fmu_dir / f"{m}.fmu"))) for m in MODELS}


def fmu_args(folder: Path, md, sets: dict, gets) -> list[str]:
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return ([str(folder), md.coSimulation.modelIdentifier, md.guid]
            + [f"{vr[k]}={v!r}" for k, v in sets.items()] + [f"?{vr[k]}" for k in gets])


def host_command(host, groups: list[list[str]], steps: int, h: float, threads: bool = False):
    args = [str(host)] + (["--threads"] if threads else []) + [str(steps), repr(h)]
    for i, group in enumerate(groups):
        args += (["--"] if i else []) + group
    return args


def run_host(host, groups: list[list[str]], steps: int, h: float, cwd: Path, env=None,
             timeout: float = 120, threads: bool = False) -> subprocess.CompletedProcess:
    return subprocess.run(host_command(host, groups, steps, h, threads), capture_output=True,
                          text=True, timeout=timeout, cwd=cwd, env=CLEAN_ENV if env is None else env)


def outputs(stdout: str, index: int = 0) -> list[list[float]]:
    return [[float(x) for x in line.split()[4:]] for line in stdout.splitlines()
            if line.startswith(f"out {index} ")]


def output_names(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.causality == "output"]


def all_four(fmus) -> list[list[str]]:
    return [fmu_args(*fmus[m], INPUTS[m], output_names(fmus[m][1])) for m in MODELS]


def fmpy_rows(folder: Path, md, sets: dict, steps: int, h: float) -> list[list[float]]:
    """The same run through fmpy in this (Python) process."""
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(folder),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="fmpy")
    vr = fmpy_initialized(s, md, sets)
    gets = [vr[n] for n in output_names(md)]
    rows = [list(s.getReal(gets))]
    for k in range(steps):
        s.doStep(k * h, h)
        rows.append(list(s.getReal(gets)))
    s.terminate()
    s.freeInstance()
    return rows


@pytest.fixture(scope="module")
def normal_run(host, fmus, tmp_path_factory):
    res = run_host(host, all_four(fmus), STEPS, STEP_S, tmp_path_factory.mktemp("normal run"))
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr
    return res


def test_all_four_fmus_run_in_a_clean_environment_and_equal_fmpy(normal_run, fmus, tmp_path):
    assert "log 3" not in normal_run.stdout and "log 4" not in normal_run.stdout, normal_run.stdout
    for i, model in enumerate(MODELS):
        got = outputs(normal_run.stdout, i)
        want = fmpy_rows(*fmus[model], INPUTS[model], STEPS, STEP_S)
        assert len(got) == len(want) == STEPS + 1
        for k, (g, w) in enumerate(zip(got, want)):
            assert g == pytest.approx(w, rel=1e-12, abs=1e-12), (model, k)


def test_nothing_is_written_to_the_working_directory_or_the_fmu_folder(host, fmus, tmp_path):
    before = {p for folder, _ in fmus.values() for p in folder.rglob("*")}
    res = run_host(host, all_four(fmus), 2, STEP_S, tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr
    assert list(tmp_path.iterdir()) == []
    assert {p for folder, _ in fmus.values() for p in folder.rglob("*")} == before  # no __pycache__


# --------------------------------------------------------------------------- no Python visible
def test_every_fmu_runs_with_no_python_installation_visible_bit_for_bit(
        host, fmus, normal_run, tmp_path_factory):
    res = run_hidden(host, [fmus[m][0] for m in MODELS],
                     lambda exe: host_command(exe, all_four(fmus), STEPS, STEP_S),
                     tmp_path_factory.mktemp("hidden"))
    for i in range(len(MODELS)):
        assert outputs(res.stdout, i) == outputs(normal_run.stdout, i)  # bit for bit


def test_the_hidden_python_check_covers_the_build_interpreter():
    folders, libs = python_installations()
    lib = str(libpython_path().resolve())
    assert any(lib.startswith(f + "/") for f in folders) or lib in libs, (lib, folders, libs)
    assert any(str(REPO / ".venv").startswith(f) for f in folders) or not (REPO / ".venv").exists()


# --------------------------------------------------------------------------- the model through C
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


# --------------------------------------------------------------------------- what is missing
def _copy(fmus, tmp_path, model: str) -> tuple[Path, object]:
    folder, md = fmus[model]
    copy = tmp_path / f"{model} copy"
    shutil.copytree(folder, copy, symlinks=True)
    return copy, md


def _one_fatal_message(res) -> str:
    assert res.returncode == 2, res.stdout + res.stderr
    assert "fmi2Instantiate failed" in res.stderr          # NULL from fmi2Instantiate
    logs = [line for line in res.stdout.splitlines() if line.startswith("log ")]
    assert len(logs) == 1, res.stdout
    assert logs[0].startswith("log 4 logStatusFatal c_host: fmi2Instantiate: "), logs[0]
    return logs[0]


def test_a_missing_carried_libpython_fails_instantiate_with_one_message_naming_it(
        host, fmus, tmp_path):
    copy, md = _copy(fmus, tmp_path, "EngineSimple")
    lib = copy / "resources" / record(copy)["libpython"][0]
    lib.unlink()
    res = run_host(host, [fmu_args(copy, md, {}, ("thrust_N",))], 1, 0.1, tmp_path)
    message = _one_fatal_message(res)
    assert str(lib) in message and "carried by the FMU" in message, message


def test_cruisefmu_libpython_starts_another_libpython_of_the_build_version(host, fmus, tmp_path):
    """The override: the build machine's libpython instead of the carried one (here
    with the carried one deleted), still with the carried standard library."""
    copy, md = _copy(fmus, tmp_path, "EngineSimple")
    (copy / "resources" / record(copy)["libpython"][0]).unlink()
    env = {**CLEAN_ENV, "CRUISEFMU_LIBPYTHON": str(libpython_path())}
    res = run_host(host, [fmu_args(copy, md, {}, ("thrust_N",))], 1, 0.1, tmp_path, env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    assert len(outputs(res.stdout)) == 2


def test_a_libpython_of_another_version_to_start_is_refused_with_one_message(
        host, fmus, tmp_path):
    others = sorted(p for p in Path("/root/.pyenv/versions").glob("3.*/lib/libpython3.*.so.1.0")
                    if f"python{sys.version_info[0]}.{sys.version_info[1]}." not in p.name)
    if not others:
        pytest.skip("no libpython of another version on this machine")
    folder, md = fmus["EngineSimple"]
    env = {**CLEAN_ENV, "CRUISEFMU_LIBPYTHON": str(others[0])}
    res = run_host(host, [fmu_args(folder, md, {}, ("thrust_N",))], 1, 0.1, tmp_path, env=env)
    message = _one_fatal_message(res)
    assert f"built with Python {sys.version_info[0]}.{sys.version_info[1]}" in message, message


def test_cruisefmu_pythonpath_is_searched_first(host, fmus, tmp_path):
    """A module of the standard library shadowed through CRUISEFMU_PYTHONPATH: the
    FMU's import of it fails with the override's message, so the path was used."""
    shadow = tmp_path / "shadow"
    shadow.mkdir()
    (shadow / "dataclasses.py").write_text("raise ImportError('dataclasses from CRUISEFMU_PYTHONPATH')\n")
    folder, md = fmus["EngineSimple"]
    env = {**CLEAN_ENV, "CRUISEFMU_PYTHONPATH": str(shadow)}
    res = run_host(host, [fmu_args(folder, md, {}, ("thrust_N",))], 1, 0.1, tmp_path, env=env)
    message = _one_fatal_message(res)
    assert "dataclasses from CRUISEFMU_PYTHONPATH" in message, message


def test_a_preloaded_libpython_of_the_build_version_is_started_instead(host, fmus, tmp_path):
    """What `cruisefmu env` prints (for pythonfmu's binary) works with this one too."""
    folder, md = fmus["EngineSimple"]
    env = {**CLEAN_ENV, **host_environment()}
    res = run_host(host, [fmu_args(folder, md, {}, ("thrust_N",))], 1, 0.1, tmp_path, env=env)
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
    """10 here; 200 in the slow test below."""
    _repeat(host, fmus, tmp_path, 10)


@pytest.mark.slow
def test_200_host_processes_in_a_row_each_with_all_four_fmus_exit_0(host, fmus, tmp_path):
    _repeat(host, fmus, tmp_path, 200)


def test_host_environment_points_at_this_interpreter_and_env_prints_it_for_sh():
    env = host_environment()
    assert set(env) == {"LD_PRELOAD", "PYTHONHOME", "PYTHONPATH"}
    assert Path(env["LD_PRELOAD"]).is_file() and "libpython3" in Path(env["LD_PRELOAD"]).name
    version = f"python{sys.version_info[0]}.{sys.version_info[1]}"
    assert (Path(env["PYTHONHOME"]) / "lib" / version / "os.py").is_file()
    res = subprocess.run([sys.executable, "-m", "cruisefmu", "env"], capture_output=True, text=True)
    assert res.returncode == 0
    script = res.stdout + "\nprintf '%s\\n' \"$LD_PRELOAD\" \"$PYTHONHOME\" \"$PYTHONPATH\"\n"
    shown = subprocess.run(["sh", "-c", script], capture_output=True, text=True,
                           env={"PATH": os.environ["PATH"]}).stdout.splitlines()
    assert shown == [env["LD_PRELOAD"], env["PYTHONHOME"], env["PYTHONPATH"]]
    assert all(line.startswith(("#", "export ")) for line in res.stdout.splitlines())
