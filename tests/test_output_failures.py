"""File-system failures on the output side once the output folder itself is fine: a
folder where a result file goes, a file that cannot be written, a disk that fills up
during the run, a second run into the same folder. Each is one line with exit 2 (an
``OutputError`` in Python), and run.json is final whenever the run started."""
from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import cruisefmu
from cruisefmu.cli import main
from cruisefmu.cosim import observers
from helpers.processes import default_signals, wait_for_file
from helpers.scenario_files import copy_scenario


@pytest.fixture(scope="module")
def scenario(fmu_dir, tmp_path_factory) -> Path:
    return copy_scenario("cruise", tmp_path_factory.mktemp("sc"), fmu_dir)


def _run(capsys, *argv) -> tuple[int, str]:
    status = main([str(a) for a in argv])
    return status, capsys.readouterr().err


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _record(folder: Path) -> dict:
    return json.loads((folder / "run.json").read_text())


@pytest.mark.parametrize("name", ["results.csv", "run.json", "outputs.png"])
def test_a_folder_in_the_way_of_a_result_file_is_one_line_before_anything_runs(
        tmp_path, scenario, capsys, name):
    out = tmp_path / "out"
    (out / name).mkdir(parents=True)
    status, err = _run(capsys, "run", scenario, "--out", out, "--quiet", "--stop-time", "1")
    line = _one_line(err)
    assert status == 2 and f"--out {out}" in line and str(out / name) in line
    assert "is a folder" in line
    assert not (out / "results.csv").is_file() and not (out / "run.json").is_file()
    with pytest.raises(cruisefmu.OutputError, match=r"out_dir= .*is a folder"):
        cruisefmu.run(scenario, out, stop_time=1.0)


def _fail_writes_after(monkeypatch, rows: int, error: int):
    """results.csv writes fail once ``rows`` rows have been written (ENOSPC: the disk is
    full; EACCES: the permission taken away)."""
    write = os.write
    count = {"rows": 0}

    def failing(fd, data):
        if fd == getattr(failing, "fd", None):
            count["rows"] += bytes(data).count(b"\n")
            if count["rows"] > rows:
                raise OSError(error, os.strerror(error))
        return write(fd, data)

    real_open = os.open

    def opening(path, flags, *args):
        fd = real_open(path, flags, *args)
        if str(path).endswith("results.csv"):
            failing.fd = fd
        return fd

    monkeypatch.setattr(observers.os, "write", failing)
    monkeypatch.setattr(observers.os, "open", opening)
    monkeypatch.setattr(observers.CsvRecorder, "__init__", _flushing_every_row)


_init = observers.CsvRecorder.__init__


def _flushing_every_row(self, path, ports=None, units=None, flush_every_s=1.0):
    _init(self, path, ports, units, flush_every_s=-1.0)


@pytest.mark.parametrize("error, cause", [(errno.ENOSPC, "No space left on device"),
                                          (errno.EACCES, "Permission denied")])
def test_a_write_that_fails_during_the_run_is_one_line_and_run_json_is_final(
        tmp_path, scenario, capsys, monkeypatch, error, cause):
    out = tmp_path / "out"
    _fail_writes_after(monkeypatch, 50, error)
    status, err = _run(capsys, "run", scenario, "--out", out, "--quiet", "--stop-time", "2")
    line = _one_line(err)
    assert status == 2 and str(out / "results.csv") in line and cause in line
    record = _record(out)
    assert record["status"] == "failed" and cause in record["message"]
    assert record["finished_utc"] is not None
    text = (out / "results.csv").read_text()
    assert text.endswith("\n") and text.count("\n") == 50  # whole rows only: the header and 49


def test_a_write_that_fails_in_the_api_raises_output_error(tmp_path, scenario, monkeypatch):
    _fail_writes_after(monkeypatch, 20, errno.ENOSPC)
    with pytest.raises(cruisefmu.OutputError, match="No space left on device"):
        cruisefmu.run(scenario, tmp_path / "out", stop_time=2.0)
    assert _record(tmp_path / "out")["status"] == "failed"


def test_a_disk_that_fills_up_during_the_run_leaves_run_json_final(tmp_path, scenario):
    """A real full disk: a 64 KiB tmpfs in a private mount namespace (root only)."""
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        pytest.skip("needs root and unshare to mount a small tmpfs")
    disk = tmp_path / "disk"
    disk.mkdir()
    out = disk / "out"
    script = (f"mount -t tmpfs -o size=64k tmpfs {disk} || exit 77; "
              f"{sys.executable} -m cruisefmu run {scenario} --out {out} --quiet --no-plots "
              f"--stop-time 10; status=$?; cat {out}/run.json; "
              f"tail -c 2 {out}/results.csv | od -An -c; exit $status")
    proc = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True,
                          timeout=300)
    if proc.returncode == 77:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.strip()}")
    line = _one_line(proc.stderr)
    assert proc.returncode == 2 and "No space left on device" in line, proc.stderr
    record = json.loads(proc.stdout[:proc.stdout.rindex("}") + 1])
    assert record["status"] == "failed" and "No space left on device" in record["message"]
    assert record["finished_utc"] is not None
    assert proc.stdout.split()[-2:] == ["\\r", "\\n"]  # results.csv ends with a whole row


def _on_a_16k_disk(tmp_path, command: str) -> tuple[subprocess.CompletedProcess, Path]:
    """``command`` (a shell command line using DISK) run with a 16 kB tmpfs mounted at DISK
    in a private mount namespace (root only; a skip where mount is not allowed); its
    stdout ends with the files left in DISK (``find``)."""
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        pytest.skip("needs root and unshare to mount a small tmpfs")
    disk = tmp_path / "disk"
    disk.mkdir()
    script = (f"mount -t tmpfs -o size=16k tmpfs {disk} || exit 77; "
              f"{command.replace('DISK', str(disk))}; status=$?; cd {disk}; "
              "[ -f out/summary.csv ] && tail -c 2 out/summary.csv | od -An -c; "
              "find . -type f | sort; exit $status")
    proc = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True,
                          timeout=300)
    if proc.returncode == 77:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.strip()}")
    return proc, disk


def test_a_disk_too_full_for_run_json_fails_before_the_run_with_no_running_record(tmp_path,
                                                                                scenario):
    """A 16 kB tmpfs as --out: the space of the final run.json does not fit, so the run
    does not start: one line naming run.json, exit 2, and no run.json (no ``running``
    record), run.json.part or results.csv left."""
    proc, disk = _on_a_16k_disk(tmp_path, f"{sys.executable} -m cruisefmu run {scenario} "
                                          f"--out DISK/out --quiet --no-plots --stop-time 10")
    line = _one_line(proc.stderr)
    assert proc.returncode == 2 and f"cannot write {disk / 'out' / 'run.json'}" in line, line
    assert "No space left on device" in line and "nothing was run" in line
    assert proc.stdout.split() == ["./out/.cruisefmu.lock"]   # the folder's lock only


@pytest.mark.parametrize("command", ["sweep", "export-fmu", "export-ssp"])
def test_a_full_disk_names_the_file_it_could_not_write(tmp_path, scenario, command):
    """The other writers on the 16 kB tmpfs: one line naming the file and the cause, exit
    2, no .part file left; a sweep's summary keeps whole rows only."""
    if command == "sweep":
        sweep = tmp_path / "s.toml"
        sweep.write_text(f'base = "{scenario}"\nstop_time_s = 0.2\n[[axes]]\n'
                         'target = "trim.airspeed_mps"\ngrid = { start = 50.0, stop = 60.0, '
                         'num = 60 }\n')
        argv, target = f"sweep {sweep} --out DISK/out --quiet --batch 1", "DISK/out/summary.csv"
    else:
        suffix = {"export-fmu": "fmu", "export-ssp": "ssp"}[command]
        argv = f"{command} {scenario} DISK/cruise.{suffix}"
        target = f"DISK/cruise.{suffix}.part"
    proc, disk = _on_a_16k_disk(tmp_path, f"{sys.executable} -m cruisefmu {argv} >/dev/null")
    line = _one_line(proc.stderr)
    assert proc.returncode == 2, proc.stderr
    assert f"cannot write {target.replace('DISK', str(disk))}: No space left on device" in line
    left = proc.stdout.split()
    assert not any(name.endswith(".part") for name in left), left
    if command == "sweep":   # rows were written, and the file ends with a whole one
        assert "./out/summary.csv" in left and left[:2] == ["\\r", "\\n"], left


def test_a_second_run_into_the_same_folder_refuses_naming_it(tmp_path, scenario, capsys):
    out = tmp_path / "out"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from pathlib import Path; "
         "from cruisefmu.cosim.run_folder import folder_lock\n"
         "with folder_lock(Path(sys.argv[1])):\n    print('held', flush=True); time.sleep(120)",
         str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        status, err = _run(capsys, "run", scenario, "--out", out, "--quiet", "--stop-time", "1")
        line = _one_line(err)
        assert status == 2 and f"--out {out}" in line and "another run is writing" in line
        assert f"process {holder.pid}" in line
        assert not (out / "run.json").exists()
        with pytest.raises(cruisefmu.OutputError, match="another run is writing"):
            cruisefmu.run(scenario, out, stop_time=1.0)
    finally:
        holder.kill()
        holder.wait()
    status, err = _run(capsys, "run", scenario, "--out", out, "--quiet", "--stop-time", "1")
    assert status == 0, err  # the lock goes with the process that held it


def test_two_runs_started_at_once_into_one_folder_one_refuses(tmp_path, scenario):
    """The first run is long (3000 s of flight) and is stopped with SIGINT once the second has
    refused: the refusal does not depend on how fast the first run would have ended."""
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "cruisefmu", "run", str(scenario), "--out", str(out), "--quiet",
            "--no-plots", "--stop-time", "3000"]
    first = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True, preexec_fn=default_signals)
    wait_for_file(out / "run.json", first)
    second = subprocess.run(argv[:-1] + ["3"], stderr=subprocess.PIPE, text=True, timeout=300)
    first.send_signal(signal.SIGINT)
    first.communicate(timeout=300)
    assert second.returncode == 2 and "another run is writing" in second.stderr
    assert first.returncode == 130
    assert _record(out)["status"] == "interrupted"  # the first run's own record, not the second's
