"""DIR/summary.csv of a sweep: one row per run, appended as each run finishes (a crash or
Ctrl-C loses nothing finished); a resume reads which runs are done, and the file is compacted
to one row per run, in the sweep's order, when the sweep ends.

Every row is one line (control characters in a value are written escaped, ``\\n``), and
``Rows`` appends each batch of rows with whole-line writes: a write that fails (a full
disk) is cut back to the last whole row before the one-line error, and a writer killed
mid-row leaves at most one torn line at the end, which ``drop_torn_row`` removes at the
next start (that run is made again).
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from ...errors import OutputError, UserError, os_reason
from ...output_paths import writable_folder
from .spec import Sweep, case_id

# statuses a resume does not run again; ``--retry-failed`` runs the RETRIED ones again
FINISHED = ("completed", "failed", "terminated", "crashed")
RETRIED = ("failed", "crashed")


def columns(sweep: Sweep) -> list[str]:
    return [
        "run_id",
        *[a.name for a in sweep.axes],
        *sweep.metrics,
        "status",
        "message",
        "wall_time_s",
    ]


def latest_rows(summary: Path) -> dict:
    """run id -> the last row of it in summary.csv (a retried run appends a new row; the
    summary is compacted to one row per run when the sweep ends)."""
    if not summary.is_file():
        return {}
    try:
        with open(summary, newline="", encoding="utf-8") as f:
            return {row["run_id"]: row for row in csv.DictReader(f) if row.get("run_id")}
    except (OSError, UnicodeDecodeError, csv.Error, KeyError) as exc:
        raise UserError(
            f"{summary}: cannot read the summary of the earlier runs ({exc}); "
            "move it away or choose another --out"
        ) from None


def finished_runs(summary: Path, retry_failed: bool = False) -> set:
    """Ids of the runs a resume skips: completed, failed, crashed and terminated ones (the
    failed and crashed ones too unless ``retry_failed``)."""
    skip = [st for st in FINISHED if not (retry_failed and st in RETRIED)]
    return {rid for rid, row in latest_rows(summary).items() if row.get("status") in skip}


def status_counts(rows) -> dict:
    counts = dict.fromkeys(FINISHED, 0)
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return counts


def _one_line(value) -> str:
    """A cell's text with control characters escaped, so that every row is one line."""
    text = "" if value is None else str(value)
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def csv_text(cols: list, rows, header: bool = False) -> bytes:
    """Rows as CSV lines (``\\r\\n`` after each), the header first with ``header``."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=cols, extrasaction="ignore")
    if header:
        writer.writeheader()
    writer.writerows({k: _one_line(v) for k, v in row.items() if k in cols} for row in rows)
    return buffer.getvalue().encode("utf-8")


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


class Rows:
    """summary.csv, opened for appending at the first rows (with the header if new or
    empty: a sweep that fails before any run leaves no summary). Each batch of rows is
    written at once with unbuffered writes; if a write fails the file is cut back to its
    size before the batch and the error is an ``OutputError`` naming the file."""

    def __init__(self, summary: Path, cols: list, option: str = "--out"):
        self.summary, self.cols, self.option = summary, cols, option
        self.fd: int | None = None  # opened at the first batch

    def extend(self, rows: list) -> None:
        if not rows:
            return
        try:
            if self.fd is None:
                self.fd = os.open(self.summary, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o666)
            size = os.fstat(self.fd).st_size
        except OSError as exc:
            raise self._error(exc) from None
        data = csv_text(self.cols, rows, header=size == 0)
        try:
            _write_all(self.fd, data)
        except OSError as exc:
            try:
                os.ftruncate(self.fd, size)  # the rows before stay whole; these are lost
            except OSError:
                pass
            raise self._error(
                exc,
                f"; the summary is cut back to its last whole row, {len(rows)} run(s) not recorded",
            ) from None

    def _error(self, exc: OSError, more: str = "") -> OutputError:
        return OutputError(
            f"{self.option} {self.summary.parent}: cannot write {self.summary}: "
            f"{os_reason(exc)}{more}"
        )

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> Rows:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def drop_torn_row(summary: Path, option: str = "--out") -> str | None:
    """Cut summary.csv back to its last whole line (a sweep killed, or out of disk, in the
    middle of a row leaves half a line at the end); returns the line saying so, or None
    when the file ends with a whole row (or is not there)."""
    try:
        with open(summary, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise UserError(
            f"{summary}: cannot read the summary of the earlier runs ({os_reason(exc)})"
        ) from None
    if not data or data.endswith(b"\n"):
        return None
    keep = data.rfind(b"\n") + 1
    torn = data[keep:]
    try:
        os.truncate(summary, keep)
    except OSError as exc:
        raise OutputError(
            f"{option} {summary.parent}: cannot cut the torn last row of "
            f"{summary}: {os_reason(exc)}"
        ) from None
    if keep == 0:
        return (
            f"{summary}: its header was cut short ({len(torn)} bytes, a sweep stopped "
            "while writing it): removed; every run is made"
        )
    run_id = torn[:12].decode("ascii", "replace")
    which = (
        f"run {run_id}"
        if len(torn) > 12 and torn[12:13] == b"," and all(c in "0123456789abcdef" for c in run_id)
        else "that run"
    )
    return (
        f"{summary}: its last row was cut short ({len(torn)} bytes, a sweep stopped "
        f"while writing it): removed; {which} is made again"
    )


def compact(summary: Path, cols: list, cases: list, option: str = "--out") -> list[dict]:
    """Rewrite summary.csv with one row per run (its last), in the sweep's order, rows of
    runs no longer in the sweep after them; atomic (a crash keeps the old file), and not
    rewritten when it is so already."""
    rows = latest_rows(summary)
    order = [case_id(c) for c in cases]
    kept = [rows[i] for i in order if i in rows] + [
        r for i, r in rows.items() if i not in set(order)
    ]
    text = csv_text(cols, kept, header=True)
    try:
        same = summary.read_bytes() == text
    except OSError:
        same = False
    if not same:
        tmp = summary.with_suffix(".csv.part")
        try:
            tmp.write_bytes(text)
            tmp.replace(summary)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise OutputError(
                f"{option} {summary.parent}: cannot write {tmp}: "
                f"{os_reason(exc)}; {summary} keeps every row"
            ) from None
    return [r for r in kept if r["run_id"] in set(order)]


def prepare_output(out_dir: Path, option: str = "--out") -> Path:
    """Create the output folder and check that summary.csv can be written there: a one-line
    UserError naming the path and the cause otherwise (before any run starts). A summary
    not there yet is not created: the first finished run writes it (with its header), so a
    sweep that fails before any run (no scheduler) leaves no empty summary.csv."""
    summary = writable_folder(out_dir, option) / "summary.csv"
    if summary.is_dir():
        raise UserError(f"{option} {out_dir}: {summary} is a folder, expected the summary file")
    if summary.exists():
        try:
            with open(summary, "a", encoding="utf-8"):
                pass
        except OSError as exc:
            raise UserError(
                f"{option} {out_dir}: cannot write {summary}: {os_reason(exc)}"
            ) from None
    return summary
