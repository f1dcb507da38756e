"""The error types cruisefmu raises on purpose, under one public base.

``CruisefmuError`` is the base; ``UserError`` is bad input (a file, key, argument,
variable or value) with a one-line message, exit status 2 on the command line, and its
``OutputError`` an output file or folder that cannot be written (in the way, no
permission, disk full);
``cruisefmu.cosim.instance.SimulationError`` (and its ``FmuCallError``) is a run that
failed in an FMU; ``ClusterError`` a sweep whose Dask cluster failed under it (the
scheduler lost, no worker left), the rows finished so far kept (exit status 1).
``os_reason`` words a file-system failure for those one-line messages.
"""


class CruisefmuError(Exception):
    """Base of every error cruisefmu raises on purpose."""


class UserError(CruisefmuError, ValueError):
    """Bad input from the user (file, key, argument, variable or value); message is one line.

    A file name, key or value quoted in the message may hold a newline or another
    control character; such characters are shown escaped (``\\n``), so the message
    stays one line whatever the input."""

    def __init__(self, message: str = ""):
        super().__init__("".join(c if c.isprintable() else repr(c)[1:-1] for c in str(message)))


class OutputError(UserError):
    """An output file or folder that cannot be written (a folder in the way, no permission,
    disk full, another run writing there); the message names the path and the cause."""


class ClusterError(CruisefmuError):
    """A sweep's cluster failed under it (the scheduler lost and not back in time, no
    worker left): one line naming the address and the rows kept; the same sweep again
    resumes."""


def os_reason(exc: OSError) -> str:
    """Why a file-system call failed, for a one-line message: ``No space left on device``
    (the text without the errno and path that ``str(exc)`` adds)."""
    return exc.strerror or str(exc) or type(exc).__name__
