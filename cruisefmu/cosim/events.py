"""Inputs driven in time, and timed actions.

* ``ReferenceSignal``: the steps and ramps of a scenario's ``[[references]]`` on one
  unconnected input or tunable parameter, relative to its initial value.
* ``FunctionSignal``: an input given as a Python function of time, ``f(t_s) -> value``.
* ``TimedEvent``: a function called once with the master at a communication point
  (``check_event``: the master's check that it is one, within the run).

A signal is evaluated at the start of each communication step and written only
when its value changes; a reference stops being evaluated after its last event.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ..errors import UserError
from .records import Port


def reference_level(events, t: float, initial: float) -> float | None:
    """Value at time t of one input driven by ``events`` (sorted by time), or
    None before the first one. A later event takes over from the level reached
    when it starts, so a ramp begins where the previous event left the input."""
    level = None
    for i, ev in enumerate(events):
        if t < ev.time_s - 1e-9:
            break
        start = initial if level is None else level
        # this event is in charge until the next one starts
        until = events[i + 1].time_s if i + 1 < len(events) else math.inf
        tt = min(t, until)
        final = ev.target(initial)
        if ev.kind == "step" or tt >= ev.time_s + ev.duration_s - 1e-12:
            level = final
        else:
            level = start + (final - start) * (tt - ev.time_s) / ev.duration_s
    return level


class Signal:
    """Something that drives one input: ``value(t, initial)`` or None (leave it)."""

    port: Port

    def value(self, t: float, initial: float) -> float | None:
        raise NotImplementedError

    def finished(self, t: float) -> bool:
        return False

    def next_change(self, t: float, step_s: float) -> float:
        """The first communication point after ``t`` at which the value may change (here:
        the next one, ``t + step_s``; a signal that knows better says so)."""
        return t + step_s


@dataclass(frozen=True)
class ReferenceSignal(Signal):
    port: Port
    events: tuple  # scenario.Reference, sorted by time

    def value(self, t: float, initial: float) -> float | None:
        return reference_level(self.events, t, initial)

    def next_change(self, t: float, step_s: float) -> float:
        """The next event's start after ``t``, or ``t + step_s`` during a ramp."""
        for ev in self.events:
            if ev.time_s > t + 1e-9:
                return ev.time_s
            if ev.kind != "step" and t < ev.time_s + ev.duration_s - 1e-9:
                return t + step_s
        return math.inf

    def finished(self, t: float) -> bool:
        last = self.events[-1]
        return t > last.time_s + last.duration_s + 1e-9


@dataclass(frozen=True)
class FunctionSignal(Signal):
    """``function(t_s)`` in the variable's unit, evaluated at every communication point."""

    port: Port
    function: Callable[[float], float]

    def value(self, t: float, initial: float) -> float | None:
        v = self.function(t)  # an exception in the caller's function propagates as it is
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise UserError(
                f"signals= {self.port}: the function gave {v!r} at t={t:g} s, expected a number"
            ) from None
        if not math.isfinite(v):
            raise UserError(
                f"signals= {self.port}: the function gave {v!r} at t={t:g} s, "
                f"expected a finite number"
            )
        return v


@dataclass(frozen=True)
class TimedEvent:
    """``action(master)`` once at ``time_s``, a communication point of the run (the master
    refuses another time), before that step. An exception in ``action`` propagates."""

    time_s: float
    action: Callable


class SignalDriver:
    """Applies signals at each communication point (``apply``), writing a value only
    when it changed since this driver last wrote it."""

    def __init__(self, signals: list[Signal], initial: dict[Port, float], write):
        self._active = list(signals)
        self._initial = initial
        self._write = write  # write(port, value)
        self._last: dict[Port, float] = {}

    def apply(self, t: float) -> None:
        last = self._last
        done = []
        for signal in self._active:
            port = signal.port
            level = signal.value(t, self._initial[port])
            if level is not None and level != last.get(port):
                self._write(port, level)
                last[port] = level
            if port in last and signal.finished(t):
                done.append(signal)
        if done:
            self._active = [s for s in self._active if all(s is not d for d in done)]

    def next_change(self, t: float, step_s: float) -> float:
        """The first communication point after ``t`` at which a signal may write."""
        return min((s.next_change(t, step_s) for s in self._active), default=math.inf)


def check_event(event, algorithm):
    """A TimedEvent at a communication point within the run; a UserError naming the time,
    the step and the nearest communication points otherwise."""
    start, step, stop = algorithm.start_time_s, algorithm.step_s, algorithm.stop_time_s
    t = event.time_s
    where = f"events=: TimedEvent({t!r})"
    if not (isinstance(t, (int, float)) and math.isfinite(t)):
        raise UserError(f"{where}: expected a time in s")
    if t < start - 1e-9 * max(1.0, abs(start)) or t > stop + 1e-9 * max(1.0, abs(stop)):
        raise UserError(f"{where}: outside the run, {start:g}..{stop:g} s")
    k = (t - start) / step
    if abs(k - round(k)) > 1e-6 * max(1.0, abs(k)):
        below = start + math.floor(k) * step
        raise UserError(
            f"{where}: not a communication point (step_s={step:g} from "
            f"{start:g} s); the nearest are {below:g} and {below + step:g} s"
        )
    return event
