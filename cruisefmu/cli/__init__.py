"""Command line of cruisefmu: ``main`` parses the arguments and runs one command.

Commands live by subject (``flight``: trim, linearize, table4; ``scenarios``: run,
compare, export-ssp, inspect; ``studies``: design, paper, sweep; ``tools``: build,
env), each a thin layer over the Python API or the study it names. Bad input exits 2
with one line naming the cause; no traceback.
"""
from __future__ import annotations

import gc
import sys

from ..errors import UserError
from .parser import build_parser


def _user_errors() -> tuple:
    """The exception types that mean bad input (the model's own are imported only
    when an error is being reported, so the CLI starts without numpy)."""
    from components.atmosphere import AtmosphereRangeError
    from components.engines import EngineInputError
    return (UserError, AtmosphereRangeError, EngineInputError)


def main(argv=None) -> int:
    """Run one command; ``argv`` None means this process is the command (its arguments
    are ``sys.argv``, and it exits when main returns)."""
    parser = build_parser()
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
    except KeyboardInterrupt:
        print(f"cruisefmu {args.command}: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # a file system failure while writing (disk full, removed folder)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"cruisefmu {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        if not isinstance(exc, _user_errors()):
            raise
        print(f"cruisefmu {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return status or 0
