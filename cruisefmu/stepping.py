"""A system stepped by hand: what ``cruisefmu.open_system`` returns (docs/api.md), beside
fmpy's FMU2Slave and libcosim's execution.

``OpenSystem`` wraps an initialized ``Master`` through its public calls (``step``,
``simulate_until``, ``get``, ``set``, ``snapshot``, ``close``) and adds what a script
stepping a system needs: a recorder (``record(...)``, then ``result()``, a ``Result`` as
``simulate`` gives), ``step(h_s)`` over several communication steps, a time behind the
current one refused, and every call after ``close()`` (the end of the ``with`` block)
refused with one line saying the system is closed.
"""

from __future__ import annotations

import math

from .cosim.instance import SimulationError
from .cosim.master import Master, record_ports, units
from .cosim.observers import MemoryRecorder
from .cosim.records import Port, parse_port
from .cosim.results import Result
from .errors import UserError


class OpenSystem:
    """An initialized system to step by hand: ``step(h_s=None)``, ``simulate_until(t_s)``,
    ``get``/``set`` between steps, ``record(*ports)`` and ``result()``; ``time_s``,
    ``stop_time_s``, ``step_s``, ``state``, ``system`` (the checked blueprint) and
    ``algorithm`` (the running one: its ``plan``, ``values()``, ``report()``), and ``master``
    for the rest. Use it in a ``with`` block, which frees the FMUs."""

    def __init__(self, master: Master):
        self.master = master
        self.system = master.system
        self._recorder: MemoryRecorder | None = None
        self._status, self._message = "", ""
        self._closed = False

    # ------------------------------------------------------------------ what it shows
    @property
    def state(self):
        return self.master.state

    @property
    def algorithm(self):
        """The running co-simulation algorithm (``cruisefmu.cosim.algorithms.base``)."""
        return self.master.algorithm

    @property
    def time_s(self) -> float:
        return self.master.time_s

    @property
    def stop_time_s(self) -> float:
        return self.master.stop_time_s

    @property
    def step_s(self) -> float:
        return self.master.step_s

    def _open(self, call: str) -> Master:
        if self._closed:
            raise UserError(
                f"{call}: the system is closed (its with block has ended, or close() "
                f"was called) at t={self.time_s:g} s; open_system(...) opens it "
                "again, result() still gives what was recorded"
            )
        return self.master

    # ------------------------------------------------------------------ values
    def get(self, port) -> float:
        return self._open(f"get({str(port)!r})").get(port)

    def set(self, port, value: float) -> None:
        self._open(f"set({str(port)!r}, {value!r})").set(port, value)

    # ------------------------------------------------------------------ stepping
    def step(self, h_s: float | None = None) -> float:
        """One communication step, or ``h_s`` seconds of them: the algorithm steps at fixed
        communication points, so ``h_s`` is a whole number of ``step_s``; returns the time."""
        call = "step()" if h_s is None else f"step({h_s!r})"
        master = self._open(call)
        if h_s is None:
            return self._stepped(master.step)
        if not (isinstance(h_s, (int, float)) and math.isfinite(h_s) and h_s > 0):
            raise UserError(f"{call}: expected a step size in s > 0")
        n = h_s / self.step_s
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise UserError(
                f"{call}: expected a whole number of communication steps of "
                f"step_s={self.step_s:g} s (the algorithm steps at fixed points), "
                f"e.g. step({max(1, round(n)) * self.step_s:g})"
            )
        return self.simulate_until(self.time_s + round(n) * self.step_s, call)

    def simulate_until(self, t_s: float, call: str | None = None) -> float:
        """Step until the time reaches ``t_s`` (to the nearest communication point). A time
        behind the current one, past the stop time or not a number is a UserError."""
        call = call or f"simulate_until({t_s!r})"
        master = self._open(call)
        if not (isinstance(t_s, (int, float)) and math.isfinite(t_s)):
            raise UserError(f"{call}: expected a time in s")
        if t_s < self.time_s - 1e-9 * max(1.0, abs(self.time_s)):
            raise UserError(
                f"{call}: behind the current time, t={self.time_s:g} s; the system "
                "does not step back (open_system(...) starts again)"
            )
        if self._recorder is None:
            return self._stepped(master.simulate_until, t_s)
        # the master's own check, before the first step (it steps in one loop, unrecorded)
        stop = self.stop_time_s
        if t_s > stop + 1e-9 * max(1.0, abs(stop)):
            raise UserError(
                f"{call}: past the stop time, stop_time_s={stop:g} (the system is "
                f"at t={self.time_s:g} s); give a later stop_time="
            )
        while self.time_s < t_s - 1e-9 * max(1.0, abs(t_s)):
            self._stepped(master.step)
        return self.time_s

    def _stepped(self, fn, *args) -> float:
        """``fn(*args)``, an FMU failure recorded (``result()`` says failed), and a sample for
        the recorder after a single step."""
        try:
            t = fn(*args)
        except SimulationError as exc:
            self._status, self._message = "failed", str(exc)
            raise
        if self._recorder is not None:
            stride = self.system.scenario.algorithm.record_stride
            if self.state.steps % stride == 0 or self.time_s >= self.stop_time_s - 1e-9:
                self._sample()
        return t

    # ------------------------------------------------------------------ recording
    def record(self, *ports: str) -> OpenSystem:
        """Record these variables (default: what a run records) from now on, at every
        ``record_stride``-th communication step; ``result()`` gives them."""
        self._open("record()")
        if self._recorder is not None:
            raise UserError("record(): already recording; result() gives the samples so far")
        chosen = (
            [p if isinstance(p, Port) else parse_port(p, f"record({p!r})") for p in ports]
            if ports
            else record_ports(self.system)
        )
        for p in chosen:
            self.master.get(p)  # an unknown variable is a UserError now, naming it
        self._ports = chosen
        self._recorder = MemoryRecorder()
        self._recorder.started(chosen, units(self.system, chosen))
        self._sample()
        return self

    def _sample(self) -> None:
        assert self._recorder is not None  # called while recording only
        self._recorder.sample(self.time_s, self.master.snapshot(self._ports))

    def result(self) -> Result:
        """What ``record`` kept, as a ``Result`` (also after the with block): status
        ``completed`` at the stop time, ``failed`` after an FMU failed, else ``stopped``."""
        if self._recorder is None:
            raise UserError("result(): nothing recorded; call record(...) before stepping")
        at_stop = self.time_s >= self.stop_time_s - 1e-9 * max(1.0, abs(self.stop_time_s))
        status = self._status or ("completed" if at_stop else "stopped")
        message = self._message or (
            "" if at_stop else f"stepped by hand to t={self.time_s:g} s of {self.stop_time_s:g} s"
        )
        data = self._recorder.array()
        names = [str(p) for p in self._recorder.ports]
        return Result(
            self.system.scenario.name,
            data[:, 0],
            {n: data[:, i + 1] for i, n in enumerate(names)},
            dict(zip(names, self._recorder.units, strict=True)),
            status,
            message,
        )

    # ------------------------------------------------------------------ the end
    def close(self) -> None:
        """Free the FMUs; every later call but ``result()`` says the system is closed."""
        if not self._closed:
            self._closed = True
            self.master.close()

    def __enter__(self) -> OpenSystem:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
