"""Instantiating and freeing each FMU hundreds of times in one process: no crash, no leak.

Each FMU runs in a process of its own (tests/helpers/fmu_fuzz.py ``cycle``): N times
instantiate, setupExperiment, initialization, one doStep, getReal of every
output (equal each time), terminate, freeInstance. The four run at the same time.

Leak bound: RSS after cycle 300 minus RSS after cycle 100 below 6 MB (2000 and
500 in the slow run: below 10 MB). Measured growth over those 200 cycles
0.65..2.4 MB (EngineSimple 0.7, EngineComplex 2.0..2.4, Airframe 1.6..2.2,
Autopilot 1.3..2.0 over several runs), and 1.9..3.5 MB over cycles 500..2000:
1..10 kB per cycle, falling as the run goes on; the allocator settling
(sys.path stays as it was: the runtime puts the resources folder on it only
while it imports the entry module). An instance that is never freed costs 70..170 kB (measured
by skipping terminate/freeInstance: 14..33 MB per 200 cycles), so leaking one
per cycle would break either bound more than twice over.

A crash during the cycles fails the tests (the driver prints its summary only
after the last cycle), and so does a process that does not exit with 0 (with
pythonfmu's binary it intermittently aborted at exit, "corrupted double-linked
list", in the library's destructor that finalized Python; cruisefmu's runtime
has no destructor).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

DRIVER = Path(__file__).parent / "helpers" / "fmu_fuzz.py"
MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")


def cycles(fmu_dir: Path, count: int) -> dict:
    """model -> (returncode, summary or None, stderr); the four processes run at once."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "PYTHONFAULTHANDLER": "1"}
    procs = {m: subprocess.Popen([sys.executable, str(DRIVER), "cycle", str(fmu_dir / f"{m}.fmu"),
                                  "--count", str(count)], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True, env=env) for m in MODELS}
    out = {}
    for model, proc in procs.items():
        try:
            stdout, stderr = proc.communicate(timeout=900)
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, stderr = proc.communicate()
        lines = stdout.splitlines()
        summary = json.loads(lines[-1]) if lines and lines[-1].startswith("{") else None
        out[model] = (proc.returncode, summary, stderr)
    return out


def _describe(rc: int) -> str:
    return f"killed by {signal.Signals(-rc).name}" if rc < 0 else f"exit status {rc}"


def check(results: dict, first: int, last: int, bound_kb: int) -> None:
    lines = []
    for model, (rc, summary, stderr) in results.items():
        assert summary is not None and summary["count"] == last, (
            f"{model}: {_describe(rc)} before the last cycle\n" + "\n".join(stderr.splitlines()[-30:]))
        rss = {s["cycle"]: s["rss_kb"] for s in summary["samples"]}
        path = {s["cycle"]: s["sys_path"] for s in summary["samples"]}
        growth = rss[last] - rss[first]
        lines.append(f"{model}: RSS {rss[first]} kB after {first}, {rss[last]} kB after {last} "
                     f"(+{growth} kB); sys.path {path[first]} -> {path[last]} entries; "
                     f"{_describe(rc)}")
        assert growth < bound_kb, lines[-1]
        assert path[first] == path[last], lines[-1]
    print("\n" + "\n".join(lines))


@pytest.fixture(scope="module")
def cycled(fmu_dir):
    return cycles(fmu_dir, 300)


def test_each_fmu_instantiated_and_freed_300_times_in_one_process(cycled):
    check(cycled, 100, 300, 6 * 1024)


def test_the_processes_that_cycled_the_fmus_exit_cleanly(cycled):
    assert all(rc == 0 for rc, _, _ in cycled.values()), {
        m: _describe(rc) for m, (rc, _, _) in cycled.items()}


@pytest.mark.slow
def test_each_fmu_instantiated_and_freed_2000_times_in_one_process(fmu_dir):
    check(cycles(fmu_dir, 2000), 500, 2000, 10 * 1024)


# --------------------------------------------------------------------------- threads
# Threads that each instantiate an FMU at the same moment (tests/c_host/fmu_host.c
# --threads: every thread dlopens its FMU RTLD_LOCAL, all meet at a barrier, then each
# calls fmi2Instantiate and steps). The first start of Python is the race: every copy of
# the runtime (one per FMU binary, and one per unzip folder of the same FMU) must agree
# on one interpreter. Each process must exit 0 with the outputs of a single-threaded run.
from test_c_host import (INPUTS, compile_host, fmu_args, output_names, outputs,  # noqa: E402
                         run_host, unzip)

THREAD_CASES = {
    "two FMUs": ("EngineSimple", "Airframe"),
    "four FMUs": ("EngineSimple", "EngineComplex", "Airframe", "Autopilot"),
    "one FMU unzipped twice": ("EngineComplex", "EngineComplex"),
}


@pytest.fixture(scope="module")
def threaded(fmu_dir, tmp_path_factory):
    """(host, case -> argument groups, case -> single-threaded outputs per FMU)"""
    from fmpy import read_model_description

    tmp = tmp_path_factory.mktemp("threads")
    host = compile_host(tmp / "fmu_host")
    groups, want = {}, {}
    for case, models in THREAD_CASES.items():
        groups[case] = []
        for i, model in enumerate(models):
            folder = unzip(fmu_dir / f"{model}.fmu", tmp / case / f"{i} {model}")
            md = read_model_description(str(fmu_dir / f"{model}.fmu"))
            groups[case].append(fmu_args(folder, md, INPUTS[model], output_names(md)))
        res = run_host(host, groups[case], 5, 0.05, tmp)
        assert res.returncode == 0, res.stdout[-2000:] + res.stderr
        want[case] = [outputs(res.stdout, i) for i in range(len(models))]
    return host, groups, want, tmp


def _threaded_runs(threaded, case: str, count: int) -> None:
    host, groups, want, tmp = threaded
    failures = []
    for n in range(count):
        res = run_host(host, groups[case], 5, 0.05, tmp, threads=True, timeout=300)
        got = [outputs(res.stdout, i) for i in range(len(groups[case]))]
        if res.returncode != 0 or got != want[case]:
            failures.append((n, _describe(res.returncode), res.stdout[-300:] + res.stderr[-500:]))
    assert failures == [], f"{len(failures)} of {count} processes failed: {failures[:3]}"


@pytest.mark.parametrize("case", THREAD_CASES)
def test_threads_instantiating_fmus_at_the_same_moment_5_processes(threaded, case):
    _threaded_runs(threaded, case, 5)


@pytest.mark.slow
@pytest.mark.parametrize("case", THREAD_CASES)
def test_threads_instantiating_fmus_at_the_same_moment_50_processes(threaded, case):
    _threaded_runs(threaded, case, 50)


def test_python_threads_instantiating_four_fmus_at_the_same_moment(fmu_dir, tmp_path):
    """The same race in a Python host: four threads of fmpy, a barrier, four FMUs."""
    code = f"""
import json, threading
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
models = {list(MODELS)!r}
barrier = threading.Barrier(len(models))
out = {{}}
def run(model):
    path = {str(fmu_dir)!r} + "/" + model + ".fmu"
    md = read_model_description(path)
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=model)
    barrier.wait()
    s.instantiate()
    s.setupExperiment(startTime=0.0); s.enterInitializationMode(); s.exitInitializationMode()
    s.doStep(0.0, 0.05)
    out[model] = s.getReal([v.valueReference for v in md.modelVariables if v.causality == "output"])
    s.terminate(); s.freeInstance()
threads = [threading.Thread(target=run, args=(m,)) for m in models]
for t in threads: t.start()
for t in threads: t.join()
print(json.dumps(out))
"""
    for _ in range(3):
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             cwd=tmp_path, timeout=300)
        assert res.returncode == 0, res.stderr[-2000:]
        assert sorted(json.loads(res.stdout.splitlines()[-1])) == sorted(MODELS)
