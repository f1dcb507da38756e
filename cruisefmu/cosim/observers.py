"""Observers: what watches a run without steering it (libcosim's observer idea).

The master calls ``started(ports, units)`` once the system is initialized,
``sample(t, values)`` at t = start and every ``record_stride`` steps (values in
the order of ``ports``), ``stepped(t)`` after every step where an observer defines
it, and ``finished(state)`` at the end, whatever the outcome. What they are given:
``record_ports`` (the variables a run records) and their ``units``.
"""

from __future__ import annotations

import csv
import io
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import os_reason
from .ports import Port

if TYPE_CHECKING:
    from .system import System


def record_ports(system: System) -> list[Port]:
    """Recorded variables: the scenario's list, or every output of every instance and
    then every input the references and signals drive."""
    if system.scenario.record:
        return list(system.scenario.record)
    outputs = [Port(name, v) for name in system.fmus for v in system.fmus[name].outputs()]
    return outputs + [p for p in system.driven if p not in outputs]


def units(system: System, ports) -> list[str]:
    return [system.fmus[p.instance].unit(p.variable) or "" for p in ports]


class Observer:
    def started(self, ports: list, units: list[str]) -> None:
        pass

    def sample(self, t: float, values: list[float]) -> None:
        pass

    def stepped(self, t: float) -> None:
        """After every communication step (only called where a subclass defines it)."""

    def finished(self, state) -> None:
        pass


class CallbackObserver(Observer):
    """``record(t, values)`` per sample: the plainest observer."""

    # the caller's function itself, no wrapper frame per sample; mypy reads an instance
    # attribute over a method as a class attribute of another type
    sample: Callable[[float, list[float]], None]  # type: ignore[assignment]

    def __init__(self, record):
        self.sample = record


class MemoryRecorder(Observer):
    """Keeps every sample: ``time_s`` and ``values`` as numpy arrays afterwards."""

    def __init__(self):
        self.ports, self.units, self.rows = [], [], []

    def started(self, ports, units) -> None:
        self.ports, self.units = list(ports), list(units)

    def sample(self, t: float, values: list[float]) -> None:
        self.rows.append([t, *values])

    def array(self) -> np.ndarray:
        return np.array(self.rows, dtype=float).reshape(-1, 1 + len(self.ports))


class CsvRecorder(Observer):
    """results.csv: ``time_s [s]`` then ``instance.variable [unit]``, written as the
    run goes and flushed about once a second (or every 64 KiB), so a stopped run keeps
    its rows. A write
    that fails (disk full, the file removed) raises ``OSError`` naming the file, and the
    file is cut back to the last whole row written: it always ends with a complete row."""

    def __init__(self, path: Path | str, ports=None, units=None, flush_every_s: float = 1.0):
        """With ``ports`` and ``units`` the header is written at once (a run that fails
        in initialization still leaves a results.csv), else when the run starts."""
        self.path = Path(path)
        self.flush_every_s = flush_every_s
        self.fd: int | None = None
        self.rows = 0
        self._good = 0  # bytes of whole rows on disk
        if ports is not None:
            self._open(ports, units)

    def started(self, ports, units) -> None:
        if self.fd is None:
            self._open(ports, units)

    def _failed(self, exc: OSError) -> OSError:
        if self.fd is not None:
            try:
                os.ftruncate(self.fd, self._good)
            except OSError:
                pass
            os.close(self.fd)
            self.fd = None
        return OSError(exc.errno, os_reason(exc), str(self.path))

    def _open(self, ports, units) -> None:
        self.buffer = io.StringIO()
        self.writer = csv.writer(self.buffer)
        self.writer.writerow(
            ["time_s [s]"] + [f"{p} [{u}]" for p, u in zip(ports, units, strict=True)]
        )
        try:
            self.fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        except OSError as exc:
            raise self._failed(exc) from exc
        self.flush()

    def flush(self) -> None:
        """Write the rows so far to the file."""
        fd = self.fd
        assert fd is not None  # called only while the file is open
        data = self.buffer.getvalue().encode("utf-8")
        self.buffer.seek(0)
        self.buffer.truncate()
        view = memoryview(data)
        try:
            while view:
                view = view[os.write(fd, view) :]
        except OSError as exc:
            raise self._failed(exc) from exc
        self._good += len(data)
        self._last = time.monotonic()

    def sample(self, t: float, values: list[float]) -> None:
        if self.fd is None:
            return  # the file failed: reported once
        # the csv writer's line, built directly: numbers need no quoting (a fifth faster)
        self.buffer.write(",".join(map(repr, map(float, (t, *values)))) + "\r\n")
        self.rows += 1
        if self.buffer.tell() > 1 << 16 or time.monotonic() - self._last > self.flush_every_s:
            self.flush()

    def finished(self, state) -> None:
        if self.fd is None:
            return
        self.flush()
        os.close(self.fd)
        self.fd = None


class ProgressLine:
    """Progress over a count (steps, runs): a tqdm bar on a terminal; elsewhere (a log, a
    pipe) one line per 10 % on ``stream`` (default stderr), never a carriage return:
    ``vs: 40% (1200 of 3000 steps, t = 12 s)``."""

    def __init__(self, total: int, desc: str, unit: str = "step", stream=None):
        import sys

        self.total, self.desc, self.unit = total, desc, unit
        self.stream = stream if stream is not None else sys.stderr
        self.bar = None
        self._done, self._tenth = 0, 1
        if getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self.bar = tqdm(
                total=total, desc=desc, unit=unit, leave=False, mininterval=0.5, file=self.stream
            )

    def update(self, n: int = 1, note: str = "") -> None:
        if self.bar is not None:
            self.bar.update(n)
            return
        self._done += n
        if self.total and self._done * 10 >= self._tenth * self.total:
            while self._done * 10 >= self._tenth * self.total and self._tenth <= 10:
                self._tenth += 1
            print(
                f"{self.desc}: {10 * (self._tenth - 1)}% ({self._done} of {self.total} "
                f"{self.unit}s{', ' + note if note else ''})",
                file=self.stream,
                flush=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class Progress(Observer):
    """Progress over the communication steps of a run (``ProgressLine``)."""

    def __init__(self, total_steps: int, desc: str, stream=None):
        self.total, self.desc, self.stream = total_steps, desc, stream
        self.line: ProgressLine | None = None

    def started(self, ports, units) -> None:
        self.line = ProgressLine(self.total, self.desc, "step", self.stream)

    def stepped(self, t: float) -> None:
        if self.line is not None:
            self.line.update(1, f"t = {t:g} s")

    def finished(self, state) -> None:
        if self.line is not None:
            self.line.close()
