"""FMU driver run as a separate process by tests/test_robust_fmus.py and
tests/test_many_instances.py (not a test module).

A crash of an FMU (segfault, abort, a dead interpreter) kills this process,
not the test runner, which then reports the exit status and the last case.

    python tests/helpers/fmu_fuzz.py fuzz  FMU --examples N --seed S --trace FILE
    python tests/helpers/fmu_fuzz.py cases CASES.json
    python tests/helpers/fmu_fuzz.py cycle FMU --count N

A *case* runs on a fresh instance: fmi2SetupExperiment, fmi2SetReal of some
parameters (before initialization, as FMI allows for fixed ones), enter
initialization mode, start inputs, fmi2GetReal of every output (a master
reads outputs in initialization mode, e.g. for the trim), exit, then each
step: fmi2SetReal of inputs (and tunable parameters), fmi2DoStep, fmi2GetReal.
After a failed call fmi2GetReal of every output is tried once more. A case
is a JSON object {"parameters": [[name, value], ...], "start_inputs": [...],
"steps": [{"inputs": [...], "h": step}, ...]}.

Statuses: fmpy returns from a call with status OK or warning and raises
FMICallException for discard (2), error (3) and fatal (4). After fmi2Fatal
FMI 2.0 allows no further call on the instance, not even fmi2FreeInstance
(after which pythonfmu 0.7 corrupts the heap and the process later
segfaults), so the case ends there and the instance is left allocated. A
call that takes longer than the watchdog (SIGALRM; the model code is Python,
so the alarm interrupts it) is recorded as a hang and the instance is left
the same way (pythonfmu reports the interrupted call as fatal).

``fuzz``: hypothesis draws cases: values include NaN, +-inf, +-1e308, 0,
-0, negative and subnormal numbers and arbitrary floats, mixed with values
near the defaults so that the model gets past its first check. A call must
return OK/warning or raise FMICallException with discard or error; fatal is
accepted only from the initialization calls in ``--allow-fatal`` (a known
bug, see the test module) and is counted; anything else (another status,
another exception, a hang) is a failed example, which hypothesis shrinks
and reports (exit status 1). Prints one summary JSON line.

``cases``: runs the given cases (each with its "fmu") and prints, per case,
the calls with their status and the FMU's log messages.

``cycle``: instantiate, setupExperiment, initialization, doStep, getReal,
terminate, freeInstance, N times in this process; prints the RSS (VmRSS,
kB) and the length of sys.path after every tenth cycle.

The summary line is printed (and flushed) when the work is done, so a parent
can tell a crash during the work (no summary) from one at interpreter exit.
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import signal
import sys
from collections import Counter
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException, calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
FATAL = 4
UNZIPPED: list[str] = []   # removed when the driver is done

LOG: list[tuple[str, int, str, str]] = []


def _log(env, instance, status, category, message):
    LOG.append(((instance or b"").decode("utf-8", "replace"), int(status),
                (category or b"").decode("utf-8", "replace"),
                (message or b"").decode("utf-8", "replace")))


_LOGGER = fmi2CallbackLoggerTYPE(_log)
CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = _LOGGER
CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)


def rss_kb() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


class Model:
    """An FMU unzipped once; ``new()`` makes an instantiated FMU2Slave."""

    def __init__(self, fmu: Path):
        self.md = read_model_description(str(fmu))
        self.dir = extract(str(fmu))
        UNZIPPED.append(self.dir)
        self.ident = self.md.coSimulation.modelIdentifier
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.vr = {n: v.valueReference for n, v in self.vars.items()}
        self.inputs = [n for n, v in self.vars.items() if v.causality == "input"]
        self.outputs = [n for n, v in self.vars.items() if v.causality == "output"]
        self.fixed = [n for n, v in self.vars.items()
                      if v.causality == "parameter" and v.variability == "fixed"]
        self.tunable = [n for n, v in self.vars.items()
                        if v.causality == "parameter" and v.variability == "tunable"]
        self.start = {n: float(v.start) for n, v in self.vars.items() if v.start is not None}
        self.count = 0
        self.abandoned = []   # instances after fmi2Fatal or a hang: never called again

    def new(self) -> tuple[FMU2Slave, str]:
        self.count += 1
        name = f"{self.ident}_{self.count}"
        slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                          modelIdentifier=self.ident, instanceName=name)
        slave.instantiate(callbacks=CALLBACKS, loggingOn=True)
        return slave, name


# ----------------------------------------------------------------------------- one case
class Violation(AssertionError):
    """A call broke the contract (fuzz mode)."""


class Abandon(Exception):
    """fmi2Fatal or a hang: the instance may not be called again."""


class _Hang(BaseException):
    pass


_HUNG = False


def _alarm(signum, frame):
    global _HUNG
    _HUNG = True
    raise _Hang()


class Case:
    """Runs one case on a fresh instance; ``events`` lists (call, outcome)."""

    def __init__(self, model: Model, watchdog_s: float, strict: bool = False,
                 allow_fatal: tuple = ()):
        self.model, self.watchdog_s = model, watchdog_s
        self.strict, self.allow_fatal = strict, allow_fatal
        self.events: list[tuple[str, str]] = []
        self.messages: list[tuple[int, str, str]] = []

    def _record(self, what: str, outcome: str) -> None:
        self.events.append((what, outcome))

    def call(self, what: str, fn, *args):
        """(True, result) for OK/warning, (False, status) for discard/error."""
        global _HUNG
        _HUNG = False
        signal.setitimer(signal.ITIMER_REAL, self.watchdog_s)
        try:
            result = fn(*args)
        except _Hang:
            self._record(what, "hang")
            if self.strict:
                raise Violation(f"{what} did not return within {self.watchdog_s:g} s") from None
            raise Abandon("hang") from None
        except FMICallException as exc:
            signal.setitimer(signal.ITIMER_REAL, 0)
            if _HUNG:   # the alarm interrupted the model; pythonfmu made it fatal
                self._record(what, "hang")
                if self.strict:
                    raise Violation(f"{what} did not return within {self.watchdog_s:g} s") from None
                raise Abandon("hang") from None
            label = STATUS[exc.status] if 0 <= exc.status < 6 else str(exc.status)
            self._record(what, label)
            if exc.status == FATAL:
                if self.strict and what not in self.allow_fatal:
                    raise Violation(f"{what} returned fmi2Fatal: {self.log_tail()}") from None
                raise Abandon("fatal") from None
            if self.strict and exc.status not in (2, 3):
                raise Violation(f"{what} returned status {exc.status}") from None
            return False, exc.status
        except Exception as exc:  # noqa: BLE001 - anything else breaks the contract
            self._record(what, f"exception {type(exc).__name__}: {exc}")
            if self.strict:
                raise Violation(f"{what} raised {type(exc).__name__}: {exc}") from None
            raise Abandon("exception") from None
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        self._record(what, "ok")
        return True, result

    def log_tail(self) -> list:
        return [m for n, s, c, m in LOG if n == self.name][-3:]

    def get_all(self, what: str):
        m = self.model
        return self.call(what, self.slave.getReal, [m.vr[n] for n in m.outputs])

    def set(self, what: str, values) -> None:
        if values:
            m = self.model
            ok, _ = self.call(what, self.slave.setReal, [m.vr[n] for n, _ in values],
                              [float(v) for _, v in values])
            if not ok:
                self.get_all(f"getReal after {what}")

    def run(self, case: dict) -> str:
        """'completed', 'fatal', 'hang' or 'exception' (the last three: instance left alone)."""
        m = self.model
        self.slave, self.name = m.new()
        try:
            self._run(case)
            self.call("terminate", self.slave.terminate)
            self.call("freeInstance", self.slave.freeInstance)
            return "completed"
        except Abandon as exc:
            m.abandoned.append(self.slave)
            return str(exc)
        finally:
            self.messages = [(s, c, msg) for n, s, c, msg in LOG if n == self.name]
            del LOG[:]

    def _run(self, case: dict) -> None:
        s = self.slave
        ok, _ = self.call("setupExperiment", s.setupExperiment, None, 0.0)
        self.set("setReal parameters", case.get("parameters", []))
        ok, _ = self.call("enterInitializationMode", s.enterInitializationMode)
        if not ok:
            self.get_all("getReal after enterInitializationMode")
            return
        self.set("setReal start inputs", case.get("start_inputs", []))
        self.get_all("getReal in initialization mode")
        ok, _ = self.call("exitInitializationMode", s.exitInitializationMode)
        if not ok:
            self.get_all("getReal after exitInitializationMode")
            return
        t = 0.0
        for step in case.get("steps", []):
            self.set("setReal inputs", step.get("inputs", []))
            ok, status = self.call("doStep", s.doStep, t, step["h"])
            if not ok:
                self.get_all("getReal after doStep")
                if status == 3:  # fmi2Error: only getReal, terminate and free are meaningful
                    return
            elif math.isfinite(step["h"]):
                t += step["h"]
            self.get_all("getReal")


# ----------------------------------------------------------------------------- fuzz
SPECIAL = (math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -0.0, -1.0, -54.0, 5e-324,
           -5e-324, 1e-300, 2.2250738585072014e-308, 1e20, -1e20)
# integration_step_s: a tiny positive step makes doStep run ceil(h / step) RK4
# steps, i.e. forever (the known hang, tested separately); the fuzz keeps to
# steps a model can finish and to invalid ones (<= 0, NaN, inf).
STEP_PARAMETER = (math.nan, math.inf, -math.inf, 1e308, 0.0, -0.0, -0.01, -1e308, 1e-3, 0.005,
                  0.01, 0.1)


def strategies(model: Model):
    from hypothesis import strategies as st

    def value(name: str):
        if name.endswith("integration_step_s"):
            return st.one_of(st.sampled_from(STEP_PARAMETER), st.floats(1e-4, 1.0))
        default = model.start.get(name, 0.0)
        near = st.floats(-1.0, 1.0).map(lambda e, d=default: d * (1.0 + 0.1 * e) + 0.01 * e)
        return st.one_of(st.sampled_from(SPECIAL), st.floats(), near, st.just(default))

    def assignments(names):
        if not names:
            return st.just([])
        return st.lists(st.sampled_from(names).flatmap(
            lambda n: st.tuples(st.just(n), value(n))), max_size=min(6, 2 * len(names)))

    # communication steps: ordinary ones and invalid ones (<= 0, NaN, inf); not huge
    # finite ones (1e3..1e308 s): doStep runs ceil(h / integration_step_s) RK4 steps,
    # which for h = 1e308 and integration_step_s = 1 is the known hang again
    steps = st.fixed_dictionaries({
        "inputs": assignments(model.inputs + model.tunable),
        "h": st.one_of(st.sampled_from((0.01, 0.01, 0.05, 0.001, 0.0, -0.0, -0.01, math.nan,
                                        math.inf, -math.inf, -1e308, 5e-324)),
                       st.floats(1e-4, 0.2))})
    return st.fixed_dictionaries({
        "parameters": assignments(model.fixed + model.tunable),
        "start_inputs": assignments(model.inputs),
        "steps": st.lists(steps, min_size=1, max_size=4)})


def fuzz(args) -> dict:
    from hypothesis import HealthCheck, given, seed, settings

    model = Model(Path(args.fmu))
    counts: Counter = Counter()
    outcomes: Counter = Counter()
    fatal: list = []
    trace = Path(args.trace) if args.trace else None
    allow = tuple(a for a in (args.allow_fatal or "").split(",") if a)

    @seed(args.seed)
    @settings(max_examples=args.examples, deadline=None, database=None,
              suppress_health_check=list(HealthCheck), print_blob=False)
    @given(case=strategies(model))
    def run(case):
        if trace is not None:
            trace.write_text(json.dumps(case) + "\n")  # NaN/Infinity: JSON extensions
        c = Case(model, args.watchdog, strict=True, allow_fatal=allow)
        outcome = c.run(case)
        outcomes[outcome] += 1
        counts.update(f"{what}: {result}" for what, result in c.events)
        if outcome == "fatal":
            msgs = [m for s, _, m in c.messages if s == FATAL]
            fatal.append({"call": c.events[-1][0], "message": msgs[-1] if msgs else ""})

    run()
    return {"model": model.ident, "examples": sum(outcomes.values()),
            "instances": model.count, "outcomes": dict(outcomes),
            "inputs": model.inputs, "fixed": model.fixed, "tunable": model.tunable,
            "counts": dict(sorted(counts.items())), "fatal": fatal}


def cases(args) -> list:
    spec = json.loads(Path(args.fmu).read_text())
    models: dict = {}
    out = []
    for case in spec:
        model = models.setdefault(case["fmu"], None) or Model(Path(case["fmu"]))
        models[case["fmu"]] = model
        c = Case(model, args.watchdog)
        outcome = c.run(case)
        out.append({"outcome": outcome, "events": c.events, "messages": c.messages})
    return out


# ----------------------------------------------------------------------------- cycle
def cycle(args) -> dict:
    model = Model(Path(args.fmu))
    vrs = [model.vr[n] for n in model.outputs]
    samples = []
    first = None
    for i in range(1, args.count + 1):
        slave, _ = model.new()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
        values = list(slave.getReal(vrs))
        if first is None:
            first = values
        elif values != first:
            raise AssertionError(f"cycle {i}: outputs {values} differ from the first {first}")
        slave.terminate()
        slave.freeInstance()
        del LOG[:]
        if i % 10 == 0:
            samples.append({"cycle": i, "rss_kb": rss_kb(), "sys_path": len(sys.path)})
    return {"model": model.ident, "count": args.count, "samples": samples}


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("mode", choices=("fuzz", "cases", "cycle"))
    p.add_argument("fmu", help="the FMU (fuzz, cycle) or the JSON file of cases (cases)")
    p.add_argument("--examples", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--trace", help="fuzz: the case being run is written here first")
    p.add_argument("--allow-fatal", help="fuzz: comma-separated calls where fmi2Fatal is counted")
    p.add_argument("--watchdog", type=float, default=10.0, help="seconds a call may take")
    p.add_argument("--count", type=int, default=300)
    args = p.parse_args()
    signal.signal(signal.SIGALRM, _alarm)
    try:
        result = {"fuzz": fuzz, "cases": cases, "cycle": cycle}[args.mode](args)
    finally:
        for d in UNZIPPED:
            shutil.rmtree(d, ignore_errors=True)
    sys.stdout.write(json.dumps(result) + "\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
