"""cruisefmu's FMI runtime (cruisefmu/native) in a Python host (fmpy, this process)
and what the FMUs carry: the answers beyond the model's own calls, the contract
with the slaves (exceptions, ``fmi_status``, ``check_call``), an FMU whose code
fails to import, and the build's fallback to pythonfmu's binary. The C host
side: test_c_host.py."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
import zipfile
from ctypes import byref, c_char_p, c_void_p
from pathlib import Path

import pytest
import pythonfmu
from fmpy.validation import validate_fmu
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2DoStepStatus, fmi2LastSuccessfulTime, fmi2PendingStatus,
                       fmi2Terminated)
from test_c_host import compile_host, fmu_args, host_command, outputs, unzip
from test_fmus import CALLBACKS, LOG  # one logger callback for the process

import cruisefmu.fmu_build.build as build_module
from cruisefmu.fmu_build.build import BYTECODE, COMPONENTS_DIR, RECORD_NAME, build
from cruisefmu.fmu_build.carried_python import PYTHON_DIR

MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
BUDGET_BYTES = 5 * 1024 * 1024


@pytest.fixture(scope="module")
def engine(fmu_dir, tmp_path_factory):
    """(unzip folder, model description, value references) of EngineSimple.fmu"""
    fmu = fmu_dir / "EngineSimple.fmu"
    folder = extract(str(fmu), str(tmp_path_factory.mktemp("native") / "EngineSimple"))
    md = read_model_description(str(fmu))
    return folder, md, {v.name: v.valueReference for v in md.modelVariables}


def _slave(engine, name: str, guid: str | None = None) -> FMU2Slave:
    folder, md, _ = engine
    return FMU2Slave(guid=guid or md.guid, unzipDirectory=folder,
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)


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


def _record(fmu: Path) -> dict[str, list[str]]:
    with zipfile.ZipFile(fmu) as z:
        text = z.read(f"resources/{RECORD_NAME}").decode()
    out: dict[str, list[str]] = {}
    for line in text.splitlines():
        if line and not line.startswith("#"):
            key, _, value = line.partition(" ")
            out.setdefault(key, []).append(value)
    return out


# --------------------------------------------------------------------------- what an FMU holds
def test_every_fmu_carries_its_binary_a_cpython_and_its_record(fmu_dir):
    for model in MODELS:
        fmu = fmu_dir / f"{model}.fmu"
        md = read_model_description(str(fmu))
        assert md.coSimulation.needsExecutionTool is False, model
        with zipfile.ZipFile(fmu) as z:
            names = set(z.namelist())
        assert [n for n in names if n.startswith("binaries/")] == [f"binaries/linux64/{model}.so"]
        rec = _record(fmu)
        assert {"version", "libpython", "stdlib", "module", "class", "guid", "preload"} <= set(rec)
        assert rec["guid"] == [md.guid] and rec["class"] == [model]
        assert rec["version"] == [f"{sys.version_info[0]}.{sys.version_info[1]}"]
        assert f"resources/{rec['libpython'][0]}" in names
        assert rec["stdlib"] == [f"{PYTHON_DIR}/python{sys.version_info[0]}{sys.version_info[1]}.zip",
                                 f"{PYTHON_DIR}/lib-dynload"]
        assert f"resources/{rec['stdlib'][0]}" in names
        # pythonfmu's slave framework under a private name, without its builder
        framework = {n.split("/")[1] for n in names if n.startswith("resources/cruisefmu_pythonfmu_")}
        assert len(framework) == 1
        assert f"resources/{framework.pop()}/fmi2slave.py" in names
        assert not any(n.endswith("/builder.py") for n in names)


def test_the_carried_standard_library_is_compiled_stored_and_complete(fmu_dir, tmp_path):
    """Stored entries (zipimport reads them without zlib); every module preloaded is in the
    zip or frozen/built into the interpreter (then the zip need not hold it)."""
    fmu = fmu_dir / "EngineSimple.fmu"
    rec = _record(fmu)
    with zipfile.ZipFile(fmu) as z:
        inner = z.read(f"resources/{rec['stdlib'][0]}")
    (tmp_path / "std.zip").write_bytes(inner)
    with zipfile.ZipFile(tmp_path / "std.zip") as z:
        infos = z.infolist()
    assert infos and all(i.compress_type == zipfile.ZIP_STORED for i in infos)
    assert all(i.filename.endswith(".pyc") for i in infos)
    held = {i.filename[:-4].replace("/__init__", "").replace("/", ".") for i in infos}
    assert set(rec["preload"]) <= held
    assert {"encodings", "encodings.utf_8"} <= held


def test_each_fmu_file_is_within_the_5_mb_budget(fmu_dir):
    sizes = {m: (fmu_dir / f"{m}.fmu").stat().st_size for m in MODELS}
    assert all(size <= BUDGET_BYTES for size in sizes.values()), sizes


def test_the_carried_modules_follow_the_code(tmp_path):
    """The list is computed: a module the slaves start to import is carried."""
    copy = tmp_path / "components"
    shutil.copytree(COMPONENTS_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    slave = copy / "slaves" / "engine_simple.py"
    slave.write_text(slave.read_text() + "\nimport colorsys  # noqa: E402,F401\n")
    (fmu,) = build(tmp_path / "out", only=("EngineSimple",), components_dir=copy)
    assert "colorsys" in _record(fmu)["preload"]


# --------------------------------------------------------------------------- answers in C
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
    assert not any(m == "pythonfmu" or m.startswith("pythonfmu.") for m in sys.modules
                   if "cruisefmu_pythonfmu" in str(getattr(sys.modules[m], "__file__", "")))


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


def test_a_wrong_guid_or_an_unknown_fmu_type_gives_null_with_one_message(engine):
    s = _slave(engine, "guid", guid="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception, match="instantiate"):
        s.instantiate(callbacks=CALLBACKS)
    (status, category, message), = _messages("guid")
    assert status == 4 and category == "logStatusFatal"
    assert "GUID {00000000-0000-0000-0000-000000000000} does not match" in message
    s.freeLibrary()
    _, md, _ = engine
    t = _slave(engine, "kind")
    component = t.fmi2Instantiate(b"kind", 2, md.guid.encode(),
                                  f"file://{engine[0]}/resources".encode(), byref(CALLBACKS), 0, 0)
    assert not component
    assert "fmuType 2 is neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)" in \
        _messages("kind")[0][2]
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


# --------------------------------------------------------------------------- the contract
CONTRACT_PATCH = '''

class _Refused(Exception):
    fmi_status = "discard"


class _Warned(Exception):
    fmi_status = "warning"


def _check_call(self, name):
    self.checked.append(name)
    if name == "fmi2GetIntegerStatus":
        raise _Refused("refused by check_call")
    if name == "fmi2GetStringStatus":
        raise RuntimeError("error from check_call")
    if name == "fmi2GetStatus":
        raise _Warned("warned by check_call")


_plain_step = EngineSimple.do_step


def _step(self, current_time, step_size):
    if self.throttle_norm == 0.25:
        raise _Refused("step refused by an exception")
    if self.throttle_norm == 0.75:
        raise ValueError("step failed by an exception")
    return _plain_step(self, current_time, step_size)


_plain_init = EngineSimple.__init__


def _init(self, **kwargs):
    _plain_init(self, **kwargs)
    self.checked = []


EngineSimple.__init__ = _init
EngineSimple.check_call = _check_call
EngineSimple.do_step = _step
'''


@pytest.fixture(scope="module")
def contract_fmu(tmp_path_factory):
    """EngineSimple with a check_call and exceptions that name their status."""
    tmp = tmp_path_factory.mktemp("contract")
    copy = tmp / "components"
    shutil.copytree(COMPONENTS_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    slave = copy / "slaves" / "engine_simple.py"
    slave.write_text(slave.read_text() + CONTRACT_PATCH)
    (fmu,) = build(tmp / "out", only=("EngineSimple",), components_dir=copy)
    folder = extract(str(fmu), str(tmp / "unzipped"))
    md = read_model_description(str(fmu))
    return folder, md, {v.name: v.valueReference for v in md.modelVariables}


def test_check_call_comes_first_and_its_exception_gives_the_status_it_names(contract_fmu):
    s = _started(contract_fmu, "contract")
    s.doStep(0.0, 0.1)
    with pytest.raises(FMICallException) as exc:
        s.getIntegerStatus(fmi2Terminated)
    assert exc.value.status == 2                                        # fmi_status = "discard"
    with pytest.raises(FMICallException) as exc:
        s.getStringStatus(fmi2PendingStatus)
    assert exc.value.status == 3                                        # a plain exception
    assert s.getStatus(fmi2DoStepStatus) == 0   # "warning": fmi2Warning, and the answer given
    assert s.getBooleanStatus(fmi2Terminated) is False                  # check_call passed
    messages = _messages("contract")
    assert (2, "logStatusDiscard", "contract: fmi2GetIntegerStatus: refused by check_call") in messages
    assert (3, "logStatusError",
            "contract: fmi2GetStringStatus: RuntimeError: error from check_call") in messages
    assert (1, "logStatusWarning", "contract: fmi2GetStatus: warned by check_call") in messages
    s.terminate()
    s.freeInstance()


def test_an_exception_in_do_step_leaves_the_runtimes_bookkeeping_as_it_was(contract_fmu):
    _, _, vr = contract_fmu
    s = _started(contract_fmu, "bookkeeping")
    s.doStep(0.0, 0.1)
    for throttle, status in ((0.25, 2), (0.75, 3)):
        s.setReal([vr["throttle_norm"]], [throttle])
        with pytest.raises(FMICallException) as exc:
            s.doStep(0.1, 0.1)
        assert exc.value.status == status
        assert s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(0.1)
        assert s.getStatus(fmi2DoStepStatus) == 0
    assert (2, "logStatusDiscard", "bookkeeping: fmi2DoStep: step refused by an exception") \
        in _messages("bookkeeping")
    s.setReal([vr["throttle_norm"]], [0.5])
    s.doStep(0.1, 0.1)
    assert s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(0.2)
    s.terminate()
    s.freeInstance()


def test_free_instance_never_calls_check_call(contract_fmu):
    folder, md, _ = contract_fmu
    code = textwrap.dedent(f"""
        import json, sys
        from fmpy.fmi2 import FMU2Slave
        s = FMU2Slave(guid={md.guid!r}, unzipDirectory={str(folder)!r}, modelIdentifier="EngineSimple")
        s.instantiate()
        slave_cls = [m for n, m in sys.modules.items() if n.endswith(".slaves.engine_simple")][0].EngineSimple
        seen = []
        slave_cls.check_call = lambda self, name: seen.append(name)
        s.reset()  # a fresh slave object, which has the check_call above
        s.getBooleanStatus(3)  # fmi2Terminated
        s.fmi2FreeInstance(s.component)
        print(json.dumps(seen))
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout.splitlines()[-1]) == ["fmi2GetBooleanStatus"]


# --------------------------------------------------------------------------- a broken FMU
@pytest.fixture(scope="module")
def broken_fmu(tmp_path_factory):
    """EngineSimple whose model code fails to import (after part of the bundle is loaded):
    built from a copy of components/ (its own bundle name), then its slave module broken
    and the compiled bundle left out (so the broken source is what is imported)."""
    tmp = tmp_path_factory.mktemp("broken")
    copy = tmp / "components"
    shutil.copytree(COMPONENTS_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    slave = copy / "slaves" / "engine_simple.py"
    slave.write_text(slave.read_text() + "\n# the copy that is broken after the build\n")
    (built,) = build(tmp / "out", only=("EngineSimple",), components_dir=copy, native=True)
    fmu = tmp / "EngineSimple.fmu"
    with zipfile.ZipFile(built) as src, zipfile.ZipFile(fmu, "w") as dst:
        for info in src.infolist():
            if info.filename == f"resources{BYTECODE}":
                continue
            data = src.read(info)
            if info.filename.endswith("/slaves/engine_simple.py"):
                data += b"\nraise ImportError('broken on purpose')\n"
            dst.writestr(info, data)
    return fmu


def test_a_broken_fmu_leaves_nothing_in_sys_modules_and_a_good_one_loads_after_it(
        broken_fmu, fmu_dir, tmp_path):
    code = textwrap.dedent(f"""
        import json, shutil, sys
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        out = {{}}
        for tag, path in (("broken", {str(broken_fmu)!r}), ("good", {str(fmu_dir / "EngineSimple.fmu")!r})):
            md = read_model_description(path)
            d = extract(path)
            before = set(sys.modules)
            s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="EngineSimple")
            try:
                s.instantiate()
                s.setupExperiment(startTime=0.0); s.enterInitializationMode(); s.exitInitializationMode()
                s.doStep(0.0, 0.1)
                out[tag] = s.getReal([0])[0]
                s.terminate(); s.freeInstance()
            except Exception as exc:
                out[tag] = str(exc)
            out[tag + " new"] = sorted(m for m in set(sys.modules) - before
                                       if m.startswith(("cruisefmu_", "pythonfmu", "engine_simple_")))
            shutil.rmtree(d)   # as libcosim does: the folder is gone after loading
        print(json.dumps(out))
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    r = json.loads(res.stdout.splitlines()[-1])
    assert r["broken"] == "Failed to instantiate model"
    assert r["broken new"] == []
    assert isinstance(r["good"], float) and r["good"] > 0, r
    assert r["good new"] and not any(m.startswith("pythonfmu") for m in r["good new"])


def test_in_a_c_host_a_broken_fmu_then_a_good_one_in_the_carried_python(
        broken_fmu, fmu_dir, tmp_path):
    host = compile_host(tmp_path / "fmu_host")
    broken = unzip(broken_fmu, tmp_path / "broken")
    good = unzip(fmu_dir / "EngineSimple.fmu", tmp_path / "good")
    mds = [read_model_description(str(p)) for p in (broken_fmu, fmu_dir / "EngineSimple.fmu")]
    groups = [fmu_args(broken, mds[0], {}, ("thrust_N",)), fmu_args(good, mds[1], {}, ("thrust_N",))]
    command = host_command(host, groups, 2, 0.1)
    res = subprocess.run([command[0], "--skip-failed", *command[1:]], capture_output=True,
                         text=True, env={"PATH": "/usr/bin:/bin"}, cwd=tmp_path)
    assert res.returncode == 4, res.stdout + res.stderr          # one FMU left out, the other ran
    assert "broken on purpose" in res.stdout
    assert len(outputs(res.stdout, 1)) == 3 and outputs(res.stdout, 1)[0][0] > 0


# --------------------------------------------------------------------------- fallback, imports
def test_without_a_c_compiler_the_build_says_so_in_one_line_and_uses_pythonfmus_binary(
        tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    (fmu,) = build(tmp_path, only=("EngineSimple",))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no C compiler found" in err[0] and "cruisefmu env" in err[0], err
    md = read_model_description(str(fmu))
    assert md.coSimulation.needsExecutionTool is True
    assert md.modelExchange is None and md.numberOfEventIndicators == 0  # Co-Simulation only
    assert validate_fmu(str(fmu)) == []
    original = Path(pythonfmu.__file__).parent / "resources/binaries/linux64/libpythonfmu-export.so"
    with zipfile.ZipFile(fmu) as z:
        assert z.read("binaries/linux64/EngineSimple.so") == original.read_bytes()
        assert f"resources/{RECORD_NAME}" not in z.namelist()
        assert not any(n.startswith(f"resources/{PYTHON_DIR}/") for n in z.namelist())
        module = z.read("resources/slavemodule.txt").decode().strip()
        assert build_module.REFCOUNT_PIN in z.read(f"resources/{module}.py").decode()
    with pytest.raises(RuntimeError, match="no C compiler found"):
        build(tmp_path / "strict", only=("EngineSimple",), native=True)


def test_no_fmu_imports_scipy_and_numpy_only_where_the_record_says(fmu_dir, tmp_path):
    for model in MODELS:
        folder = Path(extract(str(fmu_dir / f"{model}.fmu"), str(tmp_path / model)))
        module = (folder / "resources" / "slavemodule.txt").read_text().strip()
        code = (f"import sys; sys.path.insert(0, {str(folder / 'resources')!r}); import {module}; "
                "print(sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'numpy'}))")
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             cwd=tmp_path, check=True)
        needs = _record(fmu_dir / f"{model}.fmu").get("needs", [])
        assert res.stdout.split("\n")[0] == str(sorted(set(needs) & {"numpy"})), (model, res.stdout)


def test_in_the_builds_cpython_the_bundle_is_not_compiled_again_and_files_are_its_sources(engine):
    """The code compiled at build time is loaded (no compile at start-up); ``__file__`` is
    still the source beside it, so the models find their data next to it."""
    folder, md, _ = engine
    s = _slave(engine, "compiled")
    s.instantiate(callbacks=CALLBACKS)
    bundle = next(n for n in Path(folder, "resources").iterdir()
                  if n.name.startswith("cruisefmu_bundle_")).name
    module = sys.modules[f"{bundle}.engines"]
    assert type(module.__spec__.loader).__name__ == "_Loader"
    assert Path(module.__file__).is_file() and Path(module.__file__).name == "engines.py"
    s.freeInstance()
