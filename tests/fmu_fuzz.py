"""Fuzz driver for one FMU, run as a separate process by tests/test_robust_fmus.py
and tests/test_many_instances.py (not a test module).

A crash of the FMU (segfault, abort, a dead interpreter) kills this process,
not the test runner, which then reports the exit status and the last case.

    python tests/fmu_fuzz.py fuzz  FMU --examples N --seed S --trace FILE
    python tests/fmu_fuzz.py cycle FMU --count N

``fuzz``: hypothesis draws cases, each a fresh instance: random values for
some parameters (set before initialization, as FMI allows for fixed ones),
start inputs (initialization mode), then 1..4 steps, each with random inputs
(and, for tunable parameters, random parameter values) and a random step
size. Values include NaN, +-inf, +-1e308, 0, -0, negative and subnormal
numbers and arbitrary floats, mixed with values near the defaults so that
the model gets past the first check. Every FMI call must return OK (or
warning) or raise fmpy's FMICallException with status discard or error;
after a failed call, fmi2GetReal of every output must work or fail with a
status. The case being run is written to --trace first, so the parent can
name the input of a hang or a crash. Prints one summary JSON line.

``cycle``: instantiate, setupExperiment, initialization, doStep, getReal,
terminate, freeInstance, N times in this process; prints the RSS (VmRSS,
kB) and the length of sys.path after every tenth cycle as JSON.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException, calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
ACCEPTED_FAILURES = (2, 3)   # fmi2Discard, fmi2Error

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

    def new(self) -> tuple[FMU2Slave, str]:
        self.count += 1
        name = f"{self.ident}_{self.count}"
        slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                          modelIdentifier=self.ident, instanceName=name)
        slave.instantiate(callbacks=CALLBACKS, loggingOn=True)
        return slave, name


# ----------------------------------------------------------------------------- fuzz
class Violation(AssertionError):
    pass


class Case:
    """Runs one drawn case on a fresh instance, counting FMI call outcomes."""

    def __init__(self, model: Model, counts: Counter):
        self.model, self.counts = model, counts

    def call(self, what: str, fn, *args):
        """Returns (ok, result). Raises Violation for anything but OK/warning,
        fmi2Discard or fmi2Error."""
        try:
            result = fn(*args)
        except FMICallException as exc:
            self.counts[f"{what}:{STATUS[exc.status] if 0 <= exc.status < 6 else exc.status}"] += 1
            if exc.status not in ACCEPTED_FAILURES:
                raise Violation(f"{what} returned status {exc.status} "
                                f"({STATUS[exc.status] if 0 <= exc.status < 6 else '?'}); "
                                f"log: {self.messages()[-3:]}") from None
            return False, exc.status
        except Exception as exc:  # noqa: BLE001 - anything else is a violation
            raise Violation(f"{what} raised {type(exc).__name__}: {exc}") from None
        self.counts[f"{what}:ok"] += 1
        return True, result

    def messages(self):
        return [(s, c, m) for n, s, c, m in LOG if n == self.name]

    def get_all(self, after: str):
        """fmi2GetReal of every output after a failed call: works or fails with a status."""
        m = self.model
        ok, _ = self.call(f"getReal after {after}", self.slave.getReal, [m.vr[n] for n in m.outputs])
        return ok

    def set(self, what: str, values: list[tuple[str, float]]):
        if not values:
            return True
        m = self.model
        ok, _ = self.call(what, self.slave.setReal, [m.vr[n] for n, _ in values],
                          [float(v) for _, v in values])
        return ok

    def run(self, case: dict) -> None:
        m = self.model
        self.slave, self.name = m.new()
        try:
            self._run(case)
        finally:
            # terminate/freeInstance are allowed in every state; their status is checked too
            self.call("terminate", self.slave.terminate)
            self.call("freeInstance", self.slave.freeInstance)
        del LOG[:]

    def _run(self, case: dict) -> None:
        s = self.slave
        ok, _ = self.call("setupExperiment", s.setupExperiment, None, 0.0)
        if not ok:
            return
        if not self.set("setReal parameters", case["parameters"]):
            self.get_all("setReal parameters")
        ok, _ = self.call("enterInitializationMode", s.enterInitializationMode)
        if not ok:
            self.get_all("enterInitializationMode")
            return
        if not self.set("setReal start inputs", case["start_inputs"]):
            self.get_all("setReal start inputs")
        ok, _ = self.call("exitInitializationMode", s.exitInitializationMode)
        if not ok:
            self.get_all("exitInitializationMode")
            return
        t = 0.0
        for step in case["steps"]:
            if not self.set("setReal inputs", step["inputs"]):
                self.get_all("setReal inputs")
            ok, status = self.call("doStep", s.doStep, t, step["h"])
            if not ok:
                self.get_all("doStep")
                if status == 3:  # fmi2Error: only getReal, terminate, free are meaningful
                    return
            else:
                t += step["h"] if math.isfinite(step["h"]) else 0.0
            self.call("getReal", s.getReal, [self.model.vr[n] for n in self.model.outputs])


SPECIAL = (math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -0.0, -1.0, -54.0, 5e-324,
           -5e-324, 1e-300, 2.2250738585072014e-308, 1e20, -1e20)


def strategies(model: Model):
    from hypothesis import strategies as st

    def value(name: str):
        default = model.start.get(name, 0.0)
        near = st.floats(-1.0, 1.0).map(lambda e, d=default: d * (1.0 + 0.1 * e) + 0.01 * e)
        return st.one_of(st.sampled_from(SPECIAL), st.floats(), near, st.just(default))

    def assignments(names):
        if not names:
            return st.just([])
        return st.lists(st.sampled_from(names).flatmap(
            lambda n: st.tuples(st.just(n), value(n))), max_size=min(6, 2 * len(names)))

    steps = st.fixed_dictionaries({
        "inputs": assignments(model.inputs + model.tunable),
        "h": st.one_of(st.sampled_from((0.01, 0.01, 0.05, 0.001, 0.0, -0.01, math.nan, math.inf,
                                        -math.inf, 1e308, 5e-324)),
                       st.floats(1e-4, 0.2))})
    return st.fixed_dictionaries({
        "parameters": assignments(model.fixed + model.tunable),
        "start_inputs": assignments(model.inputs),
        "steps": st.lists(steps, min_size=1, max_size=4)})


def fuzz(args) -> dict:
    from hypothesis import HealthCheck, given, seed, settings

    model = Model(Path(args.fmu))
    counts: Counter = Counter()
    trace = Path(args.trace) if args.trace else None
    examples = 0

    @seed(args.seed)
    @settings(max_examples=args.examples, deadline=None, database=None, derandomize=False,
              suppress_health_check=list(HealthCheck), print_blob=False)
    @given(case=strategies(model))
    def run(case):
        nonlocal examples
        examples += 1
        if trace is not None:
            trace.write_text(json.dumps(case) + "\n")  # NaN/Infinity as JSON extensions
        Case(model, counts).run(case)

    run()
    return {"model": model.ident, "examples": examples, "instances": model.count,
            "inputs": model.inputs, "fixed": model.fixed, "tunable": model.tunable,
            "counts": dict(sorted(counts.items()))}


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
        values = slave.getReal(vrs)
        if first is None:
            first = list(values)
        elif list(values) != first:
            raise AssertionError(f"cycle {i}: outputs {list(values)} differ from the first {first}")
        slave.terminate()
        slave.freeInstance()
        del LOG[:]
        if i % 10 == 0:
            samples.append({"cycle": i, "rss_kb": rss_kb(), "sys_path": len(sys.path)})
    return {"model": model.ident, "count": args.count, "samples": samples}


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("mode", choices=("fuzz", "cycle"))
    p.add_argument("fmu")
    p.add_argument("--examples", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--trace")
    p.add_argument("--count", type=int, default=300)
    args = p.parse_args()
    summary = fuzz(args) if args.mode == "fuzz" else cycle(args)
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
