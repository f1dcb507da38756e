"""A case run alone in a child process of the worker (``run_alone``), where a crash cannot
take the worker down and its exit status is known.

A run that killed every worker Dask tried it on (``--crash-retries`` more than once,
Dask's ``allowed-failures``) is run once more this way: a run that completes here (it
was killed for another reason: a worker lost to the OS, a crash of a neighbour) gives its
row as usual; one that crashes again is recorded ``crashed`` with the signal or exit
code, the worker Dask last lost to it and the child's fatal-error line (Python's
``faulthandler`` is on in the child). The child is ``python -m
cruisefmu.studies.sweep.isolated``: the sweep and the case come pickled on its stdin, the
row goes back pickled on its stdout (anything the FMUs print goes to stderr).
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import tempfile
import time

from .cases import empty_row, run_case

FATAL_PREFIX = "Fatal Python error:"


def exit_text(returncode: int) -> str:
    """'was killed by signal 11 (SIGSEGV)' or 'exited with status 3'."""
    if returncode < 0:
        try:
            name = f" ({signal.Signals(-returncode).name})"
        except ValueError:
            name = ""
        return f"was killed by signal {-returncode}{name}"
    return f"exited with status {returncode}"


def _fatal_line(stderr: bytes) -> str:
    """The child's fatal-error line (faulthandler's), else its last line of output."""
    lines = [" ".join(x.split()) for x in stderr.decode("utf-8", "replace").splitlines()]
    lines = [x for x in lines if x]
    fatal = [x for x in lines if x.startswith(FATAL_PREFIX)]
    return (fatal or lines[-1:] or [""])[0][:300]


def run_alone(sweep, case: dict, killed: str) -> dict:
    """The case's row from a run in a child process. ``killed``: how it killed its workers
    before, in words (goes into the message of a crashed row)."""
    started = time.perf_counter()
    # the child's temporary files (its unpacked FMUs) go where this worker's go: the
    # sweep's folder, which the sweep removes even when the child cannot
    env = {**os.environ, "TMPDIR": tempfile.gettempdir()}
    proc = subprocess.run(
        [sys.executable, "-X", "faulthandler", "-m", __name__],
        input=pickle.dumps((sweep, case)),
        capture_output=True,
        env=env,
    )
    if proc.returncode == 0:
        try:
            return pickle.loads(proc.stdout)
        except Exception:
            pass
    line = _fatal_line(proc.stderr)
    return empty_row(
        sweep,
        case,
        "crashed",
        f"{killed}; run alone in a child process it "
        f"{exit_text(proc.returncode)}" + (f": {line}" if line else ""),
        time.perf_counter() - started,
    )


def main() -> None:
    """The child: one case from stdin, its row to stdout."""
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # what the FMUs or the model print must not mix with the row
    sweep, case = pickle.load(sys.stdin.buffer)
    row = run_case(sweep, case, reuse=False)
    out.write(pickle.dumps(row))
    out.flush()


if __name__ == "__main__":
    main()
