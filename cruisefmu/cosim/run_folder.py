"""One run into a folder: ``results.csv`` written as the run goes and ``run.json`` at the
start and at the end, plus the samples in memory (a ``Result``), so nothing is read back.

results.csv: ``time_s [s]`` then ``instance.variable [unit]`` per recorded variable.
run.json: scenario, resolved parameters (with the parameter file and its SHA-256) and
start values, FMU files with GUID and SHA-256 (and the file a ``--swap`` replaced),
``--set`` values, algorithm (with its options in effect) and its report (steps and what
else the algorithm counts), start and end time (UTC), version, commit, machine, wall
time, the FMUs' last log messages and status (``running``, ``completed``, ``terminated``
or ``failed`` with the message, or ``interrupted``), so a stopped run says so.

The folder is locked for the run (``folder_lock``: a second run into it refuses with one
line), files in the way are found before anything runs, and the space of the final
run.json is reserved before the run starts, so a disk that fills up during the run still
gets a final run.json, and a disk too full for it fails before the run with no ``running``
record left; every file-system failure is an ``OutputError`` naming the path.
"""

from __future__ import annotations

import errno
import json
import os
import signal
from contextlib import contextmanager
from dataclasses import asdict
from pathlib import Path

from ..errors import OutputError, os_reason
from ..provenance import commit, machine, utc_now
from ..version import __version__
from . import interrupts
from .master import Master, RunState
from .observers import CsvRecorder, MemoryRecorder, Observer, Progress, record_ports, units
from .results import Result
from .system import System

RESULTS, RECORD, LOCK = "results.csv", "run.json", ".cruisefmu.lock"
RUN_FILES = (RESULTS, RECORD, RECORD + ".part", RECORD + ".start", LOCK)  # what a run writes
_held: dict[str, list] = {}  # folder -> [open lock file, depth]: the locks this process holds


def run_record(
    system: System, state: RunState, started_utc: str | None = None, finished_utc: str | None = None
) -> dict:
    sc = system.scenario
    return {
        "cruisefmu_version": __version__,
        "commit": commit(),
        "scenario": {"name": sc.name, "file": str(sc.path), "description": sc.description},
        "status": state.status,
        "message": state.message,
        "started_utc": started_utc,
        "finished_utc": finished_utc,
        "time_reached_s": state.time_s,
        "steps": state.steps,
        "wall_time_s": state.wall_time_s,
        "algorithm": asdict(sc.algorithm)
        | {"order": list(system.order), "options": sc.algorithm.all_options},
        "algorithm_report": state.algorithm_report,
        "instances": {name: _instance_record(system, name) for name in system.fmus},
        "settings": {
            **{str(p): v for p, v in sc.settings.items()},
            **{f"initial.{k}": v for k, v in sc.initial_settings.items()},
        },
        "connections": [
            {"from": str(c.source), "to": [str(t) for t in c.targets]} for c in sc.connections
        ],
        "initialization": state.initialization,
        "start_values": state.start_values,
        "warnings": state.warnings,
        "references": [
            {
                "variable": str(r.port),
                "kind": r.kind,
                "time_s": r.time_s,
                "duration_s": r.duration_s,
                "delta": r.delta,
                "value": r.value,
            }
            for r in sc.references
        ],
        "fmu_log": state.fmu_log,
        "results": RESULTS,
        "machine": machine(),
    }


def _instance_record(system: System, name: str) -> dict:
    info, spec = system.fmus[name], system.scenario.instances[name]
    rec = {
        "fmu": str(info.path),
        "fmu_file": info.path.name,
        "guid": info.guid,
        "sha256": info.sha256,
        "model": info.description.modelName,
        "swapped_from": str(spec.original_fmu) if spec.original_fmu is not None else None,
        "parameters": system.parameters.get(name, spec.all_parameters),
        "parameter_file": None,
    }
    if spec.parameter_file is not None:
        rec["parameter_file"] = {
            "path": str(spec.parameter_file),
            "sha256": spec.parameter_file_sha256,
            "parameters": spec.file_parameters,
        }
    return rec


def _text(data: dict) -> bytes:
    return (json.dumps(data, indent=2, default=str) + "\n").encode("utf-8")


def write_json(path: Path, data: dict) -> None:
    """``data`` as JSON at ``path``, replaced atomically (a reader never sees half a file;
    a failed write leaves the old file and no ``.part``)."""
    tmp = path.with_suffix(".json.part")
    try:
        tmp.write_bytes(_text(data))
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


class RunRecord:
    """run.json: the space of the final record reserved first (``run.json.part``, filled in
    and renamed over run.json at the end, so it can be written on a disk the run has
    filled), then the record of the run starting (status ``running``). A disk too full for
    both fails in ``start``, with neither left behind: run.json is final or absent."""

    def __init__(self, folder: Path):
        self.path = folder / RECORD
        self.part = folder / (RECORD + ".part")
        self.starting = folder / (RECORD + ".start")
        self.reserved = 0

    def start(self, data: dict) -> None:
        text = _text(data)
        # the final record adds the log and start values
        self.reserved = 2 * len(text) + 16384
        try:
            with open(self.part, "wb") as f:
                f.write(b" " * self.reserved)
                f.flush()
                os.fsync(f.fileno())  # the blocks allocated now, not when the disk is full
            self.starting.write_bytes(text)
            self.starting.replace(self.path)
        except BaseException:
            self.part.unlink(missing_ok=True)
            self.starting.unlink(missing_ok=True)
            raise

    def finish(self, data: dict, reduced: dict) -> None:
        """The final record into the reserved space; if it does not fit (disk full), the
        ``reduced`` one (status, message, times, without the FMU log)."""
        for record in (data, reduced):
            text = _text(record)
            try:
                with open(self.part, "r+b" if self.part.exists() else "wb") as f:
                    f.write(text)
                    f.truncate(len(text))
                self.part.replace(self.path)
                return
            except OSError as exc:
                if exc.errno not in (errno.ENOSPC, errno.EDQUOT) or record is reduced:
                    raise


@contextmanager
def folder_lock(folder: Path, option: str = "out_dir="):
    """Hold ``folder/.cruisefmu.lock`` (an flock, released when the process ends however
    it ends): a second run into the same folder at the same time refuses with one line.
    Re-entrant within a process."""
    import fcntl

    key = str(Path(folder).resolve())
    if key in _held:
        _held[key][1] += 1
        try:
            yield
        finally:
            _held[key][1] -= 1
        return
    path = Path(folder) / LOCK
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
        f = open(path, "a+")
    except OSError as exc:
        raise OutputError(
            f"{option} {folder}: cannot write there: {os_reason(exc)} ({path})"
        ) from None
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.seek(0)
        holder = f.read().strip()
        f.close()
        raise OutputError(
            f"{option} {folder}: another run is writing into this folder"
            f"{f' (process {holder})' if holder else ''}; wait for it or choose "
            f"another folder (lock {path})"
        ) from None
    try:  # unbuffered: nothing is left to flush when the file is closed on a full disk
        os.ftruncate(f.fileno(), 0)
        os.write(f.fileno(), str(os.getpid()).encode())
    except OSError:
        pass  # the lock is held all the same
    _held[key] = [f, 1]
    try:
        yield
    finally:
        _held[key][1] -= 1
        if _held[key][1] == 0:
            del _held[key]
            try:
                f.close()  # releases the lock; the file stays (removing it would race a new run)
            except OSError:
                pass  # the lock goes with the descriptor all the same


def check_in_the_way(folder: Path, names, option: str) -> None:
    """A folder where an output file goes is refused before anything runs."""
    for name in names:
        target = folder / name
        if target.is_dir():
            raise OutputError(
                f"{option} {folder}: {target} is a folder, in the way of the run's {name}"
            )


def check_run_folder(folder: Path, option: str, also=()) -> None:
    """The same for a run folder inside ``folder``'s parent: a file where it goes is in the
    way; an earlier run's folder is not (the run replaces its results), unless a folder
    sits where one of the run's files goes (``RUN_FILES`` and ``also``)."""
    if folder.exists() and not folder.is_dir():
        raise OutputError(
            f"{option} {folder.parent}: {folder} is a file, in the way of the "
            f"run folder {folder.name}"
        )
    check_in_the_way(folder, (*RUN_FILES, *also), option)


def run_into(
    system: System,
    out_dir: Path | str,
    progress: bool = True,
    pool=None,
    option: str = "out_dir=",
    also=(),
    events=(),
) -> Result:
    """Run the checked ``system`` and record it into ``out_dir`` (created if need be);
    returns the run as a ``Result`` (its ``state`` says how it ended). ``option`` names
    the folder in messages; ``also`` are more file names the caller writes there (checked
    for folders in the way); ``events`` are the master's ``TimedEvent``s. A file that
    cannot be written raises ``OutputError`` with run.json final; SIGINT/SIGTERM end the
    run as ``interrupted`` and raise ``Interrupted`` (its ``result`` the samples so far)
    once run.json is final."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{option} {out_dir}: cannot write there: {os_reason(exc)}") from None
    check_in_the_way(out_dir, (*RUN_FILES, *also), option)
    with folder_lock(out_dir, option), interrupts.section() as section:
        master = Master(system, pool, events)
        record, started = RunRecord(out_dir), utc_now()
        try:
            record.start(run_record(system, master.state, started))
        except OSError as exc:
            raise OutputError(
                f"{option} {out_dir}: cannot write {exc.filename or record.path}: "
                f"{os_reason(exc)} (the space for run.json is reserved before "
                f"the run starts; nothing was run)"
            ) from None
        ports = record_ports(system)
        memory = MemoryRecorder()
        observers: list[Observer] = [memory]
        if progress:
            observers.append(Progress(system.scenario.algorithm.steps, system.scenario.name))
        failure = None
        try:
            observers.insert(0, CsvRecorder(out_dir / RESULTS, ports, units(system, ports)))
            master.run(observers=observers)
        except OSError as exc:
            failure = exc
            if master.state.status in ("running", "completed"):
                master.state.status = "failed"
                master.state.message = f"cannot write {exc.filename or out_dir}: {os_reason(exc)}"
        except BaseException:
            try:
                _finish(record, system, master.state, started)
            except OSError:
                pass  # the run's own exception says more
            raise
        state = master.state
        signum = interrupts.pending()
        if signum is not None and state.status == "completed":
            state.status = "interrupted"  # the signal came after the last step: the work stopped
            state.message = (
                f"interrupted by {signal.Signals(signum).name} at the end of the "
                f"run, t={state.time_s:g} s"
            )
        result = Result.of_run(system, state, memory)
        section.result, section.where = result, out_dir / RESULTS
        try:
            _finish(record, system, state, started)
        except OSError as exc:
            raise OutputError(
                f"{option} {out_dir}: cannot write {record.path}: {os_reason(exc)}"
                + (f" (and {failure.filename}: {os_reason(failure)})" if failure else "")
            ) from None
        if failure is not None:
            raise OutputError(
                f"{option} {out_dir}: cannot write {failure.filename or out_dir}: "
                f"{os_reason(failure)}; the run reached t={state.time_s:g} s, "
                f"{record.path} says failed"
            ) from None
        return result


def _finish(record: RunRecord, system: System, state: RunState, started: str) -> None:
    full = run_record(system, state, started, utc_now())
    reduced = {
        k: full[k]
        for k in (
            "cruisefmu_version",
            "commit",
            "scenario",
            "status",
            "message",
            "started_utc",
            "finished_utc",
            "time_reached_s",
            "steps",
            "wall_time_s",
            "algorithm_report",
            "results",
            "machine",
        )
    }
    record.finish(full, reduced)
