"""Output paths checked before anything runs: a folder or file that cannot be written is
one line naming the option, the path and the cause (exit status 2), not a traceback after
the work is done."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import UserError, os_reason


def writable_folder(path: str | os.PathLike[str], option: str) -> Path:
    """Create the output folder ``path`` if need be and check that a file can be written in
    it; a one-line UserError naming the option, the path and the cause otherwise."""
    folder = Path(path)
    try:
        if folder.exists() and not folder.is_dir():
            raise UserError(f"{option} {folder}: is a file, expected a folder")
        blocking = next((p for p in folder.parents if p.exists() and not p.is_dir()), None)
        if blocking is not None:
            raise UserError(f"{option} {folder}: {blocking} is a file, expected a folder")
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".cruisefmu-write-check-{os.getpid()}"
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise UserError(
            f"{option} {folder}: cannot write there: {os_reason(exc)}"
            + (f" ({exc.filename})" if exc.filename and str(exc.filename) != str(folder) else "")
        ) from None
    return folder


def writable_file(path: str | os.PathLike[str], option: str) -> Path:
    """The same for an output file: not a folder, and its folder writable."""
    target = Path(path)
    if target.is_dir():
        raise UserError(f"{option} {target}: is a folder, expected a file name")
    writable_folder(target.parent, f"{option} {target}: its folder")
    return target
