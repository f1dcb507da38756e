"""DIR/summary.csv of a sweep: one row per run, appended as each run finishes (a crash or
Ctrl-C loses nothing finished); a resume reads which runs are done, and the file is compacted
to one row per run, in the sweep's order, when the sweep ends.
"""
from __future__ import annotations

import csv
from pathlib import Path

from ...errors import UserError, os_reason
from ...output_paths import writable_folder
from .spec import Sweep, case_id

FINISHED = ("completed", "failed", "terminated")   # statuses a resume does not run again


def columns(sweep: Sweep) -> list[str]:
    return ["run_id", *[a.name for a in sweep.axes], *sweep.metrics, "status", "message", "wall_time_s"]


def latest_rows(summary: Path) -> dict:
    """run id -> the last row of it in summary.csv (a retried run appends a new row; the
    summary is compacted to one row per run when the sweep ends)."""
    if not summary.is_file():
        return {}
    try:
        with open(summary, newline="", encoding="utf-8") as f:
            return {row["run_id"]: row for row in csv.DictReader(f) if row.get("run_id")}
    except (OSError, UnicodeDecodeError, csv.Error, KeyError) as exc:
        raise UserError(f"{summary}: cannot read the summary of the earlier runs ({exc}); "
                        "move it away or choose another --out") from None


def finished_runs(summary: Path, retry_failed: bool = False) -> set:
    """Ids of the runs a resume skips: completed, failed and terminated ones (the failed
    ones too unless ``retry_failed``)."""
    skip = [st for st in FINISHED if not (retry_failed and st == "failed")]
    return {rid for rid, row in latest_rows(summary).items() if row.get("status") in skip}


def status_counts(rows) -> dict:
    counts = dict.fromkeys(FINISHED, 0)
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return counts


def compact(summary: Path, cols: list, cases: list) -> list[dict]:
    """Rewrite summary.csv with one row per run (its last), in the sweep's order, rows of
    runs no longer in the sweep after them; atomic (a crash keeps the old file)."""
    rows = latest_rows(summary)
    order = [case_id(c) for c in cases]
    kept = [rows[i] for i in order if i in rows] + [r for i, r in rows.items() if i not in set(order)]
    tmp = summary.with_suffix(".csv.part")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(kept)
    tmp.replace(summary)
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
            raise UserError(f"{option} {out_dir}: cannot write {summary}: "
                            f"{os_reason(exc)}") from None
    return summary
