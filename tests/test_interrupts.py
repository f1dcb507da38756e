"""SIGINT and SIGTERM at any moment of a run end it as ``interrupted``: exit 130 (143 for
SIGTERM), one line, no traceback, the rows so far in results.csv and run.json final.

The FMUs run in the master's interpreter (cruisefmu's runtime): a KeyboardInterrupt
raised inside one of their calls would be caught by the slave and reported as an FMU
error, so the signal must never be acted on inside an FMU call (cruisefmu.cosim.interrupts).
The moments: seeded random times within the run (instantiation, trim, steps),
and signals sent from inside an FMU's fmi2DoStep, inside the trim's FMU calls and inside
the airframe trim itself.
"""
from __future__ import annotations

import csv
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import cruisefmu
from helpers.processes import default_signals, wait_for_file
from helpers.scenario_files import copy_scenario

STOP_S = "6"  # 600 steps: a short run (the calibration, the signals sent from inside a call)
# The runs interrupted at a moment drawn within the calibration's duration are ten times
# longer, so the moment falls inside them however much faster the machine has become since
# the calibration ran (a run of 6 s takes about 0.15 s after its run.json appears).
LONG_STOP_S = "60"


@pytest.fixture(autouse=True)
def sigint_live():
    """The same in this process, for the tests of the Python API."""
    previous = signal.getsignal(signal.SIGINT)
    if previous == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.fixture(scope="module")
def scenario(fmu_dir, tmp_path_factory) -> Path:
    return copy_scenario("velocity_step", tmp_path_factory.mktemp("sc"), fmu_dir)


def _command(scenario: Path, out: Path, stop_s: str = STOP_S) -> list[str]:
    return ["run", str(scenario), "--out", str(out), "--quiet", "--no-plots", "--stop-time", stop_s]


def _long_rows(calibration) -> int:
    """Rows of a whole run of LONG_STOP_S: its steps and the row at the start."""
    return (calibration[0] - 1) * round(float(LONG_STOP_S) / float(STOP_S)) + 1


def _start(argv: list[str], code: str | None = None) -> subprocess.Popen:
    """``cruisefmu`` in a fresh process (``code``: a wrapper that patches, then calls main)."""
    if code is None:
        args = [sys.executable, "-m", "cruisefmu", *argv]
    else:
        args = [sys.executable, "-c", code, *argv]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_signals)


def _record(out: Path) -> dict | None:
    try:
        return json.loads((out / "run.json").read_text())
    except (OSError, ValueError):
        return None


def _wait_for_record(proc: subprocess.Popen, out: Path) -> float:
    """Wait until run.json exists (the run has started); returns the time it appeared."""
    return wait_for_file(out / "run.json", proc)


def _rows(out: Path) -> list[list[str]]:
    with open(out / "results.csv", newline="") as f:
        return list(csv.reader(f))


def _check_interrupted(proc: subprocess.Popen, out: Path, full_rows: int, signame: str = "SIGINT"):
    _, err = proc.communicate(timeout=120)
    status = {"SIGINT": 130, "SIGTERM": 143}[signame]
    assert proc.returncode == status, (proc.returncode, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert f"interrupted by {signame}" in err, err
    record = _record(out)
    assert record["status"] == "interrupted", record["status"]
    assert signame in record["message"] and record["finished_utc"] is not None
    rows = _rows(out)
    header, data = rows[0], rows[1:]
    assert all(len(r) == len(header) for r in data)  # every row written whole
    assert len(data) <= full_rows  # all of them when the signal came after the last step
    if data:  # every step reached is in the file: the rows so far
        assert float(data[-1][0]) == pytest.approx(record["time_reached_s"])
        assert len(data) == record["steps"] + 1
    return record


@pytest.fixture(scope="module")
def calibration(scenario, tmp_path_factory):
    """One uninterrupted run: its row count, and how long it runs after run.json appears."""
    out = tmp_path_factory.mktemp("calibration") / "out"
    proc = _start(_command(scenario, out))
    appeared = _wait_for_record(proc, out)
    while proc.poll() is None and (_record(out) or {}).get("status", "running") == "running":
        time.sleep(0.005)
    duration = time.monotonic() - appeared
    proc.communicate(timeout=120)
    assert proc.returncode == 0
    return len(_rows(out)) - 1, duration


def _interrupt_at_random_moments(scenario, calibration, tmp_path, count: int, seed: int):
    duration = calibration[1]
    rng = random.Random(seed)
    states = []
    for k in range(count):
        out = tmp_path / f"run{k}"
        proc = _start(_command(scenario, out, LONG_STOP_S))
        _wait_for_record(proc, out)
        time.sleep(rng.uniform(0.0, 0.7 * duration))  # within the run, whatever the load
        proc.send_signal(signal.SIGINT)
        states.append(_check_interrupted(proc, out, _long_rows(calibration)))
    return states


def test_sigint_at_ten_random_moments_of_a_run_ends_interrupted(scenario, calibration, tmp_path):
    states = _interrupt_at_random_moments(scenario, calibration, tmp_path, 10, seed=18)
    assert len(states) == 10


@pytest.mark.slow
def test_sigint_at_fifty_random_moments_of_a_run_ends_interrupted(scenario, calibration, tmp_path):
    _interrupt_at_random_moments(scenario, calibration, tmp_path, 50, seed=1818)


def test_sigterm_ends_the_run_interrupted_with_status_143(scenario, calibration, tmp_path):
    out = tmp_path / "term"
    proc = _start(_command(scenario, out, LONG_STOP_S))
    _wait_for_record(proc, out)
    time.sleep(0.5 * calibration[1])
    proc.send_signal(signal.SIGTERM)
    _check_interrupted(proc, out, _long_rows(calibration), "SIGTERM")


def _handlers_in_place(pid: int) -> bool:
    """cruisefmu's command line has taken SIGINT and SIGTERM: the process catches SIGTERM
    (Python alone does not), which ``cruisefmu.cli.main`` installs as its first act."""
    try:
        with open(f"/proc/{pid}/status") as f:
            caught = next(line for line in f if line.startswith("SigCgt:")).split()[1]
    except (OSError, StopIteration):
        return False
    return bool(int(caught, 16) & (1 << (signal.SIGTERM - 1)))


IMPORT_MOMENTS = 16


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc/PID/status")
def test_sigint_at_random_moments_of_a_commands_imports_is_one_line_and_130(scenario, tmp_path):
    """From the moment the program's handlers are in place (a few milliseconds after
    Python's own start-up, before any of the command's imports: numpy, fmpy, the model),
    through the imports and into the run: exit 130, one line, no traceback, and run.json
    final (interrupted) if the run had started. A signal during an import is put off to
    its end (numpy's C initialization would turn it into an ImportError and its traceback,
    cruisefmu.cosim.interrupts.raise_interrupted)."""
    rng = random.Random(31)
    for k in range(IMPORT_MOMENTS):
        out = tmp_path / f"run{k}"
        proc = _start(["run", str(scenario), "--out", str(out), "--quiet", "--no-plots",
                       "--stop-time", "3000"])   # far longer than the moments drawn
        end = time.monotonic() + 60
        while not _handlers_in_place(proc.pid):
            assert proc.poll() is None and time.monotonic() < end, proc.communicate()
            time.sleep(0.0005)
        time.sleep(rng.uniform(0.0, 0.6))   # the imports take about 0.3 s on this machine
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise AssertionError(f"SIGINT lost: the run went on ({proc.communicate()})") from None
        assert proc.returncode == 130, (proc.returncode, err)
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        assert "interrupted by SIGINT" in err, err
        record = _record(out)
        assert record is None or record["status"] == "interrupted", record


DEFERRED = r"""
import os, signal, sys
from cruisefmu.cosim import interrupts
signal.signal(signal.SIGINT, interrupts.raise_interrupted)
sys.path.insert(0, sys.argv[1])
import time
try:
    import signals_itself            # its body sends SIGINT, then goes on
    for _ in range(1000):            # the signal comes within 10 ms of the import's end
        time.sleep(0.001)
except KeyboardInterrupt as exc:
    print("raised after the import:", type(exc).__name__, signals_itself_done())
try:
    os.kill(os.getpid(), signal.SIGINT)
    for _ in range(10 ** 6):
        pass
except BaseException:                # some code swallows it
    pass
try:
    interrupts.check()
except KeyboardInterrupt as exc:
    print("raised again by check:", type(exc).__name__)
"""


def test_a_signal_during_an_import_waits_for_its_end_and_a_swallowed_one_is_raised_again(
        tmp_path):
    """The command line's handler: a SIGINT sent from inside a module's import is raised
    once the import is done (within 10 ms of it; the module whole in sys.modules), not
    inside it; one that some code swallowed is raised again by the master's next check."""
    (tmp_path / "signals_itself.py").write_text(
        "import os, signal, sys, time\nos.kill(os.getpid(), signal.SIGINT)\n"
        "time.sleep(0.05)\nDONE = True\n")
    code = DEFERRED.replace("signals_itself_done()",
                            "sys.modules['signals_itself'].DONE")
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == ["raised after the import: Interrupted True",
                                        "raised again by check: Interrupted"], proc.stdout


# A wrapper that sends SIGINT to its own process from inside a chosen call, then runs the
# command line in the same process. The slaves' code comes from the FMUs' bundles, loaded
# at the first instantiation: the base class is patched right after that.
INSIDE = r"""
import os, signal, sys
import cruisefmu.cosim.instance as instance
import cruisefmu.flight.initializer as initializer
import cruisefmu.flight.trim as trim
where = os.environ["CRUISEFMU_TEST_INSIDE"]
state = {"calls": 0, "in_trim": False, "sent": False}

def send():
    if not state["sent"]:
        state["sent"] = True
        os.kill(os.getpid(), signal.SIGINT)

def patch_slaves():
    for name, module in list(sys.modules.items()):
        if name.startswith("cruisefmu_bundle_") and name.endswith(".slaves.base"):
            cls = module.ModelSlave
            if getattr(cls, "_patched", False):
                continue
            cls._patched = True
            do_step, get_real = cls.do_step, cls.get_real
            def patched_do_step(self, t, h, _do_step=do_step):
                state["calls"] += 1
                if where == "do_step" and state["calls"] == 50:
                    send()
                return _do_step(self, t, h)
            def patched_get_real(self, vrs, _get_real=get_real):
                if where == "trim_fmu_call" and state["in_trim"]:
                    send()
                return _get_real(self, vrs)
            cls.do_step, cls.get_real = patched_do_step, patched_get_real

init = instance.Instance.__init__
def patched_init(self, *a, **k):
    init(self, *a, **k)
    patch_slaves()
instance.Instance.__init__ = patched_init

start_values = initializer.TrimInitializer._start_values
def patched_start_values(self, master):
    state["in_trim"] = True
    try:
        return start_values(self, master)
    finally:
        state["in_trim"] = False
initializer.TrimInitializer._start_values = patched_start_values

trim_airframe = trim.trim_airframe
def patched_trim_airframe(*a, **k):
    if where == "trim_airframe":
        send()
    return trim_airframe(*a, **k)
trim.trim_airframe = patched_trim_airframe

from cruisefmu.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("where", ["do_step", "trim_fmu_call", "trim_airframe"])
def test_sigint_inside_an_fmu_call_or_the_trim_ends_interrupted(scenario, calibration, tmp_path,
                                                                where):
    """The signal arrives while the FMU's own Python code runs (fmi2DoStep of the 50th
    step; an fmi2GetReal of the trim) or in the airframe trim: the FMU does not see it,
    the master stops at its next check."""
    out = tmp_path / where
    env = {**os.environ, "CRUISEFMU_TEST_INSIDE": where}
    proc = subprocess.Popen([sys.executable, "-c", INSIDE, *_command(scenario, out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=default_signals)
    record = _check_interrupted(proc, out, calibration[0])
    assert not any("KeyboardInterrupt" in m for log in record["fmu_log"].values() for m in log)
    if where == "do_step":  # the 50th fmi2DoStep of three instances: step 17
        assert 0 < record["steps"] < 30
    else:  # before the first step
        assert record["steps"] == 0


# ---------------------------------------------------------------- the Python API
def _sigint_at(time_s: float):
    def send(master):
        os.kill(os.getpid(), signal.SIGINT)
    return cruisefmu.TimedEvent(time_s, send)


def test_simulate_interrupted_raises_interrupted_with_the_samples_so_far(scenario):
    with pytest.raises(KeyboardInterrupt) as caught:
        cruisefmu.simulate(scenario, stop_time=3.0, events=[_sigint_at(1.0)])
    exc = caught.value
    assert isinstance(exc, cruisefmu.Interrupted) and exc.signum == signal.SIGINT
    result = exc.result
    assert result.status == "interrupted" and "SIGINT" in result.message
    assert result.time_s[-1] == pytest.approx(1.01)  # the step the signal came in completes
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_an_interrupted_api_run_leaves_run_json_final(scenario, tmp_path):
    with pytest.raises(cruisefmu.Interrupted) as caught:
        cruisefmu.run(scenario, tmp_path / "out", stop_time=3.0, events=[_sigint_at(0.5)])
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["status"] == "interrupted" and record["steps"] == 51
    assert len(_rows(tmp_path / "out")) - 1 == 52 == len(caught.value.result.time_s)
    assert caught.value.where == tmp_path / "out" / "results.csv"


def test_a_signal_with_its_own_handler_reaches_it_after_the_run(scenario):
    """SIGTERM with a handler of the caller's: it is called once the run is wound up."""
    seen = []

    class Stop(Exception):
        pass

    def handler(signum, frame):
        seen.append(signum)
        raise Stop

    def term(master):
        os.kill(os.getpid(), signal.SIGTERM)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        with pytest.raises(Stop):
            cruisefmu.simulate(scenario, stop_time=2.0, events=[cruisefmu.TimedEvent(0.5, term)])
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert seen == [signal.SIGTERM]


def test_stepping_by_hand_a_signal_inside_a_step_stops_after_it(scenario):
    """open_system: the step the signal comes in completes, then Interrupted; the system
    stays usable."""
    with cruisefmu.open_system(scenario, stop_time=2.0, events=[_sigint_at(0.5),
                                                                _sigint_at(1.0)]) as master:
        master.simulate_until(0.5)
        with pytest.raises(cruisefmu.Interrupted):
            master.step()  # the event at 0.5 s sends the signal inside this step
        assert master.time_s == pytest.approx(0.51)
        with pytest.raises(cruisefmu.Interrupted):
            master.simulate_until(2.0)
        assert master.time_s == pytest.approx(1.01)
        assert master.simulate_until(1.5) == pytest.approx(1.5)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# ---------------------------------------------------------------- compare, sweep, paper
def _one_line_interrupted(proc: subprocess.Popen, status: int = 130, narrated: bool = False) -> str:
    """The one line of the interruption, last; ``narrated``: the command's own account of
    what it did before (the paper's steps) may come first, never a second such line."""
    _, err = proc.communicate(timeout=300)
    lines = [line for line in err.strip().splitlines() if "%" not in line]  # progress lines
    assert proc.returncode == status and "Traceback" not in err, (proc.returncode, err)
    assert "interrupted by SIG" in lines[-1] and (narrated or len(lines) == 1), err
    assert sum("interrupted" in line for line in lines) == 1, err
    return lines[-1]


def test_sigint_during_compare_keeps_the_finished_variant_and_the_one_under_way(
        scenario, fmu_dir, tmp_path):
    out = tmp_path / "cmp"
    proc = _start(["compare", str(scenario), "--swap-each",
                   f"engine={fmu_dir / 'EngineComplex.fmu'},{fmu_dir / 'EngineSimple.fmu'}",
                   "--out", str(out), "--quiet", "--stop-time", STOP_S])
    wait_for_file(out / "EngineSimple" / "run.json", proc, 300)  # the second variant has started
    proc.send_signal(signal.SIGINT)
    _one_line_interrupted(proc)
    assert _record(out / "EngineComplex")["status"] == "completed"
    assert _record(out / "EngineSimple")["status"] in ("interrupted", "completed")
    assert not (out / "compare.png").exists()


def test_sigint_during_a_sweep_keeps_the_finished_runs_and_a_rerun_completes(
        fmu_dir, tmp_path, dask_client):
    from helpers.scenario_files import SCENARIOS
    import shutil
    shutil.copytree(SCENARIOS, tmp_path / "scenarios")
    shutil.copytree(fmu_dir, tmp_path / "fmus")
    sweep = tmp_path / "scenarios" / "sweeps" / "small.toml"
    sweep.write_text((SCENARIOS / "sweeps" / "envelope_trim.toml").read_text()
                     .replace("num = 18", "num = 4").replace("num = 5", "num = 2"))
    out = tmp_path / "out"
    argv = ["sweep", str(sweep), "--scheduler", dask_client.scheduler.address, "--out", str(out),
            "--quiet"]
    proc = _start(argv)
    wait_for_file(out / "summary.csv", proc, 300)  # a run has finished
    proc.send_signal(signal.SIGINT)
    line = _one_line_interrupted(proc)
    assert "runs finished now" in line and str(out / "summary.csv") in line
    def summary():
        with open(out / "summary.csv", newline="") as f:
            return list(csv.DictReader(f))
    kept = summary()
    assert 1 <= len(kept) <= 16
    again = subprocess.run([sys.executable, "-m", "cruisefmu", *argv], capture_output=True,
                           text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert f"{len(kept)} already done" in again.stdout and len(summary()) == 16


@pytest.mark.slow
def test_sigint_during_the_paper_keeps_the_runs_so_far(tmp_path):
    out = tmp_path / "paper"
    proc = _start(["paper", "--out", str(out)])
    wait_for_file(out / "runs" / "velocity" / "design_complex__engine_simple" / "run.json", proc,
                  600)
    proc.send_signal(signal.SIGINT)
    _one_line_interrupted(proc, narrated=True)
    records = [json.loads(p.read_text()) for p in out.glob("runs/*/*/run.json")]
    assert records and all(r["status"] in ("completed", "interrupted") for r in records)
    assert not (out / "report.md").exists()
