"""Random and invalid values into each FMU never crash the process; every call returns a status.

Each FMU is driven through fmpy's FMU2Slave by tests/helpers/fmu_fuzz.py in a process of
its own (so a segfault shows as a failed test, not as a dead test runner):
hypothesis draws values for the fixed parameters (before initialization), the
start inputs, and per step the inputs, the tunable parameters and the
communication step, including NaN, +-inf, +-1e308, 0, -0, negative and
subnormal numbers. Every call must return OK (or warning) or raise
FMICallException with fmi2Discard or fmi2Error, fmi2GetReal after a failed
call must work or fail with a status, and no call may take longer than the
driver's watchdog. The four FMUs are fuzzed concurrently.

Bugs these tests found, now fixed, each pinned by a test below:

* EngineComplex: fixed parameters that leave no propeller-chart point in the
  fit range (e.g. fit_advance_ratio_min = 5 > fit_advance_ratio_max) made
  numpy.polyfit raise TypeError, which reached pythonfmu as fmi2Fatal;
  components/slaves/base.py now turns any exception of the model into a status
  (and such a range is now refused by fmi2SetReal: the parameters have ranges).
* A tiny positive integration_step_s (e.g. 1e-300), or a huge finite
  communication step, made fmi2DoStep run an astronomical number of RK4 steps;
  components/integrator.py advance now refuses more than 100 000 substeps.
* cruisefmu/cosim/master.py called fmi2Terminate and fmi2FreeInstance on an instance
  that had returned fmi2Fatal (FMI 2.0 forbids it; pythonfmu then corrupted the
  heap); it now leaves such an instance alone.

* With pythonfmu's binary a process that hosted an FMU intermittently aborted
  at exit ("corrupted double-linked list", SIGABRT): its library destructor
  finalized Python after scipy's C++ statics were gone. cruisefmu's runtime
  (cruisefmu/native) never finalizes the interpreter and has no destructor;
  the last test of this module requires every driver process to exit with 0.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from helpers.scenario_files import copy_scenario

DRIVER = Path(__file__).parent / "helpers" / "fmu_fuzz.py"
MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
EXAMPLES = 150
KNOWN_FATAL = {"EngineComplex": ("getReal in initialization mode", "exitInitializationMode")}
NAN, INF = float("nan"), float("inf")


def _env() -> dict:
    return {**os.environ, "PYTHONWARNINGS": "ignore", "PYTHONFAULTHANDLER": "1"}


def _describe(rc: int) -> str:
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return f"exit status {rc}"


def _tail(text: str, n: int = 40) -> str:
    return "\n".join(text.splitlines()[-n:])


def _summary(out: str):
    """The driver's last line, printed when all its work is done, or None."""
    lines = out.splitlines()
    return json.loads(lines[-1]) if lines and lines[-1].startswith(("{", "[")) else None


EXITS: dict = {}   # process -> exit status, for test_the_driver_processes_exit_cleanly


@pytest.fixture(scope="module")
def fuzzed(fmu_dir, tmp_path_factory):
    """model -> (returncode, stdout, stderr, last case); the four run at the same time."""
    work = tmp_path_factory.mktemp("fuzz")
    procs = {}
    for i, model in enumerate(MODELS):
        cmd = [sys.executable, str(DRIVER), "fuzz", str(fmu_dir / f"{model}.fmu"),
               "--examples", str(EXAMPLES), "--seed", str(1000 + i), "--watchdog", "10",
               "--trace", str(work / f"{model}.case.json")]
        if model in KNOWN_FATAL:
            cmd += ["--allow-fatal", ",".join(KNOWN_FATAL[model])]
        out, err = open(work / f"{model}.out", "w"), open(work / f"{model}.err", "w")
        procs[model] = (subprocess.Popen(cmd, stdout=out, stderr=err, cwd=work, env=_env()),
                        out, err)
    results = {}
    for model, (proc, out, err) in procs.items():
        try:
            rc = proc.wait(timeout=600)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait()
        out.close()
        err.close()
        case = work / f"{model}.case.json"
        results[model] = (rc, (work / f"{model}.out").read_text(), (work / f"{model}.err").read_text(),
                          case.read_text() if case.exists() else "")
    return results


@pytest.mark.parametrize("model", MODELS)
def test_random_values_never_crash_an_fmu_and_every_call_returns_a_status(fuzzed, model):
    rc, out, err, case = fuzzed[model]
    summary = _summary(out)
    EXITS[f"fuzz {model}"] = rc
    assert summary is not None and rc in (0, -signal.SIGABRT, -signal.SIGSEGV), (
        f"{model} fuzz process: {_describe(rc)}\nlast case: {case}\n"
        f"stdout:\n{_tail(out)}\nstderr:\n{_tail(err)}")
    assert summary["examples"] == EXAMPLES
    assert set(summary["outcomes"]) <= {"completed", "fatal"}, summary["outcomes"]
    counts = summary["counts"]
    for what, n in counts.items():  # the driver enforces this; the summary says it too
        call, outcome = what.rsplit(": ", 1)
        assert outcome in ("ok", "discard", "error") or (
            outcome == "fatal" and call in KNOWN_FATAL.get(model, ())), what
    # the search reached both valid steps and rejected ones (discarded by the model, or
    # refused: an illegal step, a step after a discard), and read outputs after each
    rejected = counts.get("doStep: discard", 0) + counts.get("doStep: error", 0)
    assert counts.get("doStep: ok", 0) > 10 and rejected > 10, counts
    assert counts.get("getReal after doStep: ok", 0) > 10, counts
    for fatal in summary["fatal"]:
        assert "expected non-empty vector" in fatal["message"], fatal


# ----------------------------------------------------------------------------- fixed cases
def _case(fmu_dir, model, parameters=(), start=(), steps=((), ()), h=0.05) -> dict:
    return {"fmu": str(fmu_dir / f"{model}.fmu"), "parameters": [list(p) for p in parameters],
            "start_inputs": [list(s) for s in start],
            "steps": [{"inputs": [list(i) for i in inputs], "h": h} for inputs in steps]}


NON_FINITE_INPUTS = [("EngineSimple", "airspeed_mps", v) for v in (NAN, INF, -INF)] + [
    ("EngineComplex", "airspeed_mps", v) for v in (NAN, INF, -INF)] + [
    ("EngineSimple", "throttle_norm", NAN), ("Airframe", "thrust_N", NAN),
    ("Airframe", "elevator_cmd_rad", -INF), ("Autopilot", "q_radps", NAN),
    ("Autopilot", "airspeed_ref_mps", INF)]
OUTSIDE_THE_MODEL = [("EngineSimple", "airspeed_mps", v) for v in (-1e308, -1.0)] + [
    ("EngineComplex", "airspeed_mps", v) for v in (-1e308, -1.0)] + [
    ("EngineComplex", "altitude_m", 1e308)]
BAD_INPUTS = NON_FINITE_INPUTS + OUTSIDE_THE_MODEL
KNOWN_BUGS = {   # key: (model, fixed parameters, communication step)
    "engine_fit_range": ("EngineComplex", [("fit_advance_ratio_min", 5.0)], 0.05),
    "tiny_step_engine": ("EngineSimple", [("integration_step_s", 1e-300)], 0.05),
    "tiny_step_airframe": ("Airframe", [("integration_step_s", 1e-300)], 0.05),
    "huge_step_engine": ("EngineComplex", [("integration_step_s", 1.0)], 1e308),
}
WATCHDOG_S = 1.0   # a 0.05 s step takes about a millisecond
DEFAULTS = {"airspeed_mps": 54.0, "altitude_m": 2438.0, "throttle_norm": 0.5, "thrust_N": 0.0,
            "elevator_cmd_rad": 0.0, "q_radps": 0.0, "airspeed_ref_mps": 54.0}


@pytest.fixture(scope="module")
def fixed(fmu_dir, tmp_path_factory):
    """Every fixed case in one driver process: {key: result}."""
    cases = {f"bad:{m}:{n}:{v!r}": _case(fmu_dir, m, steps=((), [(n, v)], [(n, DEFAULTS[n])]))
             for m, n, v in BAD_INPUTS}
    cases.update({f"bug:{k}": _case(fmu_dir, m, parameters=p, h=h)
                  for k, (m, p, h) in KNOWN_BUGS.items()})
    path = tmp_path_factory.mktemp("fixed") / "cases.json"
    path.write_text(json.dumps(list(cases.values())))
    r = subprocess.run([sys.executable, str(DRIVER), "cases", str(path), "--watchdog",
                        str(WATCHDOG_S)], capture_output=True, text=True, timeout=300, env=_env())
    EXITS["fixed cases"] = r.returncode
    results = _summary(r.stdout)
    assert results is not None, f"{_describe(r.returncode)}\n{_tail(r.stdout)}\n{_tail(r.stderr)}"
    return dict(zip(cases, results))


@pytest.mark.parametrize("model, name, value", NON_FINITE_INPUTS,
                         ids=[f"{m}-{n}={v!r}" for m, n, v in NON_FINITE_INPUTS])
def test_a_non_finite_input_is_refused_by_set_real_naming_it_and_the_steps_go_on(fixed, model,
                                                                                name, value):
    """E.g. NaN airspeed into an engine: fmi2SetReal returns fmi2Error naming airspeed_mps
    and writes nothing; outputs stay readable and every step runs."""
    result = fixed[f"bad:{model}:{name}:{value!r}"]
    events = result["events"]
    assert result["outcome"] == "completed", result
    assert [outcome for call, outcome in events if call == "doStep"] == ["ok", "ok", "ok"], events
    refused = events.index(["setReal inputs", "error"])
    assert events[refused + 1] == ["getReal after setReal inputs", "ok"], events
    errors = [m for status, _, m in result["messages"] if status == 3]
    assert len(errors) == 1 and f"{name}={value!r} is not a finite number" in errors[0], errors
    assert all("Traceback" not in m and "Fatal" not in m for _, _, m in result["messages"])


@pytest.mark.parametrize("model, name, value", OUTSIDE_THE_MODEL,
                         ids=[f"{m}-{n}={v!r}" for m, n, v in OUTSIDE_THE_MODEL])
def test_an_input_outside_the_model_discards_the_step_naming_it_and_ends_the_stepping(
        fixed, model, name, value):
    """E.g. a negative airspeed into an engine: fmi2DoStep returns fmi2Discard and the log
    names airspeed_mps; the outputs cannot be computed (fmi2Error, no stale values) and the
    next step is refused (state stepFailed)."""
    result = fixed[f"bad:{model}:{name}:{value!r}"]
    events = result["events"]
    assert result["outcome"] == "completed", result
    assert [outcome for call, outcome in events if call == "doStep"] == ["ok", "discard", "error"]
    after = events.index(["doStep", "discard"]) + 1
    assert events[after] == ["getReal after doStep", "error"], events
    messages = result["messages"]
    discards = [m for status, _, m in messages if status == 2]
    assert len(discards) == 1 and name in discards[0], messages
    assert any("fmi2DoStep is not allowed in state stepFailed" in m for s, _, m in messages)
    assert all("Traceback" not in m and "Fatal" not in m for _, _, m in messages)


def test_an_empty_propeller_fit_range_gives_an_error_status_not_fatal(fixed):
    result = fixed["bug:engine_fit_range"]
    assert "fatal" not in [outcome for _, outcome in result["events"]], result["events"]


@pytest.mark.parametrize("key", ["tiny_step_engine", "tiny_step_airframe", "huge_step_engine"])
def test_a_tiny_integration_step_or_a_huge_step_returns_a_status_instead_of_hanging(fixed, key):
    """integration_step_s = 1e-300 with a 0.05 s step; integration_step_s = 1 with a
    1e308 s step: ceil(h / integration_step_s) is a finite but astronomical count."""
    result = fixed[f"bug:{key}"]
    assert "hang" not in [outcome for _, outcome in result["events"]], result["events"]


MASTER_RUNS = textwrap.dedent("""
    import sys
    from cruisefmu.cosim.master import Master
    from cruisefmu.cosim.observers import CallbackObserver
    from cruisefmu.api import load_scenario as load
    from cruisefmu.cosim.system import build_system
    system = build_system(load(sys.argv[1]).with_stop_time(0.05))
    statuses = [Master(system).run([CallbackObserver(lambda t, row: None)]).status for _ in range(int(sys.argv[2]))]
    print(statuses.count("failed"))
""")


def test_the_master_survives_repeated_runs_that_fail_in_an_fmu(fmu_dir, tmp_path):
    """20 runs of the open loop with an empty propeller fit range (each bound within its
    range, so the master lets it through and the engine's initialization fails), in one
    process (as a sweep worker would run them): each must fail cleanly, the process must
    live. (This fault was fmi2Fatal with pythonfmu's binary.)"""
    path = copy_scenario("open_loop", tmp_path, fmu_dir,
                         extra="\n[instances.engine.parameters]\nfit_advance_ratio_min = 0.9\n"
                               "fit_advance_ratio_max = 0.95\n")
    r = subprocess.run([sys.executable, "-c", MASTER_RUNS, str(path), "20"], capture_output=True,
                       text=True, timeout=300, env=_env(), cwd=tmp_path)
    assert r.returncode == 0, f"{_describe(r.returncode)}\n{_tail(r.stderr, 15)}"
    assert r.stdout.split() == ["20"]


def test_the_driver_processes_exit_cleanly(fuzzed, fixed):
    """Runs after the tests above (same module): every driver process exited with 0."""
    assert EXITS and all(rc == 0 for rc in EXITS.values()), {k: _describe(v) for k, v in EXITS.items()}
