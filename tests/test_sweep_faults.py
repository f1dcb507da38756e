"""Sweeps through the faults of a real cluster and a real disk (docs/robustness.md,
"Sweeps: faults of a real cluster"): a run whose FMU kills its worker process (a test
build, tests/helpers/crashing_fmu.py), a scheduler killed mid-sweep, a summary torn at
random byte offsets, a port that answers but is not Dask, two sweeps into one folder, and
the temporary folder the sweep's processes leave. Real processes and signals: the
session's LocalCluster, `dask scheduler` and `dask worker` processes, the CLI in a child
process with a TMPDIR of its own."""
from __future__ import annotations

import csv
import errno
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from cruisefmu.cli import main
from cruisefmu.errors import OutputError
from cruisefmu.studies.sweep import summary as summary_file
from cruisefmu.studies.sweep.cases import run_case
from cruisefmu.studies.sweep.executor import run_sweep
from cruisefmu.studies.sweep.spec import case_id, load_sweep
from cruisefmu.studies.sweep.summary import Rows, columns, csv_text

from helpers.crashing_fmu import CRASH_AIRSPEED_MPS, build_crashing_engine
from helpers.dask_processes import dask_processes, free_port
from helpers.processes import default_signals, wait_for_file

ROOT = Path(__file__).resolve().parents[1]
SPEEDS = [50.0, 53.0, CRASH_AIRSPEED_MPS, 59.0, 60.0, 61.0]
TORN_OFFSETS = 20


@pytest.fixture(scope="module")
def world(fmu_dir, tmp_path_factory) -> Path:
    """scenarios/ beside fmus/: the session's FMUs and Crashing.fmu, the crashing build."""
    root = tmp_path_factory.mktemp("faults")
    shutil.copytree(ROOT / "scenarios", root / "scenarios")
    shutil.copytree(fmu_dir, root / "fmus")
    shutil.copy(build_crashing_engine(root / "build"), root / "fmus" / "Crashing.fmu")
    return root


def _sweep_file(world: Path, name: str, speeds, stop_s: float = 1.0, engine: str = "Crashing",
                scenario: str = "cruise.toml") -> Path:
    path = world / "scenarios" / f"{name}.toml"
    path.write_text(f'''name = "{name}"
base = "{scenario}"
stop_time_s = {stop_s}
metrics = ["trim_throttle", "steady_throttle"]
[[axes]]
name = "engine"
target = "fmu:engine"
values = ["../fmus/{engine}.fmu"]
[[axes]]
name = "airspeed_mps"
target = "trim.airspeed_mps"
values = {list(speeds)}
''')
    return path


def _table(path: Path) -> dict:
    """run id -> row of a summary.csv, without the wall time."""
    with open(path, newline="", encoding="utf-8") as f:
        return {r["run_id"]: {k: v for k, v in r.items() if k != "wall_time_s"}
                for r in csv.DictReader(f)}


def _clean(sweep, folder: Path, skip=()) -> dict:
    """The rows of a clean run of the sweep, made in this process (written and read back
    as the sweep writes them), the cases whose airspeed is in ``skip`` left out."""
    rows = [run_case(sweep, c, reuse=False) for c in sweep.cases()
            if c["airspeed_mps"][0] not in skip]
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.csv").write_bytes(csv_text(columns(sweep), rows, header=True))
    return _table(folder / "summary.csv")


def _cli(argv, tmpdir: Path, timeout: float = 300, **popen) -> subprocess.CompletedProcess:
    """`cruisefmu ARGV` in a child process whose TMPDIR is ``tmpdir``."""
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    return subprocess.run([sys.executable, "-m", "cruisefmu", *map(str, argv)],
                          capture_output=True, text=True, env=env, timeout=timeout, **popen)


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# ------------------------------------------------------------------ a run that crashes
def test_a_run_that_kills_its_worker_is_crashed_the_rest_equals_a_clean_run_tmpdir_empty(
        world, tmp_path, dask_client):
    """One case per task, from the command line: the crashing run kills 2 workers
    (--crash-retries 1), then its child process; it is recorded crashed with the signal and
    the worker, every other row equals a clean run, and the sweep's TMPDIR is left empty
    (the killed workers' unpacked FMUs included). --retry-failed runs that one again, and
    only it."""
    path = _sweep_file(world, "crash_single", SPEEDS)
    tmp, out = tmp_path / "tmp", tmp_path / "out"
    tmp.mkdir()
    proc = _cli(["sweep", path, "--out", out, "--quiet", "--batch", "1", "--crash-retries", "1"],
                tmp)
    line = _one_line(proc.stderr)
    assert proc.returncode == 1 and "1 crashed (killed their worker)" in line, proc.stderr
    assert "5 completed, 0 failed, 1 crashed, 0 terminated; 6 run now" in proc.stdout
    rows = _table(out / "summary.csv")
    crashed = {i: r for i, r in rows.items() if r["status"] == "crashed"}
    assert [float(r["airspeed_mps"]) for r in crashed.values()] == [CRASH_AIRSPEED_MPS]
    message = next(iter(crashed.values()))["message"]
    assert "killed the worker process it ran in 2 time(s) (the last tcp://127.0.0.1:" in message
    assert "was killed by signal 11 (SIGSEGV): Fatal Python error: Segmentation fault" in message
    sweep = load_sweep(path)
    clean = _clean(sweep, tmp_path / "clean", skip=(CRASH_AIRSPEED_MPS,))
    assert {i: r for i, r in rows.items() if i not in crashed} == clean
    assert sorted(os.listdir(tmp)) == []

    again = run_sweep(sweep, out, dask_client, progress=False, retry_failed=True, batch=1,
                      crash_retries=0)
    assert again["ran"] == 1 and again["retried"] == 1 and again["crashed"] == 1
    retried = _table(out / "summary.csv")
    assert {i: r for i, r in retried.items() if i not in crashed} == clean
    assert [r["status"] for i, r in retried.items() if i in crashed] == ["crashed"]


def test_a_batch_with_a_crashing_run_is_split_and_every_other_row_equals_a_clean_run(
        world, tmp_path, dask_client):
    path = _sweep_file(world, "crash_batched", SPEEDS)
    sweep = load_sweep(path)
    counts = run_sweep(sweep, tmp_path / "out", dask_client, progress=False, batch=3,
                       crash_retries=0)
    # the crashing batch is split; the other batch is split too when the scheduler had it
    # queued on the worker that died (Dask counts a worker's death against every task it was
    # processing): which one depends on timing
    assert counts["cases_per_task"] == 3 and counts["crash_splits"] in (1, 2)
    assert counts["completed"] == 5 and counts["crashed"] == 1 and counts["ran"] == 6
    rows = _table(tmp_path / "out" / "summary.csv")
    crashed = [i for i, r in rows.items() if r["status"] == "crashed"]
    assert len(crashed) == 1 and "SIGSEGV" in rows[crashed[0]]["message"]
    clean = _clean(sweep, tmp_path / "clean", skip=(CRASH_AIRSPEED_MPS,))
    assert {i: r for i, r in rows.items() if i not in crashed} == clean


# ------------------------------------------------------------------ the scheduler lost
def _wait_for_rows(summary: Path, proc: subprocess.Popen, n: int) -> None:
    wait_for_file(summary, proc)
    end = time.monotonic() + 120
    while len(summary.read_bytes().splitlines()) < n + 1:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end
        time.sleep(0.01)


def _start_sweep(argv, tmpdir: Path) -> subprocess.Popen:
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    return subprocess.Popen([sys.executable, "-m", "cruisefmu", *map(str, argv)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=default_signals)


LOST_SPEEDS = [50.0, 51.0, 52.0, 53.0, 54.0, 55.0]


def test_a_scheduler_killed_mid_sweep_is_one_line_exit_1_and_the_resume_completes(
        world, tmp_path):
    path = _sweep_file(world, "lost", LOST_SPEEDS, stop_s=3.0, engine="EngineSimple",
                       scenario="velocity_step.toml")
    out, tmp = tmp_path / "out", tmp_path / "tmp"
    tmp.mkdir()
    procs: list = []
    with dask_processes(tmp_path, workers=2, processes=procs) as address:
        sweep = _start_sweep(["sweep", path, "--scheduler", address, "--out", out, "--quiet",
                              "--batch", "1", "--reconnect-timeout", "2"], tmp)
        _wait_for_rows(out / "summary.csv", sweep, 2)
        procs[0].send_signal(signal.SIGKILL)
        started = time.monotonic()
        _, err = sweep.communicate(timeout=120)
    line = _one_line(err)
    assert sweep.returncode == 1 and time.monotonic() - started < 30, err
    assert f"the scheduler at {address} was lost" in line and "--reconnect-timeout" in line
    kept = len(_table(out / "summary.csv"))
    assert 2 <= kept < len(LOST_SPEEDS) and f"their rows kept in {out / 'summary.csv'}" in line
    with dask_processes(tmp_path, workers=2) as address:
        resumed = _cli(["sweep", path, "--scheduler", address, "--out", out, "--quiet"], tmp)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{len(LOST_SPEEDS) - kept} run now, {kept} already done" in resumed.stdout
    assert _table(out / "summary.csv") == _clean(load_sweep(path), tmp_path / "clean")
    assert sorted(os.listdir(tmp)) == []


@pytest.mark.slow
def test_a_scheduler_back_within_the_reconnect_timeout_finishes_the_sweep(world, tmp_path):
    """The scheduler and its workers killed and started again on the same port: the sweep
    waits, submits the unfinished runs again, and ends with every row, exit 0."""
    path = _sweep_file(world, "back", LOST_SPEEDS, stop_s=8.0, engine="EngineSimple",
                       scenario="velocity_step.toml")
    out, port = tmp_path / "out", free_port()
    procs: list = []
    with dask_processes(tmp_path, workers=2, port=port, processes=procs) as address:
        sweep = _start_sweep(["sweep", path, "--scheduler", address, "--out", out, "--quiet",
                              "--batch", "1", "--reconnect-timeout", "60"], tmp_path)
        _wait_for_rows(out / "summary.csv", sweep, 2)
        procs[0].send_signal(signal.SIGKILL)
        procs[0].wait()
    with dask_processes(tmp_path, workers=2, port=port):
        _, err = sweep.communicate(timeout=180)
    assert sweep.returncode == 0 and "Traceback" not in err, err
    assert _table(out / "summary.csv") == _clean(load_sweep(path), tmp_path / "clean")


# ------------------------------------------------------------------ summary.csv stays whole
def test_a_summary_torn_at_random_byte_offsets_resumes_with_every_row_once(world, tmp_path,
                                                                          dask_client,
                                                                          monkeypatch):
    """A clean sweep's summary cut at 20 seeded byte offsets (as a writer killed there
    leaves it): each resume drops the torn row with one note and gives every row once,
    equal to the clean run. (The figures, a second of each resume, are left out.)"""
    from cruisefmu.studies.sweep import executor
    monkeypatch.setattr(executor, "write_plots", lambda sweep, out_dir: [])
    sweep = load_sweep(_sweep_file(world, "torn", [50.0, 53.0, 59.0, 61.0], stop_s=0.2,
                                   engine="EngineSimple"))
    clean_dir = tmp_path / "clean"
    run_sweep(sweep, clean_dir, dask_client, progress=False, batch=1)
    data = (clean_dir / "summary.csv").read_bytes()
    clean = _table(clean_dir / "summary.csv")
    rng = random.Random(31)
    for k, offset in enumerate(sorted(rng.sample(range(1, len(data)), TORN_OFFSETS))):
        out = tmp_path / f"cut{k}"
        out.mkdir()
        (out / "summary.csv").write_bytes(data[:offset])
        notes = []
        counts = run_sweep(sweep, out, dask_client, progress=False, batch=1, on_note=notes.append)
        text = (out / "summary.csv").read_text()
        assert _table(out / "summary.csv") == clean, (offset, text)
        assert len(text.splitlines()) == len(clean) + 1
        whole = data[:offset].count(b"\n") - 1   # rows before the cut (the header apart)
        assert counts["ran"] == len(clean) - max(0, whole), offset
        torn = not data[:offset].endswith(b"\n")
        assert len(notes) == torn and all("cut short" in n and "made again" in n or
                                          "header" in n for n in notes), notes


def test_a_summary_write_that_fails_is_cut_back_to_its_last_whole_row(tmp_path, monkeypatch):
    path = tmp_path / "summary.csv"
    cols = ["run_id", "status", "message"]
    rows = [{"run_id": f"{k:012x}", "status": "completed", "message": "a\nb"} for k in range(3)]
    with Rows(path, cols) as writer:
        writer.extend(rows[:2])
        whole = path.read_bytes()
        write = os.write

        def half_then_full(fd, data):
            write(fd, bytes(data)[:len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        monkeypatch.setattr(summary_file.os, "write", half_then_full)
        with pytest.raises(OutputError) as err:
            writer.extend(rows[2:])
    assert str(path) in str(err.value) and "No space left on device" in str(err.value)
    assert path.read_bytes() == whole and whole.count(b"\n") == 3   # header, two rows
    assert "a\\nb" in whole.decode()   # a newline in a value stays inside its row


# ------------------------------------------------------------------ not a Dask scheduler
class _Ignored(BaseHTTPRequestHandler):
    def do_GET(self):  # noqa: N802 - http.server's name
        self.send_response(200)
        self.end_headers()

    def log_message(self, *args):
        pass


def _banner_listener():
    """A listener that greets every connection with an SSH banner (and stays open)."""
    server = socket.create_server(("127.0.0.1", 0))
    held = []

    def serve():
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            conn.sendall(b"SSH-2.0-OpenSSH_9.6\r\n")
            held.append(conn)
    threading.Thread(target=serve, daemon=True).start()
    return server


@pytest.mark.parametrize("kind", ["http", "banner"])
def test_a_port_that_answers_but_is_not_dask_is_one_line_within_the_connect_timeout(
        world, tmp_path, capsys, kind):
    if kind == "http":
        server = ThreadingHTTPServer(("127.0.0.1", 0), _Ignored)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        port, stop = server.server_address[1], server.shutdown
    else:
        server = _banner_listener()
        port, stop = server.getsockname()[1], server.close
    path = _sweep_file(world, f"fake_{kind}", [50.0], engine="EngineSimple")
    address = f"tcp://127.0.0.1:{port}"
    try:
        started = time.monotonic()
        status = main(["sweep", str(path), "--scheduler", address, "--connect-timeout", "3",
                       "--out", str(tmp_path / "out"), "--quiet"])
        elapsed = time.monotonic() - started
    finally:
        stop()
    line = _one_line(capsys.readouterr().err)
    assert status == 2 and elapsed < 3 + 2, elapsed
    assert f"no Dask scheduler answered at {address} within 3 s" in line
    assert not (tmp_path / "out" / "summary.csv").exists()


# ------------------------------------------------------------------ one sweep per folder
def test_a_second_sweep_into_the_same_folder_refuses_as_a_second_run_does(world, tmp_path,
                                                                          capsys):
    path = _sweep_file(world, "locked", LOST_SPEEDS, stop_s=30.0, engine="EngineSimple",
                       scenario="velocity_step.toml")
    out = tmp_path / "out"
    first = _start_sweep(["sweep", path, "--out", out, "--quiet", "--workers", "1",
                          "--batch", "1"], tmp_path)
    try:
        wait_for_file(out / "summary.csv", first, timeout_s=180)
        status = main(["sweep", str(path), "--out", str(out), "--quiet"])
        line = _one_line(capsys.readouterr().err)
        assert status == 2 and f"--out {out}: another run is writing into this folder " \
            f"(process {first.pid})" in line, line
    finally:
        first.send_signal(signal.SIGINT)
        _, err = first.communicate(timeout=120)
    assert first.returncode == 130 and "interrupted by SIGINT" in err, err
    rows = _table(out / "summary.csv")   # only the first sweep's rows, each once
    assert len(rows) == len((out / "summary.csv").read_text().splitlines()) - 1


def test_a_sweep_with_nothing_left_to_do_starts_no_cluster_and_imports_no_dask(
        world, tmp_path, dask_client):
    path = _sweep_file(world, "done", [50.0, 53.0], stop_s=0.5, engine="EngineSimple")
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out, dask_client, progress=False)
    figure = out / "summary_airspeed_mps.png"
    drawn = figure.stat().st_mtime_ns
    code = ("import sys; from cruisefmu.cli import main; status = main(sys.argv[1:]); "
            "print('dask imported' if 'distributed' in sys.modules else 'no dask'); "
            "sys.exit(status)")
    proc = subprocess.run([sys.executable, "-c", code, "sweep", str(path), "--out", str(out),
                           "--quiet"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "0 run now, 2 already done" in proc.stdout and "no dask" in proc.stdout
    assert figure.stat().st_mtime_ns == drawn   # the figure was current: not drawn again
