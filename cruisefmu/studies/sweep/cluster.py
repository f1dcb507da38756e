"""The Dask cluster of a sweep: made (``local_client``) or reached (``connect``), and set up
for one sweep (``Session``), then left as it was found.

``connect`` bounds the whole handshake by ``--connect-timeout``: before the Client is
made, one request (the scheduler's ``identity``) goes to the address on a connection of
its own, inside one deadline, so a port that answers but is not Dask (a web server, a
service that sends a banner) is one line, not a hang or a frame of 2.8 EiB.

``Session`` gives the sweep, on every worker (those that join later included), a folder
of its own for temporary files (the FMUs its runs unpack), removed when the sweep ends
with the worker's instances (``SweepFolder``), and by the client when a worker could not
(it was killed); and it sets the scheduler's ``allowed-failures`` (how many workers a run
may kill before Dask gives up on it) for the sweep, the scheduler's own value restored
after. Dask itself is imported only when a sweep has runs to do.
"""

from __future__ import annotations

import asyncio
import logging
import os
import secrets
import shutil
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

from distributed import Client, LocalCluster
from distributed.diagnostics.plugin import WorkerPlugin

from ...errors import UserError
from .cases import close_pool

DEFAULT_CONNECT_TIMEOUT_S = 10.0
FOLDER_PREFIX = "cruisefmu-sweep-"
# what distributed logs while a sweep handles it (a lost connection, a worker killed by a
# crashing run, the client's reconnection): the sweep says it in one line instead
QUIET_LOGGERS = (
    "distributed.client",
    "distributed.core",
    "distributed.comm",
    "distributed.batched",
    "distributed.nanny",
    "distributed.scheduler",
    "distributed.worker",
    "distributed.utils_perf",
)


def _cause(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _refusal(scheduler: str, timeout_s: float, cause: str) -> UserError:
    if any(word in cause for word in ("SSL", "TLS", "certificate")):
        return UserError(
            f"--scheduler {scheduler}: the TLS handshake failed: the cluster did "
            f"not accept this client's certificate, or its own is not signed by "
            f"--tls-ca-file ({cause})"
        )
    if scheduler.startswith("tcp://") and "reset by peer" in cause:
        cause += (
            "; a TLS scheduler closes plain tcp:// connections: try tls:// with the "
            "certificate options"
        )
    return UserError(
        f"--scheduler: no Dask scheduler answered at {scheduler} within "
        f"{timeout_s:g} s (--connect-timeout): {cause}"
    )


def _identity(scheduler: str, timeout_s: float, security) -> dict:
    """The scheduler's answer to ``identity``, the connection and the handshake included
    in ``timeout_s``; raises what went wrong (TimeoutError when nothing answered)."""
    from distributed.comm import connect as open_comm
    from distributed.security import Security

    args = (security or Security()).get_connection_args("client")

    async def ask():
        comm = await open_comm(scheduler, timeout=timeout_s, **args)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    outcome: dict = {}

    def in_a_thread():  # a loop of its own: the caller's thread may run one already
        try:
            outcome["answer"] = asyncio.run(asyncio.wait_for(ask(), timeout_s))
        except BaseException as exc:
            outcome["error"] = exc

    thread = threading.Thread(target=in_a_thread, daemon=True)
    thread.start()
    thread.join(timeout_s + 1.0)
    if "error" in outcome:
        raise outcome["error"]
    if "answer" not in outcome:
        raise TimeoutError("no answer")
    return outcome["answer"]


def connect(
    scheduler: str,
    timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
    security=None,
    reconnect_timeout_s: float = 0.0,
):
    """A Client of the cluster at ``scheduler`` with at least one worker, or a one-line
    UserError after ``timeout_s`` (no scheduler answering, something else answering, a TLS
    handshake refused, or a scheduler without workers). ``security``: a
    ``distributed.security.Security`` for a tls:// scheduler
    (``security.cluster_security``), None for Dask's configured default. The client tries
    to reconnect for ``reconnect_timeout_s`` when its connection breaks."""
    try:
        answer = _identity(scheduler, timeout_s, security)
    except TimeoutError:
        raise _refusal(
            scheduler, timeout_s, "nothing that speaks Dask's protocol answered"
        ) from None
    except OSError as exc:  # refused, reset, a TLS handshake, ...
        raise _refusal(scheduler, timeout_s, _cause(exc)) from None
    except Exception as exc:
        raise _refusal(
            scheduler,
            timeout_s,
            f"something answered, but not in Dask's protocol ({type(exc).__name__})",
        ) from None
    if not isinstance(answer, dict) or answer.get("type") != "Scheduler":
        kind = answer.get("type") if isinstance(answer, dict) else type(answer).__name__
        raise _refusal(scheduler, timeout_s, f"it answered as {kind!r}, not as a scheduler")
    try:
        client = Client(scheduler, timeout=max(timeout_s, reconnect_timeout_s), security=security)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise _refusal(scheduler, timeout_s, _cause(exc)) from None
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except (OSError, TimeoutError):
        client.close()
        raise UserError(
            f"--scheduler {scheduler}: the scheduler has no workers after "
            f"{timeout_s:g} s (start some with `dask worker {scheduler}`)"
        ) from None
    return client


@contextmanager
def local_client(workers: int, local_directory: Path | str | None = None):
    """A Client of a new LocalCluster of ``workers`` single-threaded worker processes (its
    dashboard on a free local port; the scratch folders of its scheduler and workers in
    ``local_directory``, default Dask's), all closed on exit."""
    import dask

    where = {} if local_directory is None else {"temporary-directory": str(local_directory)}
    # silence_logs: the workers' own log (a task cancelled when Ctrl-C closes the cluster
    # under a running run, a heartbeat that meets the closing scheduler after a crash
    # restarted its worker) would read as failures; the sweep reports every failure itself,
    # in the rows (a task that failed on the cluster included) or in one line
    with dask.config.set(where):
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address="127.0.0.1:0",
            silence_logs=logging.CRITICAL,
        )
        try:
            with Client(cluster) as client:
                client.wait_for_workers(workers)
                yield client
        finally:
            # a worker that hosted pythonfmu FMUs can take more than the nanny's 4 s to
            # exit (the interpreter's finalization); the nanny then kills it, as intended,
            # with a warning that would read as a failure of the sweep
            with quiet(("distributed.nanny",)):
                cluster.close()


@contextmanager
def quiet(names=QUIET_LOGGERS):
    """distributed's loggers ``names`` at CRITICAL for the block."""
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def new_folder_name() -> str:
    return f"{FOLDER_PREFIX}{os.getpid()}-{secrets.token_hex(4)}"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


class SweepFolder(WorkerPlugin):
    """On a worker: its temporary files in ``<temp>/<name>/worker-<pid>`` while the sweep
    runs; at the end its kept instances freed, the folder removed, with those of workers
    of the sweep that died on this machine."""

    idempotent = False

    def __init__(self, name: str):
        self.name = name
        self.folder: Path | None = None
        self.previous: str | None = None  # tempfile.tempdir before the sweep

    def setup(self, worker=None) -> None:
        self.previous = tempfile.tempdir
        self.folder = Path(tempfile.gettempdir()) / self.name / f"worker-{os.getpid()}"
        self.folder.mkdir(parents=True, exist_ok=True)
        close_pool()  # instances of an earlier sweep, unpacked elsewhere
        tempfile.tempdir = str(self.folder)

    def teardown(self, worker=None) -> None:
        close_pool()
        tempfile.tempdir = self.previous
        if self.folder is None:
            return
        shutil.rmtree(self.folder, ignore_errors=True)
        parent = self.folder.parent
        for other in parent.glob("worker-*"):
            pid = other.name[len("worker-") :]
            if pid.isdigit() and not _pid_alive(int(pid)):
                shutil.rmtree(other, ignore_errors=True)
        try:
            parent.rmdir()
        except OSError:
            pass  # another worker of the sweep still has its folder there


def _allowed_failures(value, dask_scheduler=None):
    """On the scheduler: set ``allowed_failures`` to ``value``; returns the one before."""
    before = dask_scheduler.allowed_failures
    dask_scheduler.allowed_failures = value
    return before


class Session:
    """One sweep's settings on a cluster (``start`` again after a reconnection), undone
    by ``stop``; ``folder`` is the sweep's temporary folder on this machine, ``scheduler``
    the cluster's address for messages."""

    def __init__(
        self, client, crash_retries: int, name: str | None = None, scheduler: str = "the cluster"
    ):
        self.client, self.crash_retries, self.scheduler = client, crash_retries, scheduler
        self.name = name or new_folder_name()
        self.folder = Path(tempfile.gettempdir()) / self.name
        self.allowed_before = None
        self.notes: list[str] = []

    def start(self) -> None:
        self.client.register_plugin(SweepFolder(self.name), name=self.name)
        try:
            self.allowed_before = self.client.run_on_scheduler(
                _allowed_failures, self.crash_retries
            )
        except Exception as exc:
            self.notes.append(
                f"the scheduler's allowed-failures could not be set for the "
                f"sweep ({_cause(exc)}): its own value applies"
            )

    def connected(self) -> bool:
        return self.client.status == "running"

    def stop(self) -> None:
        """The plugin's teardown on every worker, the scheduler's allowed-failures back (the
        caller removes ``folder`` once the cluster is closed)."""
        if not self.connected():
            return
        try:
            self.client.unregister_worker_plugin(self.name)
        except Exception:
            pass
        if self.allowed_before is not None:
            try:
                self.client.run_on_scheduler(_allowed_failures, self.allowed_before)
            except Exception:
                pass


def worker_count(client) -> int:
    return len(client.scheduler_info(n_workers=-1).get("workers", {}))
