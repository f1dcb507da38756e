"""Where a result comes from: the version, the commit of the checkout, file hashes, the
machine and the time. The CLI's ``--version``, ``run.json`` and the paper report take
them from here (one git look-up, one hash function)."""

from __future__ import annotations

import datetime
import hashlib
import os
import platform
import subprocess
from functools import lru_cache
from pathlib import Path

from .version import __version__

REPOSITORY_ROOT = Path(__file__).resolve().parent.parent
"""The checkout the package runs from (meaningful in an editable install)."""


def _git(*args: str, root: Path = REPOSITORY_ROOT) -> str | None:
    try:
        res = subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() if res.returncode == 0 and res.stdout.strip() else None


@lru_cache(maxsize=1)
def commit() -> str | None:
    """The checkout's commit (full hash, `` (with uncommitted changes)`` when dirty), or None
    outside a git checkout."""
    if not (REPOSITORY_ROOT / ".git").exists():
        return None
    head = _git("rev-parse", "HEAD")
    if head is None:
        return None
    dirty = _git("status", "--porcelain", "--untracked-files=no")
    return head + (" (with uncommitted changes)" if dirty else "")


def source_date_epoch(root: Path = REPOSITORY_ROOT) -> int | None:
    """The time a build records, in seconds since 1970 (as reproducible-build tools choose
    it): ``SOURCE_DATE_EPOCH`` when set; else the date of the checked-out commit when the
    checkout at ``root`` has no uncommitted change to a tracked file; else None (now).
    A ``SOURCE_DATE_EPOCH`` that is not a whole number is a one-line UserError."""
    given = os.environ.get("SOURCE_DATE_EPOCH")
    if given is not None:
        if not given.strip().isdigit():
            from .errors import UserError

            raise UserError(
                f"SOURCE_DATE_EPOCH={given!r}: expected a whole number of seconds "
                "since 1970-01-01 UTC"
            )
        return int(given)
    if not (Path(root) / ".git").exists() or _git(
        "status", "--porcelain", "--untracked-files=no", root=root
    ):
        return None
    date = _git("log", "-1", "--format=%ct", root=root)
    return int(date) if date and date.isdigit() else None


def build_time(root: Path = REPOSITORY_ROOT) -> str:
    """``source_date_epoch`` (else now) as ISO 8601 UTC to the second, ``2026-12-17T07:30:00Z``:
    the FMUs' ``generationDateAndTime``, so two builds of one commit are the same bytes."""
    epoch = source_date_epoch(root)
    if epoch is None:
        return utc_now()
    return datetime.datetime.fromtimestamp(epoch, datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def version_text() -> str:
    """``0.1.0 (commit 1a2b3c4d5e6f)``, or the bare version outside a checkout."""
    full = commit()
    if full is None:
        return __version__
    short = full[:12] + ("-dirty" if full.endswith(")") else "")
    return f"{__version__} (commit {short})"


def sha256_of(path: Path | str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def utc_now() -> str:
    """ISO 8601 time in UTC to the second, e.g. ``2026-12-17T07:30:00Z``."""
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def machine() -> str:
    """``platform.platform()``; on Linux composed from ``os.uname()`` and the C library, the
    same text without the ``uname -p`` subprocess platform.platform() starts for the
    processor name (a fifth of a second under load, in every process that writes a run's record)."""
    u = os.uname()
    if u.sysname != "Linux":
        return platform.platform()
    lib, version = platform.libc_ver()
    return f"Linux-{u.release}-{u.machine}" + (f"-with-{lib}{version}" if lib else "")


def record() -> dict:
    """Version, commit and machine for a result file."""
    return {"version": __version__, "commit": commit(), "machine": machine()}
