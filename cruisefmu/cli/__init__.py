"""Command line of cruisefmu: ``main`` parses the arguments and runs one command.

Commands live by subject (``flight``: trim, linearize, table4; ``scenarios``: run,
compare, export-ssp, inspect; ``studies``: design, paper, sweep; ``tools``: build,
env; ``project``: scenarios, init), each a thin layer over the Python API or the study it
names. Bad input exits 2 with one line naming the cause; no traceback. A sweep whose
cluster fails under it (the scheduler lost, no worker left) exits 1 with one line, its
rows kept. SIGINT (Ctrl-C) and SIGTERM end a command with one line and exit status 130 or
143; a run they stop ends as ``interrupted``, its rows and run.json kept
(``cruisefmu.cosim.interrupts``).
"""

from __future__ import annotations

import gc
import signal
import sys

from ..cosim import interrupts
from ..cosim.interrupts import Interrupted, raise_interrupted
from ..errors import ClusterError, UserError, os_reason


def build_parser():
    """The argument parser (``cruisefmu.cli.parser``, imported on first use)."""
    from .parser import build_parser as build

    return build()


def _user_errors() -> tuple:
    """The exception types that mean bad input (the model's own are imported only
    when an error is being reported, so the CLI starts without numpy)."""
    from cruisefmu_components.atmosphere import AtmosphereRangeError
    from cruisefmu_components.engines import EngineInputError

    return (UserError, AtmosphereRangeError, EngineInputError)


def _take_signals() -> dict:
    """SIGINT and SIGTERM raise ``Interrupted`` for the whole command (SIGTERM would end
    the process without a word); the previous handlers, to restore."""
    previous = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        try:
            current = signal.getsignal(signum)
            if current not in (signal.SIG_IGN, None):
                previous[signum] = signal.signal(signum, raise_interrupted)
        except ValueError:  # not the main thread (main() called from a thread)
            pass
    return previous


def _ignore_signals() -> None:
    """SIGINT and SIGTERM ignored: the command is ending (a second Ctrl-C must not break
    the line that says so, nor Python's finalization end the process without a word)."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        try:
            signal.signal(signum, signal.SIG_IGN)
        except ValueError:  # not the main thread
            pass


def main(argv=None) -> int:
    """Run one command; ``argv`` None means this process is the command (then SIGINT and
    SIGTERM stay ignored once it is done, until the process ends), else the signal
    handlers before are restored."""
    interrupts.forget()
    previous = _take_signals()
    try:
        return _main(argv)
    except KeyboardInterrupt as exc:  # before or after a command's own handling
        _ignore_signals()
        print(f"cruisefmu: {_interrupted(exc)}", file=sys.stderr)
        return _interrupt_status(exc)
    finally:
        interrupts.forget()  # a caller in this process runs on without them
        if argv is None:
            _ignore_signals()
        else:
            for signum, handler in previous.items():
                signal.signal(signum, handler)


def program() -> int:
    """The ``cruisefmu`` program: ``main`` on the command line's arguments. From the first
    line of cruisefmu the process runs, SIGINT and SIGTERM end it with one line (exit 130
    or 143), the imports of a command included."""
    return main()


def _interrupted(exc: BaseException) -> str:
    return str(exc) if isinstance(exc, Interrupted) else "interrupted by SIGINT"


def _interrupt_status(exc: BaseException) -> int:
    return exc.exit_status if isinstance(exc, Interrupted) else 130


def _main(argv) -> int:
    """Run one command; ``argv`` None means this process is the command (its arguments
    are ``sys.argv``, and it exits when main returns)."""
    parser = build_parser()  # imported after the signal handlers: Ctrl-C here is one line too
    args = parser.parse_args(argv)
    try:
        return _run(args)
    finally:
        if argv is None:
            # the process ends now: leave its objects to the OS instead of the garbage
            # collector's passes over every module at interpreter shutdown (a tenth of a
            # short run's process, docs/benchmarks.md); files are closed and stdout is
            # still flushed
            gc.freeze()


def _run(args) -> int:
    try:
        status = args.func(args)
    except BrokenPipeError:  # output piped into e.g. head
        sys.stderr.close()
        return 0
    except KeyboardInterrupt as exc:
        _ignore_signals()  # main restores the handlers of a caller in this process
        print(f"cruisefmu {args.command}: {_interrupted(exc)}", file=sys.stderr)
        return _interrupt_status(exc)
    except ClusterError as exc:  # a sweep's cluster failed under it: the rows are kept
        print(f"cruisefmu {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # a file system failure while writing (disk full, removed folder)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"cruisefmu {args.command}: error: {where}{os_reason(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:
        if not isinstance(exc, _user_errors()):
            raise
        print(f"cruisefmu {args.command}: error: {exc}", file=sys.stderr)
        return 2
    signum = interrupts.raised()
    if signum is not None and status != 128 + signum:  # the signal was swallowed on its way
        _ignore_signals()
        print(f"cruisefmu {args.command}: {Interrupted(signum)}", file=sys.stderr)
        return 128 + signum
    return status or 0
