"""``run_sweep``: every unfinished case of a sweep on Dask, each finished run's row
appended to summary.csv at once; then the plots and sweep.json.

Short runs travel several to a task (``batching.cases_per_task``): the first two cases
of each worker are tasks of their own, and their run time and what the scheduler added to
it set how many cases the later tasks carry (or ``batch`` does); rows, resume and
``retry_failed`` stay per case.

The runs go to a ``dask.distributed`` Client given by the caller (a cluster shared by
several sweeps, e.g. the tests' one per session), else to a cluster made for the call and
closed after it: a LocalCluster of worker processes (pythonfmu FMUs hold the GIL), or the
existing one at ``scheduler`` (``cluster``). A re-run into the same folder skips the runs
already there (``retry_failed``: except the failed and crashed ones); the folder is locked
for the sweep, as ``run`` locks its own (a second sweep into it refuses in one line).

A run's status is ``completed``, ``failed``, ``terminated`` (an FMU ended the simulation,
e.g. the airframe's ground contact) or ``crashed``: it killed the worker process it ran
in on ``crash_retries`` + 1 workers (Dask's ``allowed-failures``), and again alone in a
child process (``isolated``); a task of several cases that killed its workers is split
into one task per case first, so a crash costs no other run its row. A lost scheduler, or
a cluster left without workers, is waited for ``reconnect_timeout_s`` (the unfinished
runs are then submitted again) and is then a one-line ``ClusterError``, the rows kept.
"""

from __future__ import annotations

import math
import signal
import statistics
import time
from concurrent.futures import CancelledError  # what distributed raises for a lost future
from contextlib import AbstractContextManager, contextmanager, nullcontext
from pathlib import Path
from typing import Any

from ...cosim import interrupts
from ...cosim.interrupts import Interrupted
from ...cosim.observers import ProgressLine
from ...cosim.run_folder import folder_lock, write_json
from ...errors import ClusterError, OutputError, UserError, os_reason
from .batching import TASK_COST_S, batches, cases_per_task
from .plots import plot_paths, write_plots
from .spec import Sweep, case_id
from .summary import (
    Rows,
    columns,
    compact,
    drop_torn_row,
    finished_runs,
    latest_rows,
    prepare_output,
    status_counts,
)

DEFAULT_CONNECT_TIMEOUT_S = 10.0
CRASH_RETRIES = 2  # a run that kills its worker is tried on 3 workers, then alone
RECONNECT_TIMEOUT_S = 10.0
POLL_S = 0.5  # how often a waiting sweep looks at its cluster


def _whole(value, name: str, low: int = 0) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise UserError(f"{name}={value!r}: expected a whole number >= {low}")


def run_sweep(
    sweep: Sweep,
    out_dir: Path | str,
    client=None,
    workers: int = 2,
    scheduler: str | None = None,
    progress: bool = True,
    retry_failed: bool = False,
    connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
    security=None,
    batch: int | None = None,
    crash_retries: int = CRASH_RETRIES,
    reconnect_timeout_s: float = RECONNECT_TIMEOUT_S,
    on_note=None,
) -> dict:
    """Run every unfinished case (and the failed and crashed ones again with
    ``retry_failed``) on ``client`` (a dask.distributed Client, left open), or without one
    on a cluster made for the runs, none when no run is left: the scheduler at
    ``scheduler`` (through ``security``, a ``distributed.security.Security``, for tls://),
    else a LocalCluster of ``workers`` processes. ``batch``: cases per task (default:
    chosen from the first runs' time). ``crash_retries``: how many more workers a run that
    killed its worker is tried on. ``reconnect_timeout_s``: how long a lost scheduler, or a
    cluster without workers, is waited for. ``on_note(line)``: told what the sweep assumed
    (a torn last row dropped). Returns counts: ``total``, ``skipped``, ``ran`` in this call,
    ``cases_per_task``, ``notes``, and over the whole summary (runs of earlier calls
    included) ``completed``, ``failed``, ``terminated``, ``crashed``."""
    if batch is not None:
        _whole(batch, "batch", 1)
    _whole(crash_retries, "crash_retries")
    if not (
        isinstance(reconnect_timeout_s, (int, float))
        and reconnect_timeout_s >= 0
        and math.isfinite(reconnect_timeout_s)
    ):
        raise UserError(
            f"reconnect_timeout_s={reconnect_timeout_s!r}: expected a number of seconds >= 0"
        )
    out_dir = Path(out_dir)
    summary = prepare_output(out_dir)
    notes = []

    def note(line: str) -> None:
        notes.append(line)
        if on_note is not None:
            on_note(line)

    with folder_lock(out_dir, "--out"):
        torn = drop_torn_row(summary)
        if torn:
            note(torn)
        cases = sweep.cases()
        done = finished_runs(summary, retry_failed)
        todo = [c for c in cases if case_id(c) not in done]
        cols = columns(sweep)
        counts = {
            "total": len(cases),
            "skipped": len(cases) - len(todo),
            "ran": 0,
            "retried": len(set(map(case_id, todo)) & set(latest_rows(summary))),
            "notes": notes,
        }
        started = time.perf_counter()
        try:
            if todo:
                with _cluster_for(
                    client,
                    workers,
                    scheduler,
                    connect_timeout_s,
                    security,
                    reconnect_timeout_s,
                    crash_retries,
                ) as session:
                    for line in session.notes:
                        note(line)
                    with interrupts.section():  # raised where it waits (_run_cases)
                        _run_cases(
                            session,
                            sweep,
                            todo,
                            summary,
                            cols,
                            counts,
                            started,
                            batch,
                            progress,
                            reconnect_timeout_s,
                            connect_timeout_s,
                        )
        except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM: the finished runs are in the summary
            raise Interrupted(
                getattr(exc, "signum", signal.SIGINT),
                detail=(
                    f"{counts['ran']} of {len(todo)} runs finished now, in {summary}; the same "
                    "command again runs the rest"
                ),
            ) from None
        except ClusterError as exc:
            raise ClusterError(
                f"{exc}; {counts['ran']} of {len(todo)} runs finished now, "
                f"their rows kept in {summary}; the same command again runs "
                "the rest"
            ) from None
        counts["wall_time_s"] = time.perf_counter() - started
        rows = compact(summary, cols, cases)
        counts.update(status_counts(rows))
        if counts["ran"] or torn or not _plots_current(sweep, out_dir):
            _writing(out_dir, lambda: write_plots(sweep, out_dir))
        record = {
            "sweep": str(sweep.path),
            "base": str(sweep.base),
            "workers": workers,
            "scheduler": scheduler,
            "tls": security is not None,
            **counts,
        }
        _writing(out_dir, lambda: write_json(out_dir / "sweep.json", record))
    return counts


def _plots_current(sweep: Sweep, out_dir: Path) -> bool:
    """Every figure of the sweep there and newer than summary.csv."""
    try:
        made = (out_dir / "summary.csv").stat().st_mtime_ns
        return all(p.stat().st_mtime_ns >= made for p in plot_paths(sweep, out_dir))
    except OSError:
        return False


def _writing(out_dir: Path, write) -> None:
    """``write()``, a file-system failure an OutputError naming the file."""
    try:
        write()
    except OSError as exc:
        raise OutputError(
            f"--out {out_dir}: cannot write {exc.filename or out_dir}: "
            f"{os_reason(exc)}; summary.csv keeps every row"
        ) from None


@contextmanager
def _cluster_for(
    client,
    workers: int,
    scheduler: str | None,
    connect_timeout_s: float,
    security,
    reconnect_timeout_s: float,
    crash_retries: int,
):
    """A ``cluster.Session`` on the given client (left open), else on a client of the
    scheduler or of a new local cluster (closed after); the sweep's temporary folder
    removed at the end, whatever the workers managed."""
    from . import cluster

    name = cluster.new_folder_name()
    folder = Path(cluster.tempfile.gettempdir()) / name
    made: AbstractContextManager[Any]  # yields the client
    if client is not None:
        made = nullcontext(client)
    elif scheduler:
        made = _closing(
            cluster.connect(scheduler, connect_timeout_s, security, reconnect_timeout_s)
        )
    else:
        made = cluster.local_client(workers, folder / "dask")
    try:
        with made as runner, cluster.quiet():
            session = cluster.Session(
                runner,
                crash_retries,
                name,
                scheduler if scheduler else getattr(runner.scheduler, "address", "the cluster"),
            )
            session.start()
            try:
                yield session
            finally:
                session.stop()
    finally:
        cluster.shutil.rmtree(folder, ignore_errors=True)


@contextmanager
def _closing(client):
    try:
        yield client
    finally:
        from .cluster import quiet

        with quiet():
            client.close()


def _run_cases(
    session,
    sweep,
    todo,
    summary,
    cols,
    counts,
    started,
    batch,
    progress,
    reconnect_timeout_s,
    connect_timeout_s,
) -> None:
    """The runs of ``todo`` on the session's cluster, each finished run's row appended to
    the summary (``Rows``): two cases per worker first, one per task, timed, then batches.
    SIGINT and SIGTERM are only recorded meanwhile and raised where the sweep waits
    (``_Tasks.finish``): raised inside one of distributed's blocking calls, a
    KeyboardInterrupt races its event loop, which then logs a traceback."""
    from .cases import warm_up

    runner = session.client
    counts["workers"] = len(runner.scheduler_info(n_workers=-1).get("workers", {}))
    if len(todo) > counts["workers"]:  # a worker with more than one run: it loads the FMUs once
        runner.run(warm_up, sweep, on_error="return")
    counts["cluster_start_s"] = time.perf_counter() - started
    bar = ProgressLine(len(todo), sweep.name, "run") if progress else None
    try:
        with Rows(summary, cols) as summary_rows:

            def record(rows: list) -> None:
                summary_rows.extend(rows)
                counts["ran"] += len(rows)
                if bar is not None:
                    bar.update(len(rows))

            tasks = _Tasks(session, sweep, record, reconnect_timeout_s, connect_timeout_s)
            rest, size, n = todo, batch, max(1, counts["workers"])
            if size is None:  # two cases per worker first, one per task, timed
                first, rest = todo[: 2 * n], todo[2 * n :]
                wave = time.perf_counter()
                for case in first:
                    tasks.submit([case])
                times = [row["wall_time_s"] for row in tasks.finish() if row["status"] != "crashed"]
                # a worker's first run is slower (its caches fill): the faster half
                run_s = (
                    statistics.median(sorted(times)[: max(1, len(times) // 2)])
                    if times
                    else float("nan")
                )
                # what the wave took beyond the workers' runs, per task: the scheduler's
                # and the transport's share (more than TASK_COST_S on a loaded machine)
                beyond = time.perf_counter() - wave - sum(times) / n
                cost = max(TASK_COST_S, beyond * n / len(first))
                counts["task_cost_s"] = cost
                size = cases_per_task(run_s, n, len(rest), cost)
            counts["cases_per_task"] = size
            for cases in batches(rest, size):
                tasks.submit(cases)
            tasks.finish()
            counts["crash_splits"] = tasks.splits
    finally:
        if bar is not None:
            bar.close()


class _Tasks:
    """The sweep's tasks on the cluster, each a list of cases, until every case has its
    row. A task whose workers died under it (Dask's ``KilledWorker``) is split into one
    task per case; a single case is run once more alone in a child process
    (``isolated.run_alone``), which gives its row, ``crashed`` if it crashes there too.
    A task that fails otherwise gives ``failed`` rows with the error. A lost connection to
    the scheduler, or no worker left, is waited for ``reconnect_timeout_s``; then the
    unfinished cases go to the cluster again, or ``ClusterError``."""

    def __init__(self, session, sweep, record, reconnect_timeout_s, connect_timeout_s):
        self.session, self.sweep, self.record = session, sweep, record
        self.reconnect_timeout_s, self.connect_timeout_s = reconnect_timeout_s, connect_timeout_s
        self.pending: dict = {}  # future -> (cases, why it runs alone or None)
        self.rows: list = []
        self.splits = 0
        self.no_workers_since = None

    def submit(self, cases: list, alone: str | None = None) -> None:
        from .cases import run_cases
        from .isolated import run_alone

        client = self.session.client
        if alone is None:
            future = client.submit(run_cases, self.sweep, cases, pure=False)
        else:
            future = client.submit(run_alone, self.sweep, cases[0], alone, pure=False)
        self.pending[future] = (cases, alone)

    def finish(self) -> list:
        """Wait for every task submitted; returns the rows they gave (also recorded)."""
        from distributed import wait

        self.rows = []
        while self.pending:
            interrupts.check()  # a signal recorded since the last poll (_run_cases)
            try:
                done, _ = wait(list(self.pending), timeout=POLL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:
                done = ()
            except CancelledError:  # the connection to the scheduler broke
                done = [f for f in self.pending if f.status != "pending"]
            for future in done:
                if future in self.pending:
                    self._settle(future)
            if not done:
                self._check_cluster()
        return self.rows

    def _give(self, rows: list) -> None:
        self.rows += rows
        self.record(rows)

    def _settle(self, future) -> None:
        from distributed.scheduler import KilledWorker

        from .cases import empty_row

        cases, alone = self.pending.pop(future)
        if future.status == "finished":
            try:
                result = future.result()
            except (OSError, CancelledError):  # its result lost with a connection or worker
                if self.session.connected():
                    self.submit(cases, alone)
                else:
                    self.pending[future] = (cases, alone)
                    self._lost()
                return
            self._give([result] if alone is not None else result)
            return
        if future.status != "error" or not self.session.connected():
            self.pending[future] = (cases, alone)  # cancelled: the connection was lost
            self._lost()  # waits for the scheduler, submits every unfinished case again
            return
        exc = future.exception()
        if isinstance(exc, KilledWorker):
            killed = (
                f"it killed the worker process it ran in {exc.allowed_failures + 1} "
                f"time(s) (the last {_address(exc)})"
            )
            if alone is not None:  # the worker running the child died too
                self._give(
                    [
                        empty_row(
                            self.sweep,
                            cases[0],
                            "crashed",
                            f"{alone}; {killed} again, alone in a child process",
                        )
                    ]
                )
            elif len(cases) > 1:
                self.splits += 1
                for case in cases:
                    self.submit([case])
            else:
                self.submit(cases, alone=killed)
            return
        message = (
            f"the task failed on the cluster: {type(exc).__name__}: {' '.join(str(exc).split())}"
        )
        self._give([empty_row(self.sweep, c, "failed", message) for c in cases])

    def _check_cluster(self) -> None:
        """Between completions: a lost scheduler, or a cluster without workers."""
        if not self.session.connected():
            self._lost()
            return
        from .cluster import worker_count

        try:
            workers = worker_count(self.session.client)
        except Exception:
            self._lost()
            return
        if workers:
            self.no_workers_since = None
            return
        now = time.monotonic()
        self.no_workers_since = self.no_workers_since or now
        if now - self.no_workers_since > self.reconnect_timeout_s:
            raise ClusterError(
                f"the cluster at {self.session.scheduler} has had no workers "
                f"for {self.reconnect_timeout_s:g} s (--reconnect-timeout)"
            )

    def _lost(self) -> None:
        """The connection to the scheduler broke: every task of it is gone. Wait for the
        client to reconnect, then set the sweep up again and resubmit the unfinished cases."""
        lost = list(self.pending.values())
        self.pending.clear()
        session = self.session
        deadline = time.monotonic() + self.reconnect_timeout_s
        while not session.connected() and time.monotonic() < deadline:
            interrupts.check()
            time.sleep(0.1)
        if not session.connected():
            raise ClusterError(
                f"the scheduler at {session.scheduler} was lost (its connection "
                f"broke and it did not answer again within "
                f"{self.reconnect_timeout_s:g} s, --reconnect-timeout)"
            )
        try:
            session.client.wait_for_workers(
                1, timeout=max(1.0, deadline - time.monotonic(), self.connect_timeout_s)
            )
            session.start()
        except Exception as exc:
            raise ClusterError(
                f"the scheduler at {session.scheduler} came back but the sweep "
                f"could not go on there ({' '.join(str(exc).split())})"
            ) from None
        for cases, alone in lost:
            self.submit(cases, alone)


def _address(exc) -> str:
    worker = getattr(exc, "last_worker", None)
    return getattr(worker, "address", None) or str(worker)
