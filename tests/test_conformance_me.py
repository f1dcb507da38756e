"""FMI 2.0 Model Exchange conformance of the four FMUs, as tests/test_conformance.py checks
Co-Simulation: one script of FMI calls per FMU runs in the plain C host
(tests/c_host/conformance_host.c, empty environment, empty working directory) and through
fmpy's FMU2Model in this process; both must give the same statuses, values and one-line
messages (docs/fmus.md). What the cases check:

* every Model Exchange call in every state of FMI 2.0.4's table (section 3.2.3), allowed or
  refused with fmi2Error and one message naming the call and the state; a Co-Simulation call
  on a Model Exchange instance is refused naming the interface;
* arguments: the number of states or event indicators, NULL arrays, non-finite states and
  times, parameters in continuousTimeMode: refused, and nothing changes;
* the FMU state in Model Exchange: get, set, serialize and deserialize bring back the states
  and the state machine; a Model Exchange state is refused by a Co-Simulation instance;
* events: an input across a limit changes the event indicators' signs while the mode is
  held (the derivatives stay smooth), and fmi2NewDiscreteStates switches the mode; the
  airframe below its ground ends the simulation there (terminateSimulation, one message).
"""
from __future__ import annotations

import math
import shutil
import subprocess
from ctypes import POINTER, byref, c_double, c_int, c_size_t, c_void_p, create_string_buffer
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2FMUstate, fmi2Real

from cruisefmu_components.slaves import airframe, autopilot, engine_complex, engine_simple
from helpers.conformance import (CALLBACKS, ERROR, OK, assert_same_events, clean, compile_host,
                                 load_model, parse, play, refused, script)
from helpers.hidden_python import CLEAN_ENV

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")

MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
SLAVES = {"EngineSimple": engine_simple.EngineSimple, "EngineComplex": engine_complex.EngineComplex,
          "Airframe": airframe.Airframe, "Autopilot": autopilot.Autopilot}
DRIVERS = ("c", "fmpy")


@pytest.fixture(scope="module")
def models(fmu_dir, tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("conformance me fmus")  # a space: the URI needs %20
    return {m: load_model(m, fmu_dir / f"{m}.fmu", root / f"{m} unzipped") for m in MODELS}


def start_states(model: str) -> list[float]:
    """x after the initialization with the default parameters (the slave in process)."""
    s = SLAVES[model](instance_name="x", fmu_type="modelExchange")
    s.setup_experiment(0.0, None, None)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    return s.get_continuous_states(len(s.states))


def sizes(m) -> tuple[int, int]:
    md = read_model_description(str(m.folder))
    return md.numberOfContinuousStates, md.numberOfEventIndicators


def _x(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _running() -> list[str]:
    return ["instantiate_me", "setup 0", "enter", "exit", "newdiscrete", "ctmode"]


# ------------------------------------------------------------------------- the cases
def case_me_wrong_state(m) -> list[str]:
    nx, nz = sizes(m)
    x0 = _x(start_states(m.name))
    outputs = " ".join(str(m.vr[n]) for n in m.outputs)
    return [
        "instantiate_me",
        "settime 0", f"setx {x0}", f"getx {nx}", f"getdx {nx}", f"indicators {nz}",     # refused
        f"nominals {nx}",                                                                 # allowed
        "eventmode", "newdiscrete", "ctmode", "completed", "step 0 0.05", "status",       # refused
        "setup 0", "enter",
        f"getx {nx}", f"indicators {nz}",                                                 # allowed
        f"getdx {nx}", f"nominals {nx}", "newdiscrete", "ctmode", "settime 0",            # refused
        "exit",
        "exit", f"setx {x0}", "completed",                                      # refused in eventMode
        f"getdx {nx}", "settime 0", "newdiscrete", "eventmode", "ctmode",
        "newdiscrete", "ctmode", "enter",                        # refused in continuousTimeMode
        f"getx {nx}", f"setx {x0}", f"getdx {nx}", "completed", "settime 0.01", "eventmode",
        "newdiscrete", "terminate",
        f"setx {x0}", "eventmode", "newdiscrete", "settime 0",              # refused: terminated
        f"getx {nx}", f"getdx {nx}", f"get {outputs}",                        # allowed after it
        "reset", f"getx {nx}",                                                 # instantiated again
        "setup 0", "enter", "exit", "newdiscrete", "ctmode", "terminate", "free"]


ME_REFUSALS = [  # (call, state) of the refused calls of case_me_wrong_state, in order
    *[(c, "instantiated") for c in (
        "fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetContinuousStates", "fmi2GetDerivatives",
        "fmi2GetEventIndicators", "fmi2EnterEventMode", "fmi2NewDiscreteStates",
        "fmi2EnterContinuousTimeMode", "fmi2CompletedIntegratorStep", "fmi2DoStep",
        "fmi2GetStatus")],
    *[(c, "initializationMode") for c in (
        "fmi2GetDerivatives", "fmi2GetNominalsOfContinuousStates", "fmi2NewDiscreteStates",
        "fmi2EnterContinuousTimeMode", "fmi2SetTime")],
    *[(c, "eventMode") for c in ("fmi2ExitInitializationMode", "fmi2SetContinuousStates",
                                 "fmi2CompletedIntegratorStep")],
    *[(c, "continuousTimeMode") for c in ("fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
                                          "fmi2EnterInitializationMode")],
    *[(c, "terminated") for c in ("fmi2SetContinuousStates", "fmi2EnterEventMode",
                                  "fmi2NewDiscreteStates", "fmi2SetTime")],
    ("fmi2GetContinuousStates", "instantiated"),
]


def _parameter_and_input(m) -> tuple[str, str]:
    return (m.tunable or m.fixed)[0], m.inputs[0]


def case_me_arguments(m) -> list[str]:
    nx, nz = sizes(m)
    x0 = start_states(m.name)
    parameter, inp = _parameter_and_input(m)
    lines = _running() + [
        f"getx {nx - 1}", f"getx {nx} null", f"indicators {nz + 1}", f"getdx {nx} null",
        f"setx nan {_x(x0[1:])}", f"setx {_x(x0[:-1])}", "settime nan", "settime inf",
        f"getx {nx}",                                                      # nothing changed
        f"set {m.vr[parameter]}={float(m.starts[parameter])!r}",         # a parameter: refused
        f"set {m.vr[inp]}={float(m.starts[inp])!r}",                      # an input: taken
        "eventmode"]
    if m.tunable:   # the autopilot's, in event mode
        lines.append(f"set {m.vr['elevator_trim_rad']}=0.01")
    if m.fixed:
        lines.append(f"set {m.vr[m.fixed[0]]}={float(m.starts[m.fixed[0]])!r}")
    return lines + ["newdiscrete", "ctmode", "step 0 0.05", "terminate", "free"]


def case_me_fmu_state(m) -> list[str]:
    nx, _ = sizes(m)
    x0 = start_states(m.name)
    x1 = [v + 0.25 for v in x0]
    return _running() + [
        f"getx {nx}", "getstate 0", f"setx {_x(x1)}", f"getx {nx}", "serialize 0",
        "setstate 0", f"getx {nx}", f"setx {_x(x1)}", "deserialize 0", "setstate 0", f"getx {nx}",
        "eventmode", "getstate 1", "setstate 0", "newdiscrete",   # back in continuousTimeMode
        "setstate 1", "newdiscrete",                               # in eventMode again
        "freestate 0", "freestate 1", "terminate", "free",
        "instantiate", "deserialize 0", "free"]                    # a Co-Simulation instance


def _events_lines(m) -> list[str]:
    """An input across a limit in continuousTimeMode, then the event; per model."""
    nx, nz = sizes(m)
    if m.name.startswith("Engine"):
        return [f"set {m.vr['throttle_norm']}=1.5"]
    if m.name == "Airframe":
        x = start_states("Airframe")
        x[11] = -2437.0                        # 1 m below a ground at 2438 m: down_m = -altitude
        return [f"set {m.vr['elevator_cmd_rad']}=0.6", f"setx {_x(x)}"]
    return [f"set {m.vr['airspeed_mps']}=40.0"]   # a speed error the throttle cannot follow


def case_me_events(m) -> list[str]:
    nx, nz = sizes(m)
    out = " ".join(str(m.vr[n]) for n in m.outputs)
    extra = [f"set {m.vr['ground_altitude_m']}=2437.5"] if m.name == "Airframe" else []
    return (["instantiate_me", "setup 0", "enter", *extra, "exit", "newdiscrete", "ctmode",
             f"indicators {nz}", f"getdx {nx}", *_events_lines(m),
             f"indicators {nz}", f"getdx {nx}", f"get {out}", "completed", "eventmode",
             "newdiscrete", f"indicators {nz}", f"getdx {nx}", f"get {out}", "ctmode",
             "terminate", "free"])


CASES = {name[5:]: fn for name, fn in globals().items() if name.startswith("case_")}


# ------------------------------------------------------------------------- the drivers
@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_host(tmp_path_factory.mktemp("conformance_host_me") / "conformance_host")


def _run_c(host: Path, models: dict, tmp_path_factory) -> dict:
    out = {}
    for name, m in models.items():
        cwd = tmp_path_factory.mktemp(f"cwd_me_{name}")
        res = subprocess.run([str(host), str(m.folder), name, m.guid], input=script(CASES, m),
                             capture_output=True, text=True, env=CLEAN_ENV, cwd=cwd, timeout=300)
        assert res.returncode == 0, f"{name}: exit {res.returncode}\n{res.stderr}"
        assert list(cwd.iterdir()) == []   # nothing written to the working directory
        out[name] = parse(res.stdout)
    return out


def _raw(s, name: str, restype, *argtypes):
    """A function of the FMU's binary that fmpy's class for this interface does not wrap."""
    f = getattr(s.dll, name)
    f.restype, f.argtypes = restype, argtypes
    return f


def _run_fmpy(m) -> dict:
    """The same script through fmpy's FMU2Model (fmpy's CS and raw calls where the script
    crosses the interfaces), in this process."""
    model = FMU2Model(guid=m.guid, unzipDirectory=str(m.folder), modelIdentifier=m.name,
                      instanceName="host")
    slave = FMU2Slave(guid=m.guid, unzipDirectory=str(m.folder), modelIdentifier=m.name,
                      instanceName="host")
    s = model
    states, blobs = {}, {}
    do_step = _raw(model, "fmi2DoStep", c_int, c_void_p, c_double, c_double, c_int)
    get_status = _raw(model, "fmi2GetStatus", c_int, c_void_p, c_int, POINTER(c_int))

    def raw(call, status):
        if status > 1:
            raise FMICallException(call, status)

    def array(getter, args):
        k = int(args[0])
        values = (fmi2Real * max(k, 1))(*([-12345.0] * max(k, 1)))
        getter(None if args[1:] == ["null"] else values, k)
        return [values[i] for i in range(k)]

    def setx(args):
        values = (fmi2Real * max(len(args), 1))(*[float(a) for a in args])
        s.setContinuousStates(values, len(args))

    def serialize(slot):
        """The C host's two calls: the size, then the bytes of that size."""
        size = c_size_t()

        def write():
            buffer = create_string_buffer(size.value)
            s.fmi2SerializeFMUstate(s.component, states[slot], buffer, size)
            blobs[slot] = buffer.raw
        return [("fmi2SerializedFMUstateSize", lambda: s.fmi2SerializedFMUstateSize(
            s.component, states[slot], byref(size))), ("fmi2SerializeFMUstate", write)]

    def deserialize(slot):
        state = states.setdefault(slot, fmi2FMUstate())
        data = blobs[slot]
        return lambda: s.fmi2DeSerializeFMUstate(s.component, create_string_buffer(data, len(data)),
                                                 len(data), byref(state))

    calls = {
        "setup": lambda a: ("fmi2SetupExperiment", lambda: s.setupExperiment(startTime=float(a[0]))),
        "enter": lambda a: ("fmi2EnterInitializationMode", s.enterInitializationMode),
        "exit": lambda a: ("fmi2ExitInitializationMode", s.exitInitializationMode),
        "terminate": lambda a: ("fmi2Terminate", s.terminate),
        "reset": lambda a: ("fmi2Reset", s.reset),
        "set": lambda a: ("fmi2SetReal", lambda: s.setReal([int(x.split("=")[0]) for x in a],
                                                           [float(x.split("=")[1]) for x in a])),
        "get": lambda a: ("fmi2GetReal", lambda: list(s.getReal([int(x) for x in a]))),
        "getstate": lambda a: ("fmi2GetFMUstate",
                               lambda: states.__setitem__(a[0], s.getFMUstate())),
        "setstate": lambda a: ("fmi2SetFMUstate", lambda: s.setFMUstate(states[a[0]])),
        "freestate": lambda a: ("fmi2FreeFMUstate", lambda: s.freeFMUstate(states.pop(a[0]))),
        "deserialize": lambda a: ("fmi2DeSerializeFMUstate", deserialize(a[0])),
        "settime": lambda a: ("fmi2SetTime", lambda: s.setTime(float(a[0]))),
        "setx": lambda a: ("fmi2SetContinuousStates", lambda: setx(a)),
        "getx": lambda a: ("fmi2GetContinuousStates", lambda: array(s.getContinuousStates, a)),
        "getdx": lambda a: ("fmi2GetDerivatives", lambda: array(s.getDerivatives, a)),
        "nominals": lambda a: ("fmi2GetNominalsOfContinuousStates",
                               lambda: array(s.getNominalsOfContinuousStates, a)),
        "indicators": lambda a: ("fmi2GetEventIndicators", lambda: array(s.getEventIndicators, a)),
        "eventmode": lambda a: ("fmi2EnterEventMode", s.enterEventMode),
        "ctmode": lambda a: ("fmi2EnterContinuousTimeMode", s.enterContinuousTimeMode),
        "newdiscrete": lambda a: ("fmi2NewDiscreteStates",
                                  lambda: [float(v) for v in s.newDiscreteStates()]),
        "completed": lambda a: ("fmi2CompletedIntegratorStep",
                                lambda: [float(v) for v in s.completedIntegratorStep()]),
        "step": lambda a: ("fmi2DoStep", lambda: raw("fmi2DoStep", do_step(
            s.component, float(a[0]), float(a[1]), 1))),
        "status": lambda a: ("fmi2GetStatus", lambda: raw("fmi2GetStatus", get_status(
            s.component, 0, byref(c_int())))),
    }

    def instantiate(cmd):
        nonlocal s
        s = model if cmd == "instantiate_me" else slave
        s.instantiate(callbacks=CALLBACKS, loggingOn=True)

    calls["serialize"] = lambda a: serialize(a[0])
    cases = play(script(CASES, m), calls, instantiate, lambda: s.fmi2FreeInstance(s.component))
    model.freeLibrary()
    return cases


@pytest.fixture(scope="module")
def results(host, models, tmp_path_factory) -> dict:
    """driver -> model -> case -> [Event]: the C host's, then fmpy's."""
    c = _run_c(host, models, tmp_path_factory)
    return {"c": c, "fmpy": {name: _run_fmpy(m) for name, m in models.items()}}


@pytest.mark.parametrize("model", MODELS)
def test_both_hosts_get_the_same_statuses_values_and_messages(results, model):
    c, py = results["c"][model], results["fmpy"][model]
    assert list(c) == list(CASES)
    assert_same_events(c, py)
    for case in c:   # and the same end of the simulation, said once
        assert [log for e in c[case] for log in e.logs if log[1] == "logEvents"] == \
            [log for e in py[case] for log in e.logs if log[1] == "logEvents"]


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_every_model_exchange_call_in_a_state_the_standard_refuses_is_an_error_naming_both(
        results, model, driver):
    events = results[driver][model]["me_wrong_state"]
    refusals = [e for e in events if e.status == ERROR]
    assert [e.call for e in refusals] == [call for call, _ in ME_REFUSALS]
    for event, (call, state) in zip(refusals, ME_REFUSALS):
        text = refused(event, f"host: {call}: StateError: {call} is not allowed in state {state}")
        if call in ("fmi2DoStep", "fmi2GetStatus"):
            assert "a Co-Simulation function; this instance was instantiated for Model " \
                   "Exchange" in text
    for event in events:
        if event.status != ERROR:
            clean(event)
    x0 = start_states(model)
    gets = [e.values for e in events if e.call == "fmi2GetContinuousStates" and e.status == OK]
    assert gets == [x0] * 3          # initialization mode, continuousTimeMode, terminated


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_bad_arguments_are_refused_naming_them_and_nothing_changes(results, models, model, driver):
    m, events = models[model], results[driver][model]["me_arguments"]
    nx, nz = sizes(m)
    name = SLAVES[model](instance_name="x").states[0].name
    k = 6   # after _running()
    refused(events[k], f"fmi2GetContinuousStates: CallError: nx={nx - 1}, but {model} has {nx} "
                       "continuous states")
    refused(events[k + 1], "fmi2GetContinuousStates: x is NULL")
    refused(events[k + 2], f"ni={nz + 1}, but {model} has {nz} event indicators")
    refused(events[k + 3], "fmi2GetDerivatives: derivatives is NULL")
    refused(events[k + 4], f"{name}=nan (fmi2SetContinuousStates) is not a finite number")
    refused(events[k + 5], f"nx={nx - 1}, but {model} has {nx} continuous states")
    refused(events[k + 6], "fmi2SetTime: CallError: time=nan s: expected a finite time")
    refused(events[k + 7], "time=inf s")
    assert events[k + 8].values == start_states(model)
    parameter, _ = _parameter_and_input(m)
    refused(events[k + 9], f"{parameter} is a fixed parameter" if m.fixed else
            f"{parameter} is a parameter: in Model Exchange it can be set only in eventMode")
    clean(events[k + 10])
    assert events[k + 11].call == "fmi2EnterEventMode"
    tail = events[k + 12:]
    if m.tunable:
        clean(tail.pop(0))
    if m.fixed:
        refused(tail.pop(0), f"{m.fixed[0]} is a fixed parameter")
    assert [e.status for e in tail[:2]] == [OK, OK]
    refused(tail[2], "fmi2DoStep is not allowed in state continuousTimeMode (a Co-Simulation "
                     "function; this instance was instantiated for Model Exchange")


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_the_fmu_state_brings_back_the_states_and_the_state_machine_in_model_exchange(
        results, model, driver):
    events = results[driver][model]["me_fmu_state"][6:]
    x0 = start_states(model)
    x1 = [v + 0.25 for v in x0]
    gets = [e.values for e in events if e.call == "fmi2GetContinuousStates"]
    assert gets == [x0, x1, x0, x0]         # restored, and again from the serialized state
    discrete = [e for e in events if e.call == "fmi2NewDiscreteStates"]
    refused(discrete[0], "fmi2NewDiscreteStates is not allowed in state continuousTimeMode")
    assert discrete[1].status == OK         # state 1 was taken in eventMode
    *ok, cs = [e for e in events if e.call == "fmi2DeSerializeFMUstate"]
    assert [e.status for e in ok] == [OK]
    refused(cs, "not an FMU state of", "fmi.interface='modelExchange' (this instance is "
                "coSimulation)")
    for event in events:
        if event.status != ERROR:
            clean(event)


@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("model", MODELS)
def test_an_input_across_a_limit_is_an_event_and_new_discrete_states_switches_the_mode(
        results, models, model, driver):
    m = models[model]
    events = results[driver][model]["me_events"]
    get = {e.call: [] for e in events}
    for e in events:
        get[e.call].append(e)
    z_before, z_crossed, _ = (e.values for e in get["fmi2GetEventIndicators"])
    _, dx_held, dx_after = (e.values for e in get["fmi2GetDerivatives"])
    held, after = ({n: v for n, v in zip(m.outputs, e.values)} for e in get["fmi2GetReal"])
    names = SLAVES[model].indicators
    flipped = {names[i][0] for i, (a, b) in enumerate(zip(z_before, z_crossed)) if a * b < 0}
    info = get["fmi2NewDiscreteStates"][-1].values   # needed, terminate, nominals, values, ...
    if model.startswith("Engine"):
        assert flipped == {"throttle_position_max", "throttle_rate_max"}
        assert dx_held[0] == pytest.approx((1.5 - 0.5) / 0.1)   # the modes held: smooth
        assert dx_after == [2.0]                                 # then at the rate limit
        assert info[:2] == [0.0, 0.0]
    elif model == "Airframe":
        assert flipped == {"elevator_position_max", "elevator_rate_max", "ground_contact"}
        assert dx_held[12] == pytest.approx((0.6 - start_states(model)[12]) / 0.05)
        assert dx_after[12] == pytest.approx(math.radians(60.0))  # the elevator at its rate limit
        assert info[:2] == [0.0, 1.0]                              # terminateSimulation
        (message,) = [msg for _, cat, msg in get["fmi2NewDiscreteStates"][-1].logs
                      if cat == "logEvents"]
        assert message.startswith("ground contact at t=0 s (ground_altitude_m=2437.5 m")
        refused(get["fmi2EnterContinuousTimeMode"][-1], "the model ended the simulation "
                "(ground contact at t=0 s", "fmi2Terminate")
    else:
        assert flipped == {"throttle_cmd_max"}
        assert held["throttle_cmd_norm"] > 1.0                     # the limit mode held
        assert after["throttle_cmd_norm"] == 1.0                   # then the limit
        assert info[:2] == [0.0, 0.0]
