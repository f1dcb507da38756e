"""cruisefmu's FMI runtime (cruisefmu/native/cruisefmu_runtime.c) in a Python
host (fmpy, this process): what it answers beyond the model's own calls, and
the build's fallback to pythonfmu's binary. The C host side: test_c_host.py."""
from __future__ import annotations

import sys
import zipfile
from ctypes import byref, c_char_p, c_void_p
from pathlib import Path

import pytest
import pythonfmu
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2DoStepStatus, fmi2LastSuccessfulTime, fmi2PendingStatus,
                       fmi2Terminated)
from test_fmus import CALLBACKS, LOG  # one logger callback for the process

import cruisefmu.build as build_module
from cruisefmu.build import RECORD_NAME, build

MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
@pytest.fixture(scope="module")
def engine(fmu_dir, tmp_path_factory):
    """(unzip folder, model description, value references) of EngineSimple.fmu"""
    fmu = fmu_dir / "EngineSimple.fmu"
    folder = extract(str(fmu), str(tmp_path_factory.mktemp("native") / "EngineSimple"))
    md = read_model_description(str(fmu))
    return folder, md, {v.name: v.valueReference for v in md.modelVariables}


def _slave(engine, name: str, guid: str | None = None) -> FMU2Slave:
    folder, md, _ = engine
    return FMU2Slave(guid=guid or md.guid, unzipDirectory=folder, modelIdentifier="EngineSimple",
                     instanceName=name)


def _started(engine, name: str) -> FMU2Slave:
    """An instance after initialization, messages on."""
    s = _slave(engine, name)
    s.instantiate(callbacks=CALLBACKS, loggingOn=True)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s


def _messages(name: str) -> list[tuple[int, str, str]]:
    return [(s, c, m) for n, s, c, m in LOG if n == name]


def test_every_fmu_has_the_native_binary_its_record_and_needs_no_execution_tool(fmu_dir):
    for model in MODELS:
        md = read_model_description(str(fmu_dir / f"{model}.fmu"))
        assert md.coSimulation.needsExecutionTool is False, model
        with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as z:
            names = set(z.namelist())
            record = z.read(f"resources/{RECORD_NAME}").decode()
        assert [n for n in names if n.startswith("binaries/")] == [f"binaries/linux64/{model}.so"]
        keys = {line.split(" ", 1)[0] for line in record.splitlines() if not line.startswith("#")}
        assert keys == {"version", "libpython", "home", "stdlib", "site", "module", "class", "guid"}
        assert f"guid {md.guid}\n" in record and f"class {model}\n" in record


def test_sys_path_stays_the_same_over_1000_instantiations(engine):
    before = list(sys.path)
    s = _slave(engine, "syspath")
    for i in range(1000):
        s.instantiate(callbacks=CALLBACKS)
        if i % 250 == 0:
            assert sys.path == before, i
        s.fmi2FreeInstance(s.component)  # freeInstance() would unload the library too
    s.freeLibrary()
    assert sys.path == before


def test_status_inquiries_answer_for_a_synchronous_slave(engine):
    _, _, vr = engine
    s = _started(engine, "status")
    s.doStep(0.0, 0.1)
    assert s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(0.1)
    assert s.getBooleanStatus(fmi2Terminated) is False
    assert s.getStatus(fmi2DoStepStatus) == 0
    assert "no step pending" in s.getStringStatus(fmi2PendingStatus)
    saved = s.getFMUstate()
    s.setReal([vr["airspeed_mps"]], [-1.0])
    with pytest.raises(FMICallException) as exc:
        s.doStep(0.1, 0.1)
    assert exc.value.status == 2                                 # fmi2Discard
    assert s.getBooleanStatus(fmi2Terminated) is False           # a refused input, not an end
    assert s.getStatus(fmi2DoStepStatus) == 2
    assert s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(0.1)
    with pytest.raises(FMICallException) as exc:                 # no integer status in FMI 2.0
        s.getIntegerStatus(fmi2Terminated)
    assert exc.value.status == 2
    with pytest.raises(FMICallException) as exc:
        s.cancelStep()
    assert exc.value.status == 3
    s.setFMUstate(saved)                                          # stepFailed: restore, then on
    s.freeFMUstate(saved)
    s.setReal([vr["airspeed_mps"]], [40.0])
    s.doStep(0.1, 0.1)
    assert s.getBooleanStatus(fmi2Terminated) is False
    s.terminate()
    s.freeInstance()


def test_a_python_exception_is_an_error_status_with_one_line_and_the_instance_lives_on(engine):
    _, _, vr = engine
    s = _started(engine, "exception")
    with pytest.raises(FMICallException) as exc:
        s.getReal([vr["thrust_N"], 9999])                        # no such value reference
    assert exc.value.status == 3                                 # fmi2Error, not fmi2Fatal
    (status, category, message), = [m for m in _messages("exception") if m[0] == 3]
    assert category == "logStatusError" and "\n" not in message
    assert message.startswith("exception: fmi2GetReal: KeyError: 9999"), message
    with pytest.raises(FMICallException) as exc:                  # a Python exception in a setter
        s.setString([vr["thrust_N"]], ["text"])
    assert exc.value.status == 3
    assert s.getReal([vr["thrust_N"]])[0] > 0                     # still usable
    s.doStep(0.0, 0.1)
    s.terminate()
    s.freeInstance()


def test_a_wrong_guid_or_model_exchange_gives_null_with_one_message(engine):
    s = _slave(engine, "guid", guid="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception, match="instantiate"):
        s.instantiate(callbacks=CALLBACKS)
    (status, category, message), = _messages("guid")
    assert status == 4 and category == "logStatusFatal"
    assert "GUID {00000000-0000-0000-0000-000000000000} does not match" in message
    s.freeLibrary()
    _, md, _ = engine
    t = _slave(engine, "me")
    component = t.fmi2Instantiate(b"me", 0, md.guid.encode(),
                                  f"file://{engine[0]}/resources".encode(), byref(CALLBACKS), 0, 0)
    assert not component
    assert "Co-Simulation only" in _messages("me")[0][2]
    t.freeLibrary()


def test_a_state_of_another_kind_is_refused_not_dereferenced(engine):
    s = _slave(engine, "badstate")
    s.instantiate(callbacks=CALLBACKS)
    junk = (c_char_p * 8)()
    with pytest.raises(FMICallException) as exc:
        s.setFMUstate(c_void_p.from_buffer(junk))
    assert exc.value.status == 3
    assert "not an FMU state of this FMU" in _messages("badstate")[-1][2]
    s.freeInstance()


def test_without_a_c_compiler_the_build_says_so_in_one_line_and_uses_pythonfmus_binary(
        tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    (fmu,) = build(tmp_path, only=("EngineSimple",))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no C compiler found" in err[0] and "cruisefmu env" in err[0], err
    md = read_model_description(str(fmu))
    assert md.coSimulation.needsExecutionTool is True
    original = Path(pythonfmu.__file__).parent / "resources/binaries/linux64/libpythonfmu-export.so"
    with zipfile.ZipFile(fmu) as z:
        assert z.read("binaries/linux64/EngineSimple.so") == original.read_bytes()
        assert f"resources/{RECORD_NAME}" not in z.namelist()
        module = z.read("resources/slavemodule.txt").decode().strip()
        assert build_module.REFCOUNT_PIN in z.read(f"resources/{module}.py").decode()
    with pytest.raises(RuntimeError, match="no C compiler found"):
        build(tmp_path / "strict", only=("EngineSimple",), native=True)


def test_no_fmu_imports_scipy(fmu_dir, tmp_path):
    """Start-up: every FMU needs numpy only (components/autopilot.py realizes and
    discretizes its compensators itself, tests/test_compensator.py)."""
    import subprocess
    for model in MODELS:
        folder = Path(extract(str(fmu_dir / f"{model}.fmu"), str(tmp_path / model)))
        module = (folder / "resources" / "slavemodule.txt").read_text().strip()
        code = (f"import sys; sys.path.insert(0, {str(folder / 'resources')!r}); import {module}; "
                "print(sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'numpy'}))")
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             cwd=tmp_path, check=True)
        assert res.stdout.split("\n")[0] == str(["numpy"]), (model, res.stdout, res.stderr)
