"""FMI 2.0 conformance of the four FMUs, driven as careless hosts and users drive them.

One script of FMI calls per FMU (the cases below) runs twice: in a plain C host,
tests/c_host/conformance_host.c, started as a separate process with an empty environment
(``env -i PATH=/usr/bin:/bin``) from an empty working directory, and through fmpy in this
process (where fmpy raises FMICallException, the status is recorded). Both must give the
same statuses and the same one-line messages. What each case checks (docs/fmus.md):

* calls in the wrong state: fmi2Error with one message naming the call and the state, and
  nothing changes; the getters, fmi2Reset and fmi2FreeInstance keep working where FMI 2.0
  allows them (fmi2GetReal after fmi2Terminate);
* NaN and infinite inputs and parameters, and parameters outside their range (the
  ``min``/``max`` of modelDescription.xml): fmi2SetReal returns fmi2Error naming the
  variable, the value (and the range), and writes nothing, also for the valid values of
  the same call; so do a bad value reference or an output among valid ones;
* illegal steps (h <= 0, NaN, infinite; a communication point that is not the FMU's time;
  past the stop time): fmi2Error with the values, the FMU stays where it was;
* fixed parameters after initialization: fmi2Error naming the variable; tunable ones act
  from the next output and step;
* a failed initialization is fmi2Error from fmi2ExitInitializationMode, then every step is
  refused (state error) until fmi2Reset;
* fmi2GetReal never returns fmi2OK with outputs the model cannot compute, and a discarded
  step leaves the FMU in stepFailed (no further step, fmi2SetFMUstate brings it back);
* every ``start`` of modelDescription.xml is the shortest text of the FMU's own default
  (``repr``), bit for bit;
* fmi2SetRealInputDerivatives (``case_input_derivatives``): taken in the states FMI 2.0
  allows it by the FMUs that declare canInterpolateInputs, integrated in the next step only,
  every bad reference, order or value refused naming it; the Autopilot refuses the call.
"""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest
from fmpy.fmi2 import FMU2Slave, fmi2DoStepStatus, fmi2LastSuccessfulTime, fmi2Terminated

from helpers.conformance import (CALLBACKS as _CALLBACKS, DISCARD, ERROR, OK, Model,
                                 assert_same_events,
                                 clean as _clean, compile_host,
                                 load_model as _model, play, script,
                                 refused as _refused, run_case as _run_case, run_scripts)

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")

MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
DRIVERS = ("c", "fmpy")
H = 0.05  # communication step of the cases
BAD_VR = 9999


# ------------------------------------------------------------------------- the FMUs
@pytest.fixture(scope="module")
def models(fmu_dir, tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("conformance fmus")  # a space: the URI needs %20
    return {m: _model(m, fmu_dir / f"{m}.fmu", root / f"{m} unzipped") for m in MODELS}


# ------------------------------------------------------------------------- the cases
def _vals(m: Model, names) -> str:
    return " ".join(str(m.vr[n]) for n in names)


def _set(m: Model, values: dict) -> str:
    return "set " + " ".join(f"{m.vr[n]}={v!r}" for n, v in values.items())


def _initialized(m: Model, extra=()) -> list[str]:
    return ["instantiate", "setup 0", "enter", *extra, "exit"]


def _all_settable(m: Model) -> list[str]:
    return m.inputs + m.fixed + m.tunable


def case_wrong_state(m: Model) -> list[str]:
    out, inp = _vals(m, m.outputs), m.inputs[0]
    start = float(m.starts[inp])
    return [
        "instantiate",
        "step 0 0.05", "exit", "terminate", f"get {out}",                 # instantiated
        "setup 0", "enter",
        "enter", "setup 0", "step 0 0.05", "terminate",                    # initializationMode
        f"get {out}",                                                       # allowed
        "exit",
        "exit", "enter", "setup 0",                                         # stepComplete
        f"get {out}", "step 0 0.05", f"get {out}",                        # allowed
        "terminate",
        "terminate", "step 0.05 0.05", _set(m, {inp: start}), "exit", "enter",  # terminated
        f"get {out}",                                                       # allowed after it
        "getstate 0", "freestate 0",                                        # allowed
        "reset",
        "step 0 0.05", f"get {out}",                                        # instantiated again
        "setup 0", "enter", "exit", "step 0 0.05", f"get {out}", "terminate",
        "free",
    ]


WRONG_STATE_REFUSALS = [  # (call, state) of the refused calls of case_wrong_state, in order
    ("fmi2DoStep", "instantiated"), ("fmi2ExitInitializationMode", "instantiated"),
    ("fmi2Terminate", "instantiated"), ("fmi2GetReal", "instantiated"),
    ("fmi2EnterInitializationMode", "initializationMode"),
    ("fmi2SetupExperiment", "initializationMode"), ("fmi2DoStep", "initializationMode"),
    ("fmi2Terminate", "initializationMode"),
    ("fmi2ExitInitializationMode", "stepComplete"), ("fmi2EnterInitializationMode", "stepComplete"),
    ("fmi2SetupExperiment", "stepComplete"),
    ("fmi2Terminate", "terminated"), ("fmi2DoStep", "terminated"), ("fmi2SetReal", "terminated"),
    ("fmi2ExitInitializationMode", "terminated"), ("fmi2EnterInitializationMode", "terminated"),
    ("fmi2DoStep", "instantiated"), ("fmi2GetReal", "instantiated"),
]


def case_non_finite_inputs(m: Model) -> list[str]:
    everything = _vals(m, m.inputs + m.outputs)
    lines = _initialized(m) + ["step 0 0.05", f"get {everything}"]
    for name in m.inputs:
        for bad in (math.nan, math.inf, -math.inf):
            lines += [_set(m, {name: bad}), f"get {everything}"]
    return lines + ["step 0.05 0.05", "terminate", "free"]


def case_non_finite_parameters(m: Model) -> list[str]:
    params = m.fixed + m.tunable
    lines = ["instantiate", "setup 0", "enter", f"get {_vals(m, params)}"]
    for name in params:
        for bad in (math.nan, math.inf, -math.inf):
            lines.append(_set(m, {name: bad}))
    return lines + [f"get {_vals(m, params)}", "exit", "step 0 0.05", "terminate", "free"]


def _outside(m: Model) -> list[tuple[str, float]]:
    """(parameter, a value just outside its range) for every declared bound."""
    cases = []
    for name, (low, high) in m.ranges.items():
        if low is not None:
            cases.append((name, math.nextafter(float(low), -math.inf)))
        if high is not None:
            cases.append((name, math.nextafter(float(high), math.inf)))
    return cases


def case_out_of_range(m: Model) -> list[str]:
    params = m.fixed + m.tunable
    lines = ["instantiate", "setup 0", "enter"]
    for name, value in _outside(m):
        lines.append(_set(m, {name: value}))
    lines.append(f"get {_vals(m, params)}")
    for name, (low, high) in m.ranges.items():  # the bounds themselves are in the range
        for bound in (low, high):
            if bound is not None:
                lines += [_set(m, {name: float(bound)}), _set(m, {name: float(m.starts[name])})]
    return lines + ["exit", "terminate", "free"]


def case_mixed_references(m: Model) -> list[str]:
    first, second = m.inputs[0], m.inputs[-1]
    new = {first: float(m.starts[first]) + 1.0, second: float(m.starts[second]) + 0.5}
    watched = _vals(m, [first, second])
    return _initialized(m) + [
        f"get {watched}",
        f"set {m.vr[first]}={new[first]!r} {BAD_VR}=1.0",                      # no such reference
        f"set {m.vr[first]}={new[first]!r} {m.vr[m.outputs[0]]}=1.0",          # an output
        f"set {m.vr[first]}={new[first]!r} {m.vr[second]}=nan",                # one NaN
        f"set {m.vr[first]}={new[first]!r} {m.vr[m.fixed[0]]}={float(m.starts[m.fixed[0]])!r}"
        if m.fixed else f"set {m.vr[first]}={new[first]!r} {BAD_VR}=2.0",
        f"get {watched}",
        f"set {m.vr[first]}={new[first]!r} {m.vr[second]}={new[second]!r}",   # all valid
        f"get {watched}", "terminate", "free"]


ILLEGAL_STEPS = [(0.0, 0.0), (0.0, -0.0), (0.0, -0.05), (0.0, math.nan), (0.0, math.inf),
                 (0.0, -math.inf), (0.05, 0.05), (-0.05, 0.05), (math.nan, 0.05),
                 (math.inf, 0.05), (1e-6, 0.05)]


def case_illegal_steps(m: Model) -> list[str]:
    everything = _vals(m, m.inputs + m.outputs)
    lines = _initialized(m) + ["step 0 0.05", f"get {everything}", "realstatus"]
    for t, h in ILLEGAL_STEPS:
        lines += [f"step {0.05 + t!r} {h!r}", f"get {everything}", "realstatus"]
    lines += ["step 0.05 0.05", "realstatus", "terminate", "free",
              "instantiate", "setup 0 0.1", "enter", "exit", "step 0 0.05", "step 0.05 0.1",
              "step 0.05 0.05", "terminate", "free"]
    return lines


def case_fixed_after_initialization(m: Model) -> list[str]:
    lines = _initialized(m)
    for name in m.fixed:
        lines.append(_set(m, {name: float(m.starts[name])}))
    lines += ["step 0 0.05", f"get {_vals(m, m.fixed)}"]
    return lines + ["terminate", "free"]


def case_tunable_between_steps(m: Model) -> list[str]:
    """Autopilot only: elevator_trim_rad moves the elevator command at once and in the
    step; a value outside its range or a pair out of order is refused."""
    if m.name != "Autopilot":
        return []
    trim, cmd = m.vr["elevator_trim_rad"], m.vr["elevator_cmd_rad"]
    return _initialized(m) + [
        "step 0 0.05", f"get {cmd}", f"set {trim}=0.01", f"get {cmd}", "step 0.05 0.05",
        f"get {cmd}", f"set {trim}=2.0", f"get {trim}",
        _set(m, {"elevator_cmd_min_rad": 0.3, "elevator_cmd_max_rad": 0.2}),
        _set(m, {"elevator_cmd_max_rad": -0.5}),
        _set(m, {"elevator_cmd_min_rad": -0.3, "elevator_cmd_max_rad": 0.3}),
        _set(m, {"gamma_den_2": 0.0, "gamma_den_1": 0.0, "gamma_den_0": 0.0}),
        f"get {_vals(m, ['elevator_cmd_min_rad', 'elevator_cmd_max_rad', 'gamma_den_2'])}",
        "step 0.1 0.05", "terminate", "free"]


FAILING_INITIALIZATION = {  # values within their ranges that do not fit together
    "EngineComplex": ({"fit_advance_ratio_min": 0.9, "fit_advance_ratio_max": 0.8},
                      "fit_advance_ratio_min=0.9 must be below fit_advance_ratio_max=0.8"),
    "Airframe": ({"ground_altitude_m": 3000.0},
                 "altitude_start_m=2438.0 is below ground_altitude_m=3000.0"),
    "Autopilot": ({"gamma_den_2": 0.0, "gamma_den_1": 0.0, "gamma_den_0": 0.0},
                  "compensator denominator is all zeros"),
}


def case_failed_initialization(m: Model) -> list[str]:
    if m.name not in FAILING_INITIALIZATION:
        return []
    values, _ = FAILING_INITIALIZATION[m.name]
    params = _vals(m, list(values))
    return ["instantiate", "setup 0", "enter", _set(m, values), "exit", "step 0 0.05",
            f"get {params}", "terminate", "reset", "setup 0", "enter", "exit", "step 0 0.05",
            "terminate", "free"]


def case_stale_outputs(m: Model) -> list[str]:
    """Engines: a finite airspeed the model refuses: no outputs, then a discarded step."""
    if not m.name.startswith("Engine"):
        return []
    out, speed = _vals(m, m.outputs), m.vr["airspeed_mps"]
    return _initialized(m, [_set(m, {"throttle_norm": 0.9})]) + [
        "step 0 0.05", "getstate 0", f"set {speed}=-5.0", f"get {out}", f"get {speed}",
        "step 0.05 0.05", "status", "boolstatus", "step 0.05 0.05", f"set {speed}=54.0",
        "setstate 0", f"get {out}", "step 0.05 0.05", f"get {out}", "freestate 0",
        "terminate", "free"]


INTERPOLATING = ("EngineSimple", "EngineComplex", "Airframe")  # canInterpolateInputs
D1, D2, H_DER = 0.5, 1.0, 0.05  # the derivatives of case_input_derivatives, its step


def case_input_derivatives(m: Model) -> list[str]:
    """fmi2SetRealInputDerivatives in each state the standard allows it, with a bad value
    reference, an output, a parameter, orders 0 and 3, a NaN and one bad reference among
    valid ones; a step with them, a step after it; then after fmi2Terminate."""
    vr = m.vr[m.inputs[0]]
    parameter = (m.fixed + m.tunable)[0]
    return [
        "instantiate", f"der {vr}:1={D1!r}",                                     # instantiated
        "setup 0", "enter", f"der {vr}:1={D1!r} {vr}:2={D2!r}", "exit",     # initializationMode
        f"der {vr}:1={D1!r}",                                                     # stepComplete
        f"der {BAD_VR}:1=1.0", f"der {m.vr[m.outputs[0]]}:1=1.0", f"der {m.vr[parameter]}:1=1.0",
        f"der {vr}:0=1.0", f"der {vr}:3=1.0", f"der {vr}:1=nan", f"der {vr}:1=9.0 {BAD_VR}:1=1.0",
        f"get {vr}", f"step 0 {H_DER!r}", f"get {vr}", f"step {H_DER!r} {H_DER!r}", f"get {vr}",
        "terminate", f"der {vr}:1={D1!r}", "free"]


def case_start_values(m: Model) -> list[str]:
    return ["instantiate", "setup 0", "enter", f"get {_vals(m, _all_settable(m))}", "exit",
            "terminate", "free"]


CASES = {name[5:]: fn for name, fn in globals().items() if name.startswith("case_")}
FMI2_ONLY = ("input_derivatives",)  # FMI 3.0 has no input derivatives


# ------------------------------------------------------------------------- the drivers
def _script(m) -> str:
    return script(CASES, m)


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_host(tmp_path_factory.mktemp("conformance_host") / "conformance_host")



def _run_fmpy(m: Model) -> dict:
    """The same script through fmpy's FMU2Slave, in this process."""
    s = FMU2Slave(guid=m.guid, unzipDirectory=str(m.folder), modelIdentifier=m.name,
                  instanceName="host")
    states = {}

    def pairs(args):
        return [int(a.split("=")[0]) for a in args], [float(a.split("=")[1]) for a in args]

    calls = {
        "setup": lambda a: ("fmi2SetupExperiment", lambda: s.setupExperiment(
            startTime=float(a[0]), stopTime=float(a[1]) if len(a) > 1 else None)),
        "enter": lambda a: ("fmi2EnterInitializationMode", s.enterInitializationMode),
        "exit": lambda a: ("fmi2ExitInitializationMode", s.exitInitializationMode),
        "terminate": lambda a: ("fmi2Terminate", s.terminate),
        "reset": lambda a: ("fmi2Reset", s.reset),
        "step": lambda a: ("fmi2DoStep", lambda: s.doStep(float(a[0]), float(a[1]))),
        "set": lambda a: ("fmi2SetReal", lambda: s.setReal(*pairs(a))),
        "get": lambda a: ("fmi2GetReal", lambda: list(s.getReal([int(x) for x in a]))),
        "der": lambda a: ("fmi2SetRealInputDerivatives", lambda: s.setRealInputDerivatives(
            [int(x.split(":")[0]) for x in a], [int(x.split(":")[1].split("=")[0]) for x in a],
            [float(x.split("=")[1]) for x in a])),
        "getstate": lambda a: ("fmi2GetFMUstate",
                               lambda: states.__setitem__(a[0], s.getFMUstate())),
        "setstate": lambda a: ("fmi2SetFMUstate", lambda: s.setFMUstate(states[a[0]])),
        "freestate": lambda a: ("fmi2FreeFMUstate", lambda: s.freeFMUstate(states.pop(a[0]))),
        "status": lambda a: ("fmi2GetStatus", lambda: [s.getStatus(fmi2DoStepStatus)]),
        "realstatus": lambda a: ("fmi2GetRealStatus",
                                 lambda: [s.getRealStatus(fmi2LastSuccessfulTime)]),
        "boolstatus": lambda a: ("fmi2GetBooleanStatus",
                                 lambda: [int(s.getBooleanStatus(fmi2Terminated))]),
    }
    cases = play(_script(m), calls, lambda cmd: s.instantiate(callbacks=_CALLBACKS, loggingOn=True),
                 lambda: s.fmi2FreeInstance(s.component))
    s.freeLibrary()
    return cases


@pytest.fixture(scope="module")
def results(host, models, tmp_path_factory) -> dict:
    """driver -> model -> case -> [Event]."""
    return {"c": run_scripts(host, models, _script, tmp_path_factory),
            "fmpy": {name: _run_fmpy(m) for name, m in models.items()}}


# ------------------------------------------------------------------------- the tests
@pytest.mark.parametrize("model", MODELS)
def test_both_hosts_get_the_same_statuses_values_and_messages(results, model):
    assert_same_events(results["c"][model], results["fmpy"][model])


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_a_call_in_the_wrong_state_is_an_error_naming_the_call_and_the_state(results, model,
                                                                             driver):
    events = results[driver][model]["wrong_state"]
    refused = [e for e in events if e.status == ERROR]
    assert len(refused) == len(WRONG_STATE_REFUSALS)
    for event, (call, state) in zip(refused, WRONG_STATE_REFUSALS):
        assert event.call == call
        _refused(event, f"host: {call}: ", f"{call} is not allowed in state {state}")
    for event in events:
        if event.status != ERROR:
            _clean(event)
    gets = [e for e in events if e.call == "fmi2GetReal" and e.status == OK]
    # initialization mode, after it, after a step, after fmi2Terminate (the same values),
    # and after a reset and a new initialization and step (the same as the first run)
    assert len(gets) == 5
    assert gets[3].values == gets[2].values and gets[4].values == gets[2].values


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_a_non_finite_input_is_refused_naming_it_and_nothing_changes(results, models, model, driver):
    m, events = models[model], results[driver][model]["non_finite_inputs"]
    gets = [e for e in events if e.call == "fmi2GetReal"]
    sets = [e for e in events if e.call == "fmi2SetReal"]
    assert len(sets) == 3 * len(m.inputs)
    for k, name in enumerate(m.inputs):
        for j, bad in enumerate((math.nan, math.inf, -math.inf)):
            _refused(sets[3 * k + j], f"fmi2SetReal: InputError: {name}={bad!r} is not a finite number")
    assert all(g.status == OK and g.values == gets[0].values for g in gets)
    assert [e.status for e in events if e.call == "fmi2DoStep"] == [OK, OK]


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_a_non_finite_parameter_is_refused_naming_it_and_nothing_changes(results, models, model,
                                                                         driver):
    m, events = models[model], results[driver][model]["non_finite_parameters"]
    params = m.fixed + m.tunable
    sets = [e for e in events if e.call == "fmi2SetReal"]
    assert len(sets) == 3 * len(params)
    for k, name in enumerate(params):
        for j, bad in enumerate((math.nan, math.inf, -math.inf)):
            _refused(sets[3 * k + j], f"{name}={bad!r} is not a finite number")
    first, last = [e for e in events if e.call == "fmi2GetReal"]
    assert first.values == last.values == [float(m.starts[n]) for n in params]
    assert [e.status for e in events if e.call in ("fmi2ExitInitializationMode", "fmi2DoStep")] \
        == [OK, OK]


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_a_parameter_outside_its_declared_range_is_refused_with_the_range(results, models, model,
                                                                          driver):
    m, events = models[model], results[driver][model]["out_of_range"]
    outside = _outside(m)
    assert len(outside) >= len(m.fixed + m.tunable) // 2    # most parameters are bounded
    sets = [e for e in events if e.call == "fmi2SetReal"]
    for event, (name, value) in zip(sets, outside):
        low, high = m.ranges[name]
        unit = m.units[name]
        if low is not None and high is not None:
            shown = f"[{low}, {high}]"
        else:
            shown = f">= {low}" if low is not None else f"<= {high}"
        if unit not in (None, "1"):
            shown += f" {unit}"
        _refused(event, f"{name}={value!r} is outside its range {shown}")
    get = next(e for e in events if e.call == "fmi2GetReal")
    assert get.values == [float(m.starts[n]) for n in m.fixed + m.tunable]   # nothing written
    for event in sets[len(outside):]:   # the bounds themselves, and back to the start value
        _clean(event)
    assert [e.status for e in events if e.call == "fmi2ExitInitializationMode"] == [OK]


@pytest.mark.parametrize("model", MODELS)
def test_every_parameter_has_a_range_or_is_a_gain_that_needs_only_be_finite(models, model):
    m = models[model]
    unbounded = [n for n, (low, high) in m.ranges.items() if low is None and high is None]
    if model == "Autopilot":  # the gains and compensator coefficients: any finite value
        assert all(n.startswith(("k_", "gamma_", "speed_")) for n in unbounded), unbounded
    else:
        assert unbounded == []
    for name, (low, high) in m.ranges.items():
        if low is not None and high is not None:
            assert float(low) < float(high), name
        start = float(m.starts[name])
        assert (low is None or float(low) <= start) and (high is None or start <= float(high)), name


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_one_bad_value_reference_or_value_in_a_call_writes_nothing(results, models, model, driver):
    check_mixed_references(models[model], results[driver][model]["mixed_references"],
                           "fmi2SetReal", "fmi2GetReal", "is a fixed parameter")


def check_mixed_references(m: Model, events: list, set_call: str, get_call: str,
                           fixed: str) -> None:
    """case_mixed_references: each call with one bad reference or value wrote nothing (the
    refusal of the fixed parameter's says ``fixed``), the valid call wrote its values."""
    first, second = m.inputs[0], m.inputs[-1]
    sets = [e for e in events if e.call == set_call]
    gets = [e for e in events if e.call == get_call]
    _refused(sets[0], f"valueReference {BAD_VR} is not a variable of {m.name}")
    _refused(sets[1], f"{m.outputs[0]} (valueReference {m.vr[m.outputs[0]]}) is an output")
    _refused(sets[2], f"{second}=nan is not a finite number")
    _refused(sets[3], f"{m.fixed[0]} {fixed}" if m.fixed else
             f"valueReference {BAD_VR} is not a variable")
    start = [float(m.starts[first]), float(m.starts[second])]
    assert gets[0].values == gets[1].values == start         # the valid values were not written
    _clean(sets[4])
    assert gets[2].values == [start[0] + 1.0, start[1] + 0.5]


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_an_illegal_step_is_an_error_with_its_values_and_the_fmu_stays_put(results, model, driver):
    events = results[driver][model]["illegal_steps"]
    steps = [e for e in events if e.call == "fmi2DoStep"]
    assert steps[0].status == OK
    for event, (t, h) in zip(steps[1:], ILLEGAL_STEPS):
        point = 0.05 + t
        if not 0.0 < h < math.inf:
            _refused(event, f"communicationStepSize={h!r} s: expected a finite step > 0")
        else:
            _refused(event, f"currentCommunicationPoint={point!r} s, but the FMU is at t=0.05 s")
    gets = [e for e in events if e.call == "fmi2GetReal"]
    assert all(g.values == gets[0].values for g in gets)      # nothing moved
    lst = [e.values[0] for e in events if e.call == "fmi2GetRealStatus"]
    assert lst == [0.05] * (len(ILLEGAL_STEPS) + 1) + [pytest.approx(0.1)]
    assert steps[len(ILLEGAL_STEPS) + 1].status == OK         # then the right step runs
    # with stopTime 0.1: a step past it is refused, the one to it runs
    last = steps[len(ILLEGAL_STEPS) + 2:]
    assert last[0].status == OK
    _refused(last[1], "the step to t=0.15000000000000002 s passes stopTime=0.1 s")
    assert last[2].status == OK


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_a_fixed_parameter_is_refused_after_initialization_naming_it(results, models, model, driver):
    m, events = models[model], results[driver][model]["fixed_after_initialization"]
    sets = [e for e in events if e.call == "fmi2SetReal"]
    assert len(sets) == len(m.fixed) and (not m.fixed) == (model == "Autopilot")
    for event, name in zip(sets, m.fixed):
        _refused(event, f"{name} is a fixed parameter: it can be set only before "
                        "fmi2ExitInitializationMode (state stepComplete)")
    assert [e.status for e in events if e.call == "fmi2DoStep"] == [OK]


@pytest.mark.parametrize("driver", DRIVERS)
def test_a_tunable_parameter_acts_from_the_next_output_and_step_within_its_range(results, driver):
    events = results[driver]["Autopilot"]["tunable_between_steps"]
    gets = [e for e in events if e.call == "fmi2GetReal"]
    before, now, stepped = (g.values[0] for g in gets[:3])
    assert now == pytest.approx(before + 0.01, abs=1e-12)      # elevator_trim_rad adds directly
    assert stepped == pytest.approx(now, abs=1e-3)
    sets = [e for e in events if e.call == "fmi2SetReal"]
    _clean(sets[0])
    _refused(sets[1], "elevator_trim_rad=2.0 is outside its range [-1.5707963267948966, "
                      "1.5707963267948966] rad")
    assert gets[3].values == [0.01]
    _refused(sets[2], "elevator_cmd_min_rad=0.3 must be below elevator_cmd_max_rad=0.2")
    _refused(sets[3], "elevator_cmd_min_rad=-0.4363323129985824 must be below "
                      "elevator_cmd_max_rad=-0.5")
    _clean(sets[4])                                                 # a pair in one call
    _refused(sets[5], "gamma compensator", "compensator denominator is all zeros")
    assert gets[4].values == [-0.3, 0.3, 1.0]
    assert [e.status for e in events if e.call == "fmi2DoStep"] == [OK, OK, OK]


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", sorted(FAILING_INITIALIZATION))
def test_a_failed_initialization_is_an_error_and_only_a_reset_brings_the_fmu_back(results, model,
                                                                                driver):
    events = results[driver][model]["failed_initialization"]
    values, text = FAILING_INITIALIZATION[model]
    calls = {e.call: e for e in events[:7]}
    _clean(calls["fmi2SetReal"])
    _refused(calls["fmi2ExitInitializationMode"], "fmi2ExitInitializationMode: InitializationError: "
                                                  "initialization failed: ", text)
    _refused(events[5], "fmi2DoStep is not allowed in state error", text)
    assert events[6].values == list(values.values())     # the parameters stay readable
    _refused(events[7], "fmi2Terminate is not allowed in state error")
    assert [e.status for e in events[8:]] == [OK, OK, OK, OK, OK, OK, "done"]


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", ["EngineSimple", "EngineComplex"])
def test_outputs_the_model_cannot_compute_are_an_error_and_the_step_a_discard(results, model,
                                                                             driver):
    events = results[driver][model]["stale_outputs"]
    names = [e.call for e in events]
    k = names.index("fmi2GetFMUstate")
    assert events[k - 1].call == "fmi2DoStep" and events[k - 1].status == OK
    _clean(events[k + 1])                                          # setReal airspeed -5: finite
    _refused(events[k + 2], "fmi2GetReal: InputError: no outputs for the current values: "
                            "airspeed_mps=-5.0 must be >= 0")
    assert events[k + 3].values == [-5.0]                        # the input itself reads back
    step = events[k + 4]
    assert step.status == DISCARD
    assert [m for s, _, m in step.logs if s == DISCARD] == [
        "host at t=0.05 s: airspeed_mps=-5.0 must be >= 0"]
    assert events[k + 5].values == [DISCARD]                     # fmi2GetStatus(fmi2DoStepStatus)
    assert events[k + 6].values == [0]                           # not fmi2Terminated
    _refused(events[k + 7], "fmi2DoStep is not allowed in state stepFailed",
             "fmi2SetFMUstate to an earlier state")
    _refused(events[k + 8], "fmi2SetReal is not allowed in state stepFailed")
    assert [e.status for e in events[k + 9:k + 12]] == [OK, OK, OK]  # restored: stepComplete
    assert events[k + 12].values != events[k + 10].values          # the step moved on


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_every_start_value_in_the_xml_is_the_fmus_own_default_bit_for_bit(results, models, model,
                                                                        driver):
    m = models[model]
    names = _all_settable(m)
    get = next(e for e in results[driver][model]["start_values"] if e.call == "fmi2GetReal")
    assert get.status == OK and len(get.values) == len(names) == len(m.starts)
    for name, value in zip(names, get.values):
        text = m.starts[name]
        assert float(text).hex() == value.hex(), (name, text, value)
        assert text == repr(value), (name, text)     # the shortest text of that double


def test_brake_power_reads_back_exactly_from_the_xml(models):
    """The issue's example: 47.45 hp is 35383.465000000004 W, not the 16 digits 35383.465."""
    assert models["EngineSimple"].starts["brake_power_W"] == "35383.465000000004"


# ------------------------------------------------------------------ calls answered in C

def case_status_in_wrong_state(m: Model) -> list[str]:
    return ["instantiate", "status", "realstatus", "boolstatus", "setup 0", "enter", "status",
            "exit", "status", "terminate", "status", "free"]


@pytest.mark.parametrize("model", MODELS)
def test_status_inquiries_before_a_step_are_refused_naming_the_state(host, models, model, tmp_path):
    m = models[model]
    events = _run_case(host, m, "status", case_status_in_wrong_state(m), tmp_path)
    for k, state in ((1, "instantiated"), (2, "instantiated"), (3, "instantiated"),
                     (6, "initializationMode")):
        _refused(events[k], f"{events[k].call} is not allowed in state {state}")
    assert events[8].status == OK and events[10].status == OK   # after a step, after terminate


@pytest.mark.parametrize("model", MODELS)
def test_calls_on_a_freed_instance_are_refused_not_a_crash(host, models, model, tmp_path):
    """FMI++ 2.1 calls fmi2Terminate and fmi2FreeInstance twice on one instance (its
    terminate() and its destructor). The runtime knows the instances it made and has not
    freed: every call on another pointer is fmi2Error, a second free does nothing, and the
    host lives on, instantiating again."""
    m = models[model]
    output = m.outputs[0]
    events = _run_case(host, m, "freed", [
        "instantiate", "setup 0", "enter", "exit", "terminate", "free keep", "terminate",
        f"get {m.vr[output]}", "step 0 0.05", "free keep", "instantiate", "setup 0", "enter",
        "exit", "free"], tmp_path)
    assert [(e.call, e.status) for e in events[5:]] == [
        ("fmi2FreeInstance", "done"), ("fmi2Terminate", ERROR), ("fmi2GetReal", ERROR),
        ("fmi2DoStep", ERROR), ("fmi2FreeInstance", "done"), ("fmi2Instantiate", "ok"),
        ("fmi2SetupExperiment", OK), ("fmi2EnterInitializationMode", OK),
        ("fmi2ExitInitializationMode", OK), ("fmi2FreeInstance", "done")]


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_input_derivatives_are_taken_in_the_states_the_standard_allows_and_checked(
        results, models, model, driver):
    """The FMUs that declare canInterpolateInputs take derivatives of orders 1 and 2 of a
    continuous input in instantiated, initializationMode and stepComplete; the step
    integrates the input's polynomial, which it then holds at its end; the derivatives
    apply to that step only. Every bad call is fmi2Error with one line naming the variable,
    order or value, and sets nothing; the Autopilot refuses the call."""
    m, events = models[model], results[driver][model]["input_derivatives"]
    inp = m.inputs[0]
    ders = [e for e in events if e.call == "fmi2SetRealInputDerivatives"]
    assert len(ders) == 11
    _refused(ders[-1], "fmi2SetRealInputDerivatives is not allowed in state terminated")
    if model not in INTERPOLATING:
        for event in ders[:-1]:
            _refused(event, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs "
                            "is false)")
        return
    for event in ders[:3]:
        _clean(event)
    parameter = (m.fixed + m.tunable)[0]
    _refused(ders[3], f"valueReference {BAD_VR} is not a variable of {model}")
    _refused(ders[4], f"{m.outputs[0]} (valueReference {m.vr[m.outputs[0]]}) is an output, not "
                      "a continuous input: only ")
    _refused(ders[5], f"{parameter} (valueReference {m.vr[parameter]}) is a parameter, not a "
                      "continuous input")
    _refused(ders[6], f"order 0 for {inp}: expected 1 or 2")
    _refused(ders[7], f"order 3 for {inp}: expected 1 or 2")
    _refused(ders[8], f"derivative 1 of {inp}=nan is not a finite number")
    _refused(ders[9], f"valueReference {BAD_VR} is not a variable of {model}")
    before, after, later = (e.values[0] for e in events if e.call == "fmi2GetReal")
    start = float(m.starts[inp])
    assert before == start
    # u + u' h + u'' h^2 / 2 with the order 1 of stepComplete (the refused 9.0 not taken)
    assert after == pytest.approx(start + D1 * H_DER + 0.5 * D2 * H_DER ** 2, abs=1e-15)
    assert later == after                                      # the next step holds it
    assert [e.status for e in events if e.call == "fmi2DoStep"] == [OK, OK]

