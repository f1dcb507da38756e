"""The FMUs in a host that is not Python: tests/c_host/fmu_host.c, a plain C
FMI 2.0 host (dlopen, fmi2Instantiate ... fmi2FreeInstance), run as a separate
process with the settings of ``cruisefmu env`` (cruisefmu.hostenv)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from components.engines import ComplexEngine
from cruisefmu.hostenv import host_environment

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")

SOURCE = Path(__file__).with_name("c_host") / "fmu_host.c"
ENGINE = ComplexEngine()


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("c_host") / "fmu_host"
    res = subprocess.run(["gcc", "-std=c11", "-Wall", "-Wextra", "-Werror", "-O1", "-o", str(exe),
                          str(SOURCE), "-ldl"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return exe


@pytest.fixture(scope="module")
def engine_complex(fmu_dir, tmp_path_factory):
    """(unzip folder, GUID, value references) of EngineComplex.fmu."""
    folder = tmp_path_factory.mktemp("EngineComplex unzipped")  # a space: URI gets %20
    with zipfile.ZipFile(fmu_dir / "EngineComplex.fmu") as z:
        z.extractall(folder)
    for so in folder.glob("binaries/*/*"):
        so.chmod(0o755)
    md = read_model_description(str(fmu_dir / "EngineComplex.fmu"))
    return folder, md.guid, {v.name: v.valueReference for v in md.modelVariables}


def _run(host, engine_complex, steps, h, sets, gets, env):
    folder, guid, vr = engine_complex
    args = [str(host), str(folder), "EngineComplex", guid, str(steps), repr(h)]
    args += [f"{vr[k]}={v!r}" for k, v in sets.items()] + [f"?{vr[k]}" for k in gets]
    return subprocess.run(args, capture_output=True, text=True, timeout=120, env=env)


def _host_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env.update(host_environment())
    return env


def _outputs(stdout: str) -> list[list[float]]:
    return [[float(x) for x in line.split()[3:]] for line in stdout.splitlines()
            if line.startswith("out ")]


@pytest.mark.parametrize("start,command,speed,altitude", [
    (0.6, 0.6, 54.0, 2438.0), (0.2, 0.9, 35.0, 500.0), (1.0, 0.3, 5.0, 7000.0)])
def test_c_host_gets_the_python_models_thrust_and_exits_cleanly(host, engine_complex, start,
                                                                 command, speed, altitude):
    res = _run(host, engine_complex, 10, 0.05,
               {"throttle_start_norm": start, "throttle_norm": command, "airspeed_mps": speed,
                "altitude_m": altitude},
               ("thrust_N", "throttle_position_norm", "propeller_efficiency_norm"), _host_env())
    # 0, not a crash: the interpreter the FMU started is finalized at exit (EXIT_PIN)
    assert res.returncode == 0, res.stdout + res.stderr
    rows = _outputs(res.stdout)
    assert len(rows) == 11
    assert rows[0][1] == start                      # valid right after initialization
    for thrust, position, efficiency in rows:
        want = ENGINE.evaluate(position, speed, altitude)
        assert thrust == pytest.approx(want.thrust_N, rel=1e-12)
        assert efficiency == pytest.approx(want.propeller_efficiency, rel=1e-12)
    assert (rows[-1][1] != start) == (command != start)


def test_c_host_logger_receives_the_discard_message_of_a_bad_input(host, engine_complex):
    res = _run(host, engine_complex, 3, 0.1, {"airspeed_mps": -1.0}, ("thrust_N",), _host_env())
    assert res.returncode == 3, res.stdout + res.stderr
    assert "status doStep 2" in res.stdout
    assert "log 2 logStatusDiscard c_host at t=0 s: airspeed_mps=-1.0 must be >= 0" in res.stdout


def test_without_libpython_preloaded_the_binary_cannot_be_loaded(host, engine_complex):
    env = {k: v for k, v in _host_env().items() if k != "LD_PRELOAD"}
    res = _run(host, engine_complex, 1, 0.1, {}, ("thrust_N",), env)
    assert res.returncode == 2
    assert "undefined symbol: _Py" in res.stderr or "undefined symbol: Py" in res.stderr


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
