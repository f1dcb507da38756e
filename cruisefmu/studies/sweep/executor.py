"""``run_sweep``: every unfinished case of a sweep on Dask, each finished run's row
appended to summary.csv at once; then the plots and sweep.json.

Short runs travel several to a task (``batching.cases_per_task``): the first two cases
of each worker are tasks of their own, and their run time and what the scheduler added to
it set how many cases the later tasks carry (or ``batch`` does); rows, resume and
``retry_failed`` stay per case.

The runs go to a ``dask.distributed`` Client given by the caller (a cluster shared by
several sweeps, e.g. the tests' one per session), else to a cluster made for the call and
closed after it: a LocalCluster of worker processes (pythonfmu FMUs hold the GIL), or the
existing one at ``scheduler``. A re-run into the same folder skips the runs already there
(``retry_failed``: except the failed ones). A run's status is ``completed``, ``failed`` or
``terminated`` (an FMU ended the simulation, e.g. the airframe's ground contact).
"""
from __future__ import annotations

import csv
import json
import logging
import signal
import statistics
import time
from contextlib import contextmanager
from pathlib import Path

from dask.distributed import Client, LocalCluster, as_completed

from ...cosim.interrupts import Interrupted
from ...cosim.observers import ProgressLine
from ...errors import UserError
from .batching import TASK_COST_S, batches, cases_per_task
from .cases import run_case, run_cases, warm_up
from .plots import write_plots
from .spec import Sweep, case_id
from .summary import columns, compact, finished_runs, latest_rows, prepare_output, status_counts

DEFAULT_CONNECT_TIMEOUT_S = 10.0


def connect(scheduler: str, timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S, security=None):
    """A Client of the cluster at ``scheduler`` with at least one worker, or a one-line
    UserError after ``timeout_s`` (no scheduler answering, a TLS handshake refused, or a
    scheduler without workers). ``security``: a ``distributed.security.Security`` for a
    tls:// scheduler (``security.cluster_security``), None for Dask's configured default."""
    try:
        client = Client(scheduler, timeout=timeout_s, security=security)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        cause = " ".join(str(exc).split()) or type(exc).__name__
        if any(word in cause for word in ("SSL", "TLS", "certificate")):
            raise UserError(f"--scheduler {scheduler}: the TLS handshake failed: the cluster did "
                            f"not accept this client's certificate, or its own is not signed by "
                            f"--tls-ca-file ({cause})") from None
        if scheduler.startswith("tcp://") and "reset by peer" in cause:
            cause += ("; a TLS scheduler closes plain tcp:// connections: try tls:// with the "
                      "certificate options")
        raise UserError(f"--scheduler {scheduler}: no Dask scheduler answered within "
                        f"{timeout_s:g} s (--connect-timeout): {cause}") from None
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except (OSError, TimeoutError):
        client.close()
        raise UserError(f"--scheduler {scheduler}: the scheduler has no workers after "
                        f"{timeout_s:g} s (start some with `dask worker {scheduler}`)") from None
    return client


@contextmanager
def local_client(workers: int):
    """A Client of a new LocalCluster of ``workers`` single-threaded worker processes (its
    dashboard on a free local port), all closed on exit."""
    # silence_logs: the workers' own warnings (e.g. a task cancelled when Ctrl-C closes the
    # cluster under a running run) would read as failures; their errors still show
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    try:
        with Client(cluster) as client:
            client.wait_for_workers(workers)
            yield client
    finally:
        # a worker that hosted pythonfmu FMUs can take more than the nanny's 4 s to exit
        # (the interpreter's finalization); the nanny then kills it, as intended, with a
        # warning that would read as a failure of the sweep
        nanny = logging.getLogger("distributed.nanny")
        level = nanny.level
        nanny.setLevel(logging.ERROR)
        try:
            cluster.close()
        finally:
            nanny.setLevel(level)


@contextmanager
def _cluster_for(client, workers: int, scheduler: str | None, connect_timeout_s: float,
                 security=None):
    """The given client (left open), else one of the scheduler's or of a new local cluster."""
    if client is not None:
        yield client
    elif scheduler:
        made = connect(scheduler, connect_timeout_s, security)
        try:
            yield made
        finally:
            made.close()
    else:
        with local_client(workers) as made:
            yield made


def run_sweep(sweep: Sweep, out_dir: Path | str, client=None, workers: int = 2,
              scheduler: str | None = None, progress: bool = True, retry_failed: bool = False,
              connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S, security=None,
              batch: int | None = None) -> dict:
    """Run every unfinished case (and the failed ones again with ``retry_failed``) on
    ``client`` (a dask.distributed Client, left open), or without one on a cluster made for
    the runs, none when no run is left: the scheduler at ``scheduler`` (through ``security``,
    a ``distributed.security.Security``, for tls://), else a LocalCluster of ``workers``
    processes. ``batch``: cases per task (default: chosen from the first runs' time).
    Returns counts: ``total``, ``skipped``, ``ran`` in this call, ``cases_per_task``, and
    over the whole summary (runs of earlier calls included) ``completed``, ``failed``,
    ``terminated``."""
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int) or batch < 1):
        raise UserError(f"batch={batch!r}: expected a whole number of cases per task >= 1")
    out_dir = Path(out_dir)
    summary = prepare_output(out_dir)
    cases = sweep.cases()
    done = finished_runs(summary, retry_failed)
    todo = [c for c in cases if case_id(c) not in done]
    cols = columns(sweep)
    counts = {"total": len(cases), "skipped": len(cases) - len(todo), "ran": 0,
              "retried": len(set(map(case_id, todo)) & set(latest_rows(summary)))}
    started = time.perf_counter()
    try:
        if todo:
            with _cluster_for(client, workers, scheduler, connect_timeout_s, security) as runner:
                _run_cases(runner, sweep, todo, summary, cols, counts, started, batch, progress)
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM: the finished runs are in the summary
        raise Interrupted(getattr(exc, "signum", signal.SIGINT), detail=(
            f"{counts['ran']} of {len(todo)} runs finished now, in {summary}; the same command "
            "again runs the rest")) from None
    counts["wall_time_s"] = time.perf_counter() - started
    rows = compact(summary, cols, cases)
    counts.update(status_counts(rows))
    write_plots(sweep, out_dir)
    (out_dir / "sweep.json").write_text(json.dumps(
        {"sweep": str(sweep.path), "base": str(sweep.base), "workers": workers,
         "scheduler": scheduler, "tls": security is not None, **counts}, indent=2) + "\n")
    return counts


def _run_cases(runner, sweep, todo, summary, cols, counts, started, batch, progress) -> None:
    """The runs of ``todo`` on ``runner``, each finished run's row appended to the summary
    (``_Rows``): two cases per worker first, one per task, timed, then batches."""
    runner.run(warm_up, sweep)  # every worker loads the FMUs once, before the runs
    counts["cluster_start_s"] = time.perf_counter() - started
    counts["workers"] = len(runner.scheduler_info().get("workers", {}))
    bar = ProgressLine(len(todo), sweep.name, "run") if progress else None
    try:
        with _Rows(summary, cols) as summary_rows:
            def record(rows: list) -> None:
                summary_rows.extend(rows)
                counts["ran"] += len(rows)
                if bar is not None:
                    bar.update(len(rows))

            rest, size, n = todo, batch, max(1, counts["workers"])
            if size is None:  # two cases per worker first, one per task, timed
                first, rest = todo[:2 * n], todo[2 * n:]
                times, wave = [], time.perf_counter()
                for future in as_completed(runner.map(run_case, [sweep] * len(first), first,
                                                      pure=False)):
                    row = future.result()
                    record([row])
                    times.append(row["wall_time_s"])
                # a worker's first run is slower (its caches fill): the faster half
                run_s = statistics.median(sorted(times)[:max(1, len(times) // 2)])
                # what the wave took beyond the workers' runs, per task: the scheduler's
                # and the transport's share (more than TASK_COST_S on a loaded machine)
                beyond = time.perf_counter() - wave - sum(times) / n
                cost = max(TASK_COST_S, beyond * n / len(first))
                counts["task_cost_s"] = cost
                size = cases_per_task(run_s, n, len(rest), cost)
            counts["cases_per_task"] = size
            tasks = batches(rest, size)
            for future in as_completed(runner.map(run_cases, [sweep] * len(tasks), tasks,
                                                  pure=False)):
                record(future.result())
    finally:
        if bar is not None:
            bar.close()


class _Rows:
    """summary.csv, opened for appending at the first rows (with the header if new: a sweep
    that fails before any run leaves no summary), each batch of rows flushed at once."""

    def __init__(self, summary: Path, cols: list):
        self.summary, self.cols, self.file, self.writer = summary, cols, None, None

    def extend(self, rows: list) -> None:
        if self.file is None:
            new_file = not self.summary.exists() or self.summary.stat().st_size == 0
            self.file = open(self.summary, "a", newline="", encoding="utf-8")
            self.writer = csv.DictWriter(self.file, fieldnames=self.cols, extrasaction="ignore")
            if new_file:
                self.writer.writeheader()
        self.writer.writerows(rows)
        self.file.flush()

    def __enter__(self) -> "_Rows":
        return self

    def __exit__(self, *exc) -> None:
        if self.file is not None:
            self.file.close()
