"""A run's results in memory: ``Result``, what ``simulate()`` returns and ``read_results``
reads back from a ``results.csv``.

A ``Result`` is a read-only mapping from column name to numpy array: ``"time_s"`` and
each recorded ``"instance.variable"``, with ``units`` per column and how the run ended
(``status``, ``message``; ``unknown`` for results read back without their run.json). The
figures take it as they take any such mapping.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..errors import UserError


class Result(Mapping):
    """``result["airframe.airspeed_mps"]`` (numpy array), ``result.time_s``, ``units``,
    ``status``, ``message``, ``ok``, ``algorithm_report``; ``to_csv``, ``to_dataframe``,
    ``plot``.

    ``state`` and ``system`` are the master's RunState and the checked System when the
    result comes from a run in this process (None when read from a file)."""

    def __init__(
        self,
        name: str,
        time_s,
        values: dict,
        units: dict,
        status: str = "completed",
        message: str = "",
        state=None,
        system=None,
        algorithm_report: dict | None = None,
    ):
        self.name = name
        self.time_s = np.asarray(time_s, dtype=float)
        self._columns = {n: np.asarray(v, dtype=float) for n, v in values.items()}
        self.names = list(self._columns)
        self.units = {"time_s": "s", **{n: units.get(n, "") for n in self.names}}
        self._status, self._message = status, message
        self._report = dict(algorithm_report or {})
        self.state, self.system = state, system

    @classmethod
    def of_run(cls, system, state, recorder) -> Result:
        """The samples a ``MemoryRecorder`` kept during a run of ``system``."""
        data = recorder.array()
        names = [str(p) for p in recorder.ports]
        return cls(
            system.scenario.name,
            data[:, 0],
            {n: data[:, i + 1] for i, n in enumerate(names)},
            dict(zip(names, recorder.units, strict=True)),
            state=state,
            system=system,
        )

    # ------------------------------------------------------------------ status
    @property
    def status(self) -> str:
        return self.state.status if self.state is not None else self._status

    @property
    def message(self) -> str:
        return self.state.message if self.state is not None else self._message

    @property
    def algorithm_report(self) -> dict:
        """What the algorithm did (``steps``, and what else it counts: rejected steps,
        iterations, estimated errors), as in run.json."""
        return dict(self.state.algorithm_report) if self.state is not None else dict(self._report)

    @property
    def ok(self) -> bool:
        return self.status == "completed"

    # ------------------------------------------------------------------ mapping
    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time_s":
            return self.time_s
        try:
            return self._columns[name]
        except KeyError:
            raise KeyError(
                f"{name!r} was not recorded (recorded: {', '.join(self.names)})"
            ) from None

    def __iter__(self):
        yield "time_s"
        yield from self.names

    def __len__(self) -> int:
        return 1 + len(self.names)

    def __repr__(self) -> str:
        return (
            f"<Result {self.name}: {self.status}, {len(self.time_s)} samples "
            f"to t={self.time_s[-1] if len(self.time_s) else 0:g} s, {len(self.names)} variables>"
        )

    # ------------------------------------------------------------------ out
    def to_csv(self, path: Path | str) -> Path:
        """results.csv in the format ``cruisefmu run`` writes (units in the header)."""
        from .observers import CsvRecorder

        path = Path(path)
        recorder = CsvRecorder(path, self.names, [self.units[n] for n in self.names])
        columns = [self._columns[n] for n in self.names]
        for i, t in enumerate(self.time_s):
            recorder.sample(t, [c[i] for c in columns])
        recorder.finished(self.state)
        return path

    def to_dataframe(self):
        """A pandas DataFrame indexed by ``time_s``, the units in ``attrs["units"]``. pandas
        is an optional extra: ``pip install 'cruisefmu[pandas]'``."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError(
                "Result.to_dataframe needs pandas, an optional extra of cruisefmu: "
                "pip install 'cruisefmu[pandas]' (in a checkout: pip install -e "
                "'.[pandas]')",
                name="pandas",
            ) from None
        frame = pd.DataFrame(self._columns, index=pd.Index(self.time_s, name="time_s"))
        frame.attrs["units"] = dict(self.units)
        return frame

    def plot(self, variables=None, path: Path | str | None = None, title: str | None = None):
        """One panel per variable against time; saved to ``path`` if given. Returns the
        matplotlib Figure."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        names = list(variables) if variables is not None else self.names
        fig = Figure(figsize=(8, 1.8 * len(names) + 0.6), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
        for ax, name in zip(axes, names, strict=True):
            ax.plot(self.time_s, self[name], lw=1.2)
            ax.set_ylabel(f"{name}\n[{self.units.get(name) or '-'}]", fontsize=8)
            ax.grid(True, alpha=0.3)
        axes[-1].set_xlabel("time [s]")
        fig.suptitle(title or f"{self.name} ({self.status})")
        if path is not None:
            fig.savefig(path, dpi=110)
        return fig


def _split_header(column: str) -> tuple[str, str]:
    name, _, unit = column.partition(" [")
    return name, unit[:-1] if unit.endswith("]") else ""


def read_results(path: Path | str) -> Result:
    """A run read back as a ``Result``: a run folder (what ``run()`` returns as ``out_dir``:
    its ``results.csv``) or a ``results.csv`` (as ``cruisefmu run`` writes it). The status,
    message and algorithm report come from the ``run.json`` beside it; without one (e.g. a
    file ``to_csv`` wrote) the status is ``unknown``. Anything else is a one-line
    ``UserError`` naming the path."""
    path = Path(path)
    if path.is_dir():
        if not (path / "results.csv").is_file():
            raise UserError(
                f"{path}: a folder without results.csv, expected a run folder "
                "(results.csv and run.json, as run() writes them) or a results.csv"
            )
        path = path / "results.csv"
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if not header:
                raise UserError(f"{path}: empty, expected a results.csv header 'time_s [s],...'")
            rows = [[float(v) for v in row] for row in reader]
    except FileNotFoundError:
        raise UserError(f"{path}: results file not found") from None
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a results.csv (not UTF-8 text)") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read it: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise UserError(f"{path}: not a results.csv of numbers ({exc})") from None
    columns = [_split_header(h) for h in header]
    if columns[0][0] != "time_s":
        raise UserError(f"{path}: first column {header[0]!r}, expected 'time_s [s]'")
    if any(len(row) != len(header) for row in rows):
        raise UserError(f"{path}: a row without {len(header)} values, expected one per column")
    data = np.array(rows, dtype=float).reshape(-1, len(header))
    status, message, name = "unknown", "no run.json beside the results", path.parent.name
    report: dict = {}
    record = path.with_name("run.json")
    if record.is_file():
        try:
            run = json.loads(record.read_text(encoding="utf-8"))
            status, message = run.get("status", status), run.get("message", "")
            name = run.get("scenario", {}).get("name", name)
            report = run.get("algorithm_report") or {}
        except (OSError, ValueError, AttributeError) as exc:
            message = f"{record} cannot be read: {exc}"
    return Result(
        name,
        data[:, 0],
        {n: data[:, i] for i, (n, _) in enumerate(columns) if i},
        {n: u for n, u in columns[1:]},
        status,
        message,
        algorithm_report=report,
    )
