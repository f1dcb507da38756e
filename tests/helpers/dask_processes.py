"""A real Dask cluster of processes on 127.0.0.1 for the sweep tests: `dask scheduler`
and single-threaded `dask worker`s (``extra`` options given to both, e.g. TLS
certificates), their output in log files under ``logs``, stopped on exit. ``port``: the
scheduler's (default a free one); ``processes``: a list that gets the Popen objects,
the scheduler first (a test that kills one)."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def dask_processes(logs: Path, workers: int = 2, protocol: str = "tcp", extra=(),
                   port: int | None = None, processes: list | None = None):
    """Yields the scheduler's address, e.g. tcp://127.0.0.1:PORT."""
    dask = Path(sys.executable).with_name("dask")
    port = port or free_port()
    address = f"{protocol}://127.0.0.1:{port}"
    files = [open(Path(logs) / f"dask{k}.log", "a") for k in range(workers + 1)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--protocol", protocol, "--no-dashboard", *map(str, extra)],
                              stdout=files[0], stderr=subprocess.STDOUT, env=env)]
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.2)
        procs += [subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--nworkers",
                                    "1", "--no-dashboard", "--no-nanny", "--host", "127.0.0.1",
                                    *map(str, extra)], stdout=log, stderr=subprocess.STDOUT, env=env)
                  for log in files[1:]]
        if processes is not None:
            processes.extend(procs)
        yield address
    finally:
        # the workers first, then the scheduler: a worker told to stop while its scheduler
        # closes can hang in Dask's shutdown until it is killed (20 s lost per test)
        for group in (procs[1:], procs[:1]):
            for p in group:
                p.terminate()
            for p in group:
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        for f in files:
            f.close()
