"""FMI 3.0 conformance of the four FMI 3.0 FMUs: every Co-Simulation case of
tests/test_conformance.py run again through FMI 3.0's calls, with FMI 3.0's statuses and
messages, in a plain C host (tests/c_host/conformance3_host.c, empty environment, empty
working directory) and through fmpy's FMU3Slave in this process; both must give the same
statuses, values and messages.

Each FMI 2.0 case becomes its FMI 3.0 counterpart by ``to_fmi3``: fmi2SetupExperiment's
times go with fmi3EnterInitializationMode, and the status inquiries, which FMI 3.0 does not
have, are what fmi3DoStep returns (lastSuccessfulTime, terminateSimulation). Where FMI 3.0
answers otherwise the tests say so: the getters work in instantiated (start values); a
failed initialization leaves the FMU in terminated, not error; a discarded step leaves it in
stepMode at the time it was (a host may retry, "the FMU is in the same state as before the
call"), not in stepFailed; the calls answered in C are fmi3GetOutputDerivatives,
fmi3EnterStepMode, fmi3GetClock and fmi3EnterConfigurationMode. FMI 3.0's own: the logger is
called only for the categories on (fmi3SetDebugLogging), an instantiation the FMU cannot
serve returns NULL with one message, the other value types are refused naming the variable,
and a few Model Exchange calls in and out of order.
"""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest
import test_conformance as fmi2_cases
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3Int32, fmi3ValueReference
from test_conformance import BAD_VR, FAILING_INITIALIZATION, ILLEGAL_STEPS, MODELS, _outside, _vals

from helpers.conformance import (DISCARD, ERROR, LOGGER3, OK, Model, assert_same_events,
                                 compile_host, load_model, play, run_case, run_scripts, script)
from helpers.conformance import clean as _clean
from helpers.conformance import refused as _refused

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")

DRIVERS = ("c", "fmpy")


def to_fmi3(lines: list[str]) -> list[str]:
    """An FMI 2.0 case's script in FMI 3.0's calls (see the module's docstring)."""
    out, times = [], "0"
    for line in lines:
        cmd, _, rest = line.partition(" ")
        if cmd == "setup":
            times = rest
        elif cmd == "enter":
            out.append(f"enter {times}")
        elif cmd not in ("status", "realstatus", "boolstatus"):
            out.append(line)
    return out


# every Co-Simulation case of test_conformance.py, in FMI 3.0's calls
CASES = {name: (lambda m, _fn=fn: to_fmi3(_fn(m))) for name, fn in fmi2_cases.CASES.items()
         if name not in fmi2_cases.FMI2_ONLY}


def case_logging(m: Model) -> list[str]:
    """FMI 3.0: nothing logged with logging off; fmi3SetDebugLogging switches categories."""
    return ["instantiate_quiet", "step 0 0.05", "debug 1", "step 0 0.05",
            "debug 0 logStatusError", "step 0 0.05", "debug 1 logStatusError", "step 0 0.05",
            "debug 0", "step 0 0.05", "debug 1", "step 0 0.05", "free"]


def case_instantiations(m: Model) -> list[str]:
    """Refused instantiations, and the value types these FMUs have no variable of."""
    first = m.vr[m.fixed[0]] if m.fixed else 0
    return ["instantiate_events", "instantiate_se", "instantiate", f"getint {first}",
            f"setint {BAD_VR}=1", "enter", "exit", "getint", "free"]


CASES.update(logging=case_logging, instantiations=case_instantiations)


# ------------------------------------------------------------------------- the FMUs
@pytest.fixture(scope="module")
def models(fmu3_dir, tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("conformance fmi3 fmus")  # a space in the path
    return {m: load_model(m, fmu3_dir / f"{m}.fmu", root / f"{m} unzipped") for m in MODELS}


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_host(tmp_path_factory.mktemp("conformance3_host") / "conformance3_host",
                        "conformance3_host.c")


def _run_fmpy(m: Model) -> dict:
    """The same script through fmpy's FMU3Slave, in this process."""
    held = {}
    states = {}

    def fmu():
        return held["fmu"]

    def pairs(args):
        return [int(a.split("=")[0]) for a in args], [float(a.split("=")[1]) for a in args]

    def raw(name, *args):
        return lambda: getattr(fmu(), name)(fmu().component, *args)

    def ints(args, value=None):
        vrs, values = pairs(args) if value is None else ([int(a) for a in args], None)
        refs = (fmi3ValueReference * len(vrs))(*vrs)
        if values is None:
            return lambda: fmu().fmi3GetInt32(fmu().component, refs, len(vrs),
                                              (fmi3Int32 * len(vrs))(), len(vrs))
        return lambda: fmu().fmi3SetInt32(fmu().component, refs, len(vrs),
                                          (fmi3Int32 * len(vrs))(*map(int, values)), len(vrs))

    calls = {
        "enter": lambda a: ("fmi3EnterInitializationMode", lambda: fmu().enterInitializationMode(
            startTime=float(a[0]) if a else 0.0, stopTime=float(a[1]) if len(a) > 1 else None)),
        "exit": lambda a: ("fmi3ExitInitializationMode", lambda: fmu().exitInitializationMode()),
        "terminate": lambda a: ("fmi3Terminate", lambda: fmu().terminate()),
        "reset": lambda a: ("fmi3Reset", lambda: fmu().reset()),
        "step": lambda a: ("fmi3DoStep", lambda: [float(v) for v in fmu().doStep(
            float(a[0]), float(a[1]))]),
        "set": lambda a: ("fmi3SetFloat64", lambda: fmu().setFloat64(*pairs(a))),
        "get": lambda a: ("fmi3GetFloat64", lambda: list(fmu().getFloat64([int(x) for x in a]))),
        "getint": lambda a: ("fmi3GetInt32", ints(a, value=False)),
        "setint": lambda a: ("fmi3SetInt32", ints(a)),
        "getstate": lambda a: ("fmi3GetFMUState",
                               lambda: states.__setitem__(a[0], fmu().getFMUState())),
        "setstate": lambda a: ("fmi3SetFMUState", lambda: fmu().setFMUState(states[a[0]])),
        "freestate": lambda a: ("fmi3FreeFMUState", lambda: fmu().freeFMUState(states.pop(a[0]))),
        "debug": lambda a: ("fmi3SetDebugLogging", lambda: fmu().setDebugLogging(
            bool(int(a[0])), a[1:])),
        "outder": lambda a: ("fmi3GetOutputDerivatives", lambda: fmu().getOutputDerivatives(
            [int(x) for x in a], [1] * len(a)) and None),
        "stepmode": lambda a: ("fmi3EnterStepMode", raw("fmi3EnterStepMode")),
        "configure": lambda a: ("fmi3EnterConfigurationMode", raw("fmi3EnterConfigurationMode")),
        "evaluate": lambda a: ("fmi3EvaluateDiscreteStates", raw("fmi3EvaluateDiscreteStates")),
    }

    def instantiate(cmd):
        cls = FMU3Model if cmd == "instantiate_me" else FMU3Slave
        held["fmu"] = cls(guid=m.guid, unzipDirectory=str(m.folder), modelIdentifier=m.name,
                          instanceName="host")
        try:
            if cmd == "instantiate_me":
                held["fmu"].instantiate(loggingOn=True, logMessage=LOGGER3)
            else:
                held["fmu"].instantiate(loggingOn=cmd != "instantiate_quiet", logMessage=LOGGER3,
                                        eventModeUsed=cmd == "instantiate_events")
        except Exception:  # noqa: BLE001 - fmpy's "Failed to instantiate FMU"
            return False
        return True

    def release():
        held["fmu"].fmi3FreeInstance(held["fmu"].component)

    cases = play(script({k: v for k, v in CASES.items() if k != "instantiations"}, m), calls,
                 instantiate, release, version="fmi3")
    held["fmu"].freeLibrary()
    return cases


@pytest.fixture(scope="module")
def results(host, models, tmp_path_factory) -> dict:
    """driver -> model -> case -> [Event]."""
    return {"c": run_scripts(host, models, lambda m: script(CASES, m), tmp_path_factory),
            "fmpy": {name: _run_fmpy(m) for name, m in models.items()}}


# ------------------------------------------------------------------------- the tests
@pytest.mark.parametrize("model", MODELS)
def test_both_hosts_get_the_same_statuses_values_and_messages(results, model):
    c = dict(results["c"][model])
    del c["instantiations"]  # fmpy refuses a Scheduled Execution before the FMU sees it
    assert_same_events(c, results["fmpy"][model])


WRONG_STATE_REFUSALS = [  # (call, state) of the refused calls of wrong_state in FMI 3.0
    ("fmi3DoStep", "instantiated"), ("fmi3ExitInitializationMode", "instantiated"),
    ("fmi3Terminate", "instantiated"),
    ("fmi3EnterInitializationMode", "initializationMode"), ("fmi3DoStep", "initializationMode"),
    ("fmi3Terminate", "initializationMode"),
    ("fmi3ExitInitializationMode", "stepMode"), ("fmi3EnterInitializationMode", "stepMode"),
    ("fmi3Terminate", "terminated"), ("fmi3DoStep", "terminated"),
    ("fmi3SetFloat64", "terminated"), ("fmi3ExitInitializationMode", "terminated"),
    ("fmi3EnterInitializationMode", "terminated"), ("fmi3DoStep", "instantiated"),
]


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_a_call_in_the_wrong_state_is_an_error_naming_the_call_and_the_state(results, model,
                                                                             driver):
    events = results[driver][model]["wrong_state"]
    refused = [e for e in events if e.status == ERROR]
    assert [e.call for e in refused] == [call for call, _ in WRONG_STATE_REFUSALS]
    for event, (call, state) in zip(refused, WRONG_STATE_REFUSALS):
        _refused(event, f"host: {call}: ", f"{call} is not allowed in state {state}")
    for event in events:
        if event.status != ERROR:
            _clean(event)
    gets = [e for e in events if e.call == "fmi3GetFloat64"]
    # FMI 3.0 reads in instantiated too: the start outputs, before and after the reset
    assert len(gets) == 7 and gets[5].values == gets[0].values
    assert gets[4].values == gets[3].values and gets[6].values == gets[3].values


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_a_non_finite_input_or_parameter_is_refused_naming_it_and_nothing_changes(
        results, models, model, driver):
    m = models[model]
    for case, names in (("non_finite_inputs", m.inputs), ("non_finite_parameters",
                                                          m.fixed + m.tunable)):
        events = results[driver][model][case]
        sets = [e for e in events if e.call == "fmi3SetFloat64"]
        assert len(sets) == 3 * len(names)
        for k, name in enumerate(names):
            for j, bad in enumerate((math.nan, math.inf, -math.inf)):
                _refused(sets[3 * k + j], f"fmi3SetFloat64: InputError: {name}={bad!r} is not a "
                                          "finite number")
        gets = [e for e in events if e.call == "fmi3GetFloat64"]
        assert all(g.status == OK and g.values == gets[0].values for g in gets)
    assert [e.status for e in events if e.call in ("fmi3ExitInitializationMode", "fmi3DoStep")] \
        == [OK, OK]


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_a_parameter_outside_its_declared_range_is_refused_with_the_range(results, models, model,
                                                                          driver):
    m, events = models[model], results[driver][model]["out_of_range"]
    sets = [e for e in events if e.call == "fmi3SetFloat64"]
    for event, (name, value) in zip(sets, _outside(m)):
        _refused(event, f"fmi3SetFloat64: InputError: {name}={value!r} is outside its range")
    get = next(e for e in events if e.call == "fmi3GetFloat64")
    assert get.values == [float(m.starts[n]) for n in m.fixed + m.tunable]   # nothing written
    for event in sets[len(_outside(m)):]:
        _clean(event)


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_one_bad_value_reference_or_value_in_a_call_writes_nothing(results, models, model, driver):
    fmi2_cases.check_mixed_references(
        models[model], results[driver][model]["mixed_references"], "fmi3SetFloat64",
        "fmi3GetFloat64", "is a fixed parameter: it can be set only before "
                          "fmi3ExitInitializationMode (state stepMode)")


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_an_illegal_step_is_an_error_with_its_values_and_the_fmu_stays_put(results, model, driver):
    events = results[driver][model]["illegal_steps"]
    steps = [e for e in events if e.call == "fmi3DoStep"]
    assert steps[0].status == OK and steps[0].values == [0.0, 0.0, 0.0, 0.05]
    for event, (t, h) in zip(steps[1:], ILLEGAL_STEPS):
        if not 0.0 < h < math.inf:
            _refused(event, f"fmi3DoStep: CallError: communicationStepSize={h!r} s: expected a "
                            "finite step > 0")
        else:
            _refused(event, f"currentCommunicationPoint={0.05 + t!r} s, but the FMU is at "
                            "t=0.05 s")
    gets = [e for e in events if e.call == "fmi3GetFloat64"]
    assert all(g.values == gets[0].values for g in gets)      # nothing moved
    right = steps[len(ILLEGAL_STEPS) + 1]
    assert right.status == OK and right.values[3] == pytest.approx(0.1)   # lastSuccessfulTime
    last = steps[len(ILLEGAL_STEPS) + 2:]    # with stopTime 0.1
    assert last[0].status == OK
    _refused(last[1], "the step to t=0.15000000000000002 s passes stopTime=0.1 s "
                      "(fmi3EnterInitializationMode)")
    assert last[2].status == OK


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_a_fixed_parameter_is_refused_after_initialization_naming_it(results, models, model,
                                                                     driver):
    m, events = models[model], results[driver][model]["fixed_after_initialization"]
    sets = [e for e in events if e.call == "fmi3SetFloat64"]
    assert len(sets) == len(m.fixed)
    for event, name in zip(sets, m.fixed):
        _refused(event, f"{name} is a fixed parameter: it can be set only before "
                        "fmi3ExitInitializationMode (state stepMode)")


@pytest.mark.parametrize("driver", DRIVERS)
def test_a_tunable_parameter_acts_from_the_next_output_and_step_within_its_range(results, driver):
    events = results[driver]["Autopilot"]["tunable_between_steps"]
    gets = [e for e in events if e.call == "fmi3GetFloat64"]
    before, now = gets[0].values[0], gets[1].values[0]
    assert now == pytest.approx(before + 0.01, abs=1e-12)
    sets = [e for e in events if e.call == "fmi3SetFloat64"]
    _clean(sets[0])
    _refused(sets[1], "fmi3SetFloat64: InputError: elevator_trim_rad=2.0 is outside its range")
    _refused(sets[2], "elevator_cmd_min_rad=0.3 must be below elevator_cmd_max_rad=0.2")
    _clean(sets[4])
    _refused(sets[5], "gamma compensator", "compensator denominator is all zeros")
    assert [e.status for e in events if e.call == "fmi3DoStep"] == [OK, OK, OK]


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", sorted(FAILING_INITIALIZATION))
def test_a_failed_initialization_leaves_the_fmu_terminated_until_a_reset(results, model, driver):
    events = results[driver][model]["failed_initialization"]
    values, text = FAILING_INITIALIZATION[model]
    assert [e.call for e in events[:7]] == [
        "fmi3Instantiate", "fmi3EnterInitializationMode", "fmi3SetFloat64",
        "fmi3ExitInitializationMode", "fmi3DoStep", "fmi3GetFloat64", "fmi3Terminate"]
    _refused(events[3], "fmi3ExitInitializationMode: InitializationError: initialization "
                        "failed: ", text)
    _refused(events[4], "fmi3DoStep is not allowed in state terminated", text,
             "fmi3Reset or fmi3FreeInstance")
    assert events[5].values == list(values.values())    # the parameters stay readable
    _refused(events[6], "fmi3Terminate is not allowed in state terminated")
    assert [e.status for e in events[7:]] == [OK, OK, OK, OK, OK, "done"]


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", ["EngineSimple", "EngineComplex"])
def test_a_discarded_step_leaves_the_fmu_in_step_mode_and_a_host_can_step_on(results, model,
                                                                            driver):
    events = results[driver][model]["stale_outputs"]
    k = [e.call for e in events].index("fmi3GetFMUState")
    _refused(events[k + 2], "fmi3GetFloat64: InputError: no outputs for the current values: "
                            "airspeed_mps=-5.0 must be >= 0")
    for step in (events[k + 4], events[k + 5]):       # the same refusal, again: no stepFailed
        assert step.call == "fmi3DoStep" and step.status == DISCARD
        assert [m for s, _, m in step.logs if s == DISCARD] == [
            "host at t=0.05 s: airspeed_mps=-5.0 must be >= 0"]
    assert [e.status for e in events[k + 6:k + 10]] == [OK, OK, OK, OK]  # set, setstate, get, step
    assert events[k + 10].values != events[k + 8].values          # the step moved on


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_every_start_value_in_the_xml_is_the_fmus_own_default_bit_for_bit(results, models, model,
                                                                        driver):
    m = models[model]
    names = m.inputs + m.fixed + m.tunable
    get = next(e for e in results[driver][model]["start_values"] if e.call == "fmi3GetFloat64")
    assert get.status == OK and len(get.values) == len(names)
    for name, value in zip(names, get.values):
        assert m.starts[name] == repr(value), name


@pytest.mark.parametrize("driver", DRIVERS)
def test_with_logging_off_nothing_is_logged_and_set_debug_logging_switches_categories(results,
                                                                                     driver):
    events = results[driver]["EngineSimple"]["logging"]
    steps = [e for e in events if e.call == "fmi3DoStep"]
    assert [e.status for e in steps] == [ERROR] * 6
    # off; every category on; logStatusError off; on again; every one off; every one on
    assert [len(e.logs) for e in steps] == [0, 1, 0, 1, 0, 1]


def test_an_instantiation_the_fmu_cannot_serve_is_null_with_one_message(results, models):
    events = results["c"]["EngineSimple"]["instantiations"]
    assert [(e.call, e.status) for e in events[:3]] == [("fmi3Instantiate", "null")] * 2 + [
        ("fmi3Instantiate", "ok")]
    assert "fmi3InstantiateCoSimulation: eventModeUsed is true, but this FMU has no event mode" \
        in events[0].logs[0][2]
    assert "not Scheduled Execution" in events[1].logs[0][2]
    _refused(events[3], "fmi3GetInt32: CallError: brake_power_W (valueReference 3) is a "
                        "Float64, not an Int32")
    _refused(events[4], f"fmi3SetInt32: CallError: valueReference {BAD_VR} is not a variable")
    _clean(events[7])       # no value reference: nothing to do


# ------------------------------------------------------------------ calls answered in C
def case_answered_in_c(m: Model) -> list[str]:
    out = _vals(m, m.outputs[:1])
    return ["instantiate", f"outder {out}", "stepmode", f"clock {out}", "configure", "evaluate",
            "enter 0", f"outder {out}", "exit", f"outder {out}", "stepmode", "terminate",
            f"outder {out}", "free"]


@pytest.mark.parametrize("model", MODELS)
def test_the_calls_answered_in_c_are_refused_naming_the_state_or_what_is_missing(host, models,
                                                                                model, tmp_path):
    events = run_case(host, models[model], "in_c", case_answered_in_c(models[model]), tmp_path)
    _refused(events[1], "fmi3GetOutputDerivatives is not allowed in state instantiated")
    _refused(events[2], "fmi3EnterStepMode is not allowed in state instantiated",
             "the event mode is not used in Co-Simulation: hasEventMode is false")
    _refused(events[3], "fmi3GetClock is not allowed", "this FMU has no clocks")
    _refused(events[4], "fmi3EnterConfigurationMode", "this FMU has no structural parameters")
    _refused(events[5], "fmi3EvaluateDiscreteStates", "hasEventMode is false")
    _refused(events[7], "fmi3GetOutputDerivatives is not allowed in state initializationMode")
    for k in (9, 12):     # allowed in stepMode and terminated, and not provided
        _refused(events[k], "fmi3GetOutputDerivatives: not provided (maxOutputDerivativeOrder "
                            "is 0)")
    _refused(events[10], "fmi3EnterStepMode is not allowed in state stepMode")


@pytest.mark.parametrize("model", MODELS)
def test_calls_on_a_freed_instance_are_refused_not_a_crash(host, models, model, tmp_path):
    m = models[model]
    events = run_case(host, m, "freed", [
        "instantiate", "enter", "exit", "terminate", "free keep", "terminate",
        f"get {m.vr[m.outputs[0]]}", "step 0 0.05", "free keep", "instantiate", "enter", "exit",
        "free"], tmp_path)
    assert [(e.call, e.status) for e in events[4:]] == [
        ("fmi3FreeInstance", "done"), ("fmi3Terminate", ERROR), ("fmi3GetFloat64", ERROR),
        ("fmi3DoStep", ERROR), ("fmi3FreeInstance", "done"), ("fmi3Instantiate", "ok"),
        ("fmi3EnterInitializationMode", OK), ("fmi3ExitInitializationMode", OK),
        ("fmi3FreeInstance", "done")]
    assert all(not e.logs for e in events[5:8])   # no logger to tell


# ------------------------------------------------------------------ Model Exchange
def case_model_exchange(m: Model, nx: int, nz: int) -> list[str]:
    return ["instantiate_me", "settime 1", "nx", "nz", f"getdx {nx}", "enter 0", f"getdx {nx}",
            "exit", "settime 0.1", "step 0 0.05", "update", "ctmode", "settime 0.1",
            f"indicators {nz}", "update", "eventmode", "evaluate", "update", "ctmode",
            "completed", f"nominals {nx}", "terminate", "free"]


@pytest.mark.parametrize("model", MODELS)
def test_model_exchange_calls_in_and_out_of_order(host, models, model, tmp_path):
    from cruisefmu_components.slaves.base import ModelSlave  # noqa: F401 (the slaves' package)
    slave = {"EngineSimple": 1, "EngineComplex": 1, "Airframe": 15, "Autopilot": 3}[model]
    nz = {"EngineSimple": 4, "EngineComplex": 4, "Airframe": 13, "Autopilot": 6}[model]
    events = run_case(host, models[model], "me", case_model_exchange(models[model], slave, nz),
                      tmp_path)
    _refused(events[1], "fmi3SetTime is not allowed in state instantiated (allowed in "
                        "continuousTimeMode")
    assert events[2].values == [slave] and events[3].values == [nz]
    _refused(events[4], "fmi3GetContinuousStateDerivatives is not allowed in state instantiated")
    assert events[6].status == OK and len(events[6].values) == slave  # in initializationMode
    _refused(events[8], "fmi3SetTime is not allowed in state eventMode")
    _refused(events[9], "fmi3DoStep is not allowed in state eventMode (a Co-Simulation "
                        "function; this instance was instantiated for Model Exchange; "
                        "fmi3InstantiateCoSimulation or fmi3InstantiateModelExchange chooses")
    assert events[10].values == [0, 0, 0, 0, 0, 0.0]
    assert [e.status for e in events[11:14]] == [OK, OK, OK]
    _refused(events[14], "fmi3UpdateDiscreteStates is not allowed in state continuousTimeMode")
    assert [e.status for e in events[15:21]] == [OK] * 6
    assert events[19].values == [0, 0]
