"""The slaves' FMI 2.0 state machine in process (components/slaves/fmi_states.py, base.py):
the table against the standard, ``check_call`` (what the runtime asks before the calls it
answers in C), the FMU state carrying the state machine, and the slave base on CPython 3.9.
The same behaviour through the C API and fmpy: test_conformance.py."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import textwrap
from pathlib import Path

import pytest
import pythonfmu

from cruisefmu_components.slaves import fmi_states as fs
from cruisefmu_components.slaves.base import CallError, InputError
from cruisefmu_components.slaves.engine_simple import EngineSimple
from cruisefmu_components.slaves.fmi_states import StateError

ROOT = Path(__file__).resolve().parents[1]
RUNTIME = sorted((ROOT / "cruisefmu" / "native").glob("fmi2*.c"))  # the runtime's FMI 2.0 functions
PYTHON39 = sorted(Path("/root/.pyenv/versions").glob("3.9*/bin/python"))


def _engine(state: str = "stepComplete") -> EngineSimple:
    """An EngineSimple slave brought to ``state`` through the FMI calls."""
    s = EngineSimple(instance_name="engine")
    if state == "instantiated":
        return s
    s.setup_experiment(0.0, None, None)
    s.enter_initialization_mode()
    if state == "initializationMode":
        return s
    s.exit_initialization_mode()
    if state == "stepFailed":
        s.set_real([_vr(s, "airspeed_mps")], [-1.0])
        assert s.do_step(0.0, 0.1) is False
    elif state == "terminated":
        s.terminate()
    return s


def _vr(slave, name: str) -> int:
    return next(vr for vr, v in slave.vars.items() if v.name == name)


def test_the_table_is_the_standards_for_the_calls_that_move_the_state():
    a = fs.ALLOWED
    assert a["fmi2SetupExperiment"] == a["fmi2EnterInitializationMode"] == {"instantiated"}
    assert a["fmi2ExitInitializationMode"] == {"initializationMode"}
    assert a["fmi2DoStep"] == {"stepComplete"}
    assert a["fmi2Terminate"] == {"stepComplete", "stepFailed"}
    assert a["fmi2GetReal"] == set(fs.STATES) - {"instantiated"}
    assert a["fmi2SetReal"] == {"instantiated", "initializationMode", "stepComplete"}
    assert a["fmi2GetBooleanStatus"] == {"stepComplete", "stepFailed", "terminated"}
    assert a["fmi2Reset"] == a["fmi2FreeInstance"] == a["fmi2SetFMUstate"] == set(fs.STATES)
    assert a["fmi2CancelStep"] == set()        # only in stepInProgress: steps are synchronous


def test_every_fmi_call_the_runtime_exports_for_an_instance_has_a_row():
    # the definitions at the start of a line (the exported functions; helpers are static)
    exported = set(re.findall(r"^(?:fmi2Status|fmi2Component|void|const char \*)\s*(fmi2\w+)\(",
                              "".join(f.read_text() for f in RUNTIME), re.M))
    assert {"fmi2DoStep", "fmi2GetReal", "fmi2GetStatus", "fmi2GetDerivatives"} <= exported
    instance_free = {"fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2Instantiate"}
    for table in (fs.ALLOWED, fs.ME_ALLOWED):   # both interfaces answer every call
        assert exported - instance_free == set(table), exported - instance_free ^ set(table)


@pytest.mark.parametrize("call, state", [
    ("fmi2GetRealStatus", "instantiated"), ("fmi2GetBooleanStatus", "initializationMode"),
    ("fmi2GetStatus", "instantiated"), ("fmi2CancelStep", "stepComplete"),
    ("fmi2GetDirectionalDerivative", "instantiated"), ("fmi2GetRealOutputDerivatives",
                                                        "initializationMode")])
def test_check_call_refuses_a_call_answered_in_c_in_the_wrong_state(call, state):
    s = _engine(state)
    with pytest.raises(StateError) as exc:
        s.check_call(call)
    assert str(exc.value).startswith(f"{call} is not allowed in state {state} (")


@pytest.mark.parametrize("call, state", [
    ("fmi2GetRealStatus", "stepComplete"), ("fmi2GetBooleanStatus", "stepFailed"),
    ("fmi2GetStatus", "terminated"), ("fmi2SetDebugLogging", "instantiated"),
    ("fmi2GetFMUstate", "initializationMode"), ("fmi2SerializeFMUstate", "stepFailed"),
    ("fmi2SetRealInputDerivatives", "initializationMode")])
def test_check_call_allows_a_call_where_the_standard_does(call, state):
    _engine(state).check_call(call)


def test_check_call_of_a_name_that_is_no_fmi_call_is_an_error():
    with pytest.raises(CallError, match="'fmi2DoTheStep' is not an FMI 2.0 function of an instance"):
        _engine().check_call("fmi2DoTheStep")


def test_a_discarded_step_says_why_when_the_next_step_is_refused():
    s = _engine("stepFailed")
    assert s.fmi_state == "stepFailed"
    with pytest.raises(StateError) as exc:
        s.do_step(0.0, 0.1)
    assert "the last fmi2DoStep returned fmi2Discard: engine at t=0 s: airspeed_mps=-1.0 must " \
           "be >= 0; fmi2SetFMUstate to an earlier state" in str(exc.value)


def test_the_fmu_state_carries_the_state_machine_and_the_time():
    s = _engine()
    assert s.do_step(0.0, 0.1)
    saved = s._fmu_state_from_bytes(s._fmu_state_to_bytes(s._get_fmu_state()))
    s.set_real([_vr(s, "airspeed_mps")], [-1.0])
    assert s.do_step(0.1, 0.1) is False and s.fmi_state == "stepFailed"
    s._set_fmu_state(saved)
    assert s.fmi_state == "stepComplete" and s.airspeed_mps == 54.0
    with pytest.raises(CallError, match="currentCommunicationPoint=0.0 s, but the FMU is at t=0.1 s"):
        s.do_step(0.0, 0.1)
    assert s.do_step(0.1, 0.1)
    fresh = EngineSimple(instance_name="fresh")   # instantiated: a state restores it all
    fresh._set_fmu_state(saved)
    assert fresh.fmi_state == "stepComplete" and fresh.do_step(0.1, 0.1)


@pytest.mark.parametrize("change, message", [
    (lambda st: st["variables"].pop("brake_power_W"), "not an FMU state of EngineSimple"),
    (lambda st: st["variables"].update(airspeed_mps=float("nan")), "airspeed_mps=nan in the state"),
    (lambda st: st["variables"].update(brake_power_W=-1.0), "brake_power_W=-1.0 is outside"),
    (lambda st: st["fmi"].update(state="flying"), "not an FMU state of EngineSimple"),
    (lambda st: st.pop("fmi"), "not an FMU state of EngineSimple"),
])
def test_a_state_that_is_not_one_of_this_fmu_is_refused_and_changes_nothing(change, message):
    s = _engine()
    state = json.loads(json.dumps(s._get_fmu_state()))
    change(state)
    s.set_real([_vr(s, "throttle_norm")], [0.7])
    before = s._get_fmu_state()
    with pytest.raises((CallError, InputError), match=re.escape(message)):
        s._set_fmu_state(state)
    assert s._get_fmu_state() == before


def test_setup_experiment_refuses_times_that_are_not_times():
    s = EngineSimple(instance_name="e")
    for args, text in [((float("nan"), None, None), "startTime=nan"),
                       ((0.0, -1.0, None), "stopTime=-1.0: expected a finite time >= startTime=0.0"),
                       ((0.0, None, 0.0), "tolerance=0.0")]:
        with pytest.raises(CallError, match=re.escape(text)):
            s.setup_experiment(*args)
    assert s.fmi_state == "instantiated"
    s.setup_experiment(2.0, 3.0, 1e-6)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    with pytest.raises(CallError, match="currentCommunicationPoint=0.0 s, but the FMU is at t=2.0 s"):
        s.do_step(0.0, 0.1)
    assert s.do_step(2.0, 0.5)


PY39_DRIVER = textwrap.dedent("""
    import math, sys
    from components.slaves.base import ModelSlave, InputError
    from components.slaves.fmi_states import StateError

    class Gain(ModelSlave):
        def __init__(self, **kw):
            super().__init__(**kw)
            self.input("u_m", 1.0, "input")
            self.parameter("k_s", 2.0, "gain", 0.5, 10.0)
            self.tunable("offset_m", 0.0, "offset")
            self.output("y_m", "output")
            self.x = 0.0
        def compute_outputs(self):
            return {"y_m": self.k_s * self.u_m + self.offset_m + self.x}
        def advance(self, t, h):
            self.x += h

    g = Gain(instance_name="g")
    out = []
    for call in (lambda: g.do_step(0.0, 1.0), lambda: g.get_real([3])):
        try:
            call()
        except StateError as exc:
            out.append(str(exc).split(" (")[0])
    g.setup_experiment(0.0, None, None)
    g.enter_initialization_mode()
    for values in ([0.1], [math.nan]):
        try:
            g.set_real([1], values)
        except InputError as exc:
            out.append(str(exc))
    g.exit_initialization_mode()
    g.set_real([0, 2], [3.0, 0.5])
    g.do_step(0.0, 1.0)
    out.append(repr(g.get_real([3])[0]))
    root = g.to_xml()
    out.append(root.find("ModelVariables")[1][0].get("min"))
    print(sys.version_info[:2] == (3, 9), out)
""")


@pytest.mark.skipif(not PYTHON39, reason="no CPython 3.9 under /root/.pyenv")
def test_the_slave_base_runs_on_cpython_3_9(tmp_path):
    """CONTRACTS.md rule 5: the slave base and state machine under 3.9 with pythonfmu
    (pure Python) beside them and nothing else; every slave module compiles there."""
    shutil.copytree(Path(pythonfmu.__file__).parent, tmp_path / "pythonfmu",
                    ignore=shutil.ignore_patterns("__pycache__", "resources", "tests"))
    (tmp_path / "components").mkdir()
    (tmp_path / "components" / "__init__.py").write_text("")
    shutil.copytree(ROOT / "components" / "slaves", tmp_path / "components" / "slaves",
                    ignore=shutil.ignore_patterns("__pycache__"))
    py = str(PYTHON39[-1])
    compiled = subprocess.run([py, "-m", "compileall", "-q", str(tmp_path / "components")],
                              capture_output=True, text=True)
    assert compiled.returncode == 0, compiled.stdout + compiled.stderr
    res = subprocess.run([py, "-I", "-c", f"import sys; sys.path.insert(0, {str(tmp_path)!r})\n"
                          + PY39_DRIVER], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == (
        "True ['fmi2DoStep is not allowed in state instantiated', 'fmi2GetReal is not allowed in "
        "state instantiated', 'k_s=0.1 is outside its range [0.5, 10] s', 'k_s=nan is not a "
        "finite number', '7.5', '0.5']")
