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
