"""Observers: what watches a run without steering it (libcosim's observer idea).

The master calls ``started(ports, units)`` once the system is initialized,
``sample(t, values)`` at t = start and every ``record_stride`` steps (values in
the order of ``ports``), ``stepped(t)`` after every step where an observer defines
it, and ``finished(state)`` at the end, whatever the outcome.
"""
from __future__ import annotations

import csv
import time
from pathlib import Path

import numpy as np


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
    run goes and flushed about once a second, so a stopped run keeps its rows."""

    def __init__(self, path: Path | str, ports=None, units=None, flush_every_s: float = 1.0):
        """With ``ports`` and ``units`` the header is written at once (a run that fails
        in initialization still leaves a results.csv), else when the run starts."""
        self.path = Path(path)
        self.flush_every_s = flush_every_s
        self.file = None
        self.rows = 0
        if ports is not None:
            self._open(ports, units)

    def started(self, ports, units) -> None:
        if self.file is None:
            self._open(ports, units)

    def _open(self, ports, units) -> None:
        self.file = open(self.path, "w", newline="", encoding="utf-8")
        self.writer = csv.writer(self.file)
        self.writer.writerow(["time_s [s]"] + [f"{p} [{u}]" for p, u in zip(ports, units)])
        self._last = time.monotonic()

    def sample(self, t: float, values: list[float]) -> None:
        # the csv writer's line, built directly: numbers need no quoting (a fifth faster)
        self.file.write(",".join(map(repr, map(float, (t, *values)))) + "\r\n")
        self.rows += 1
        now = time.monotonic()
        if now - self._last > self.flush_every_s:
            self.file.flush()
            self._last = now

    def finished(self, state) -> None:
        if self.file is not None:
            self.file.close()


class Progress(Observer):
    """A tqdm bar over the communication steps (hidden when not on a terminal)."""

    def __init__(self, total_steps: int, desc: str):
        self.total, self.desc = total_steps, desc
        self.bar = None
        self._last_t = None

    def started(self, ports, units) -> None:
        from tqdm import tqdm
        self.bar = tqdm(total=self.total, desc=self.desc, unit="step", disable=None, leave=False,
                        mininterval=0.5)

    def stepped(self, t: float) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def finished(self, state) -> None:
        if self.bar is not None:
            self.bar.close()
