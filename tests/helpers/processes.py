"""Waiting on a command started in a child process (``subprocess.Popen``)."""
from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path


def default_signals() -> None:
    """``preexec_fn`` of a child that a test interrupts: SIGINT as a terminal's foreground
    program has it. A shell ignores SIGINT in its background jobs (``make test &``, a CI
    runner's), the ignored signal is inherited, and cruisefmu leaves an ignored signal
    ignored, so without this the child would run to its end."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def wait_for_file(path: Path, proc: subprocess.Popen, timeout_s: float = 120.0) -> float:
    """Wait until ``path`` exists (e.g. a run's run.json: the run has started); returns the
    time it appeared (``time.monotonic``). AssertionError, with the process's output, when
    the process ends first or after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while not path.exists():
        if proc.poll() is not None:
            raise AssertionError(f"ended before {path} appeared: {proc.communicate()}")
        if time.monotonic() > end:
            raise AssertionError(f"no {path} after {timeout_s:g} s")
        time.sleep(0.005)
    return time.monotonic()
