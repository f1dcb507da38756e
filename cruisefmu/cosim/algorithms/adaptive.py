"""The error-controlled variable step (``method = "adaptive"``; docs/master.md, "The
adaptive step"): Gauss-Seidel sweeps with extrapolated inputs (``sweep.Sweeping``) over
steps of its own, each checked against ``rtol``/``atol`` and rolled back through
fmi2GetFMUstate/fmi2SetFMUstate when its error is too large.

* **The error of a step** is the extrapolation mismatch (docs/decisions.md): at the end
  of the step, every connected output (and every recorded variable) against the polynomial
  of degree p its last points extrapolate there (what an input extrapolated from it was
  given for t + h), in the weighted max norm max_i |y_i - p_i| / (atol + rtol |y_i|). It
  costs no FMU step; the estimate is of order q = p + 1 in h.
* **The step** is chosen by a PI controller (Gustafsson): h' = h * 0.9 e^(-0.7/q)
  e_prev^(0.4/q), by at most 5 x up and 5 x down, not up after a rejection, within
  ``step_min_s``..``step_max_s``, rounded down to a rung of the ladder step_max_s * 2^(-j/4)
  (an FMU whose step costs a factorization per new step size, as the Autopilot's exact
  discretization does, meets few sizes). A rejected step (e > 1, or an FMU that discards
  it) is rolled back and retried smaller; a step of ``step_min_s`` is accepted as it is.
* **Reference steps and events are hit exactly**: the master says how far the FMUs may go
  (``lookahead``: the next time it writes an input, or the end), the steps stop there, and
  at a discontinuity (``inputs_changed``) the connected values are propagated again and the
  extrapolation's history restarts.
* **Samples** stay on the master's grid, interpolated (cubic through the last accepted
  points, never across a discontinuity), or, with ``samples = "steps"``, at the accepted
  step times themselves.
* **An FMU that ends the run** (fmi2Terminated) inside a step: the step is rolled back and
  the way to the end of that step halved until a step of ``step_min_s`` ends it, so the
  run ends within ``step_min_s`` of the FMU's event (the airframe's ground contact).
* FMUs that cannot get and set their state are refused, naming them (``check``).
"""

from __future__ import annotations

import math
from bisect import bisect_left

from ...errors import UserError
from ..fmi2 import DISCARD, Buffers
from ..instance import FmuCallError, Terminated
from .base import number, one_of, whole
from .extrapolation import ORDERS, combine, lagrange
from .sweep import ERROR_OPTIONS, Sweeping, require_fmu_state

SAFETY, GROW, SHRINK = 0.9, 5.0, 0.2
RUNGS_PER_OCTAVE = 4


class Adaptive(Sweeping):
    name = "adaptive"
    sequential = True
    looks_ahead = True
    options = {
        "extrapolation": one_of("quadratic", *ORDERS),
        **ERROR_OPTIONS,
        "step_min_s": number(1e-6, above=0.0),
        "step_max_s": number(1.0, above=0.0),
        "samples": one_of("interpolated", "interpolated", "steps"),
        "max_iterations": whole(1, 1),
    }

    @classmethod
    def check(cls, system) -> None:
        settings = {**cls.defaults(), **system.scenario.algorithm.options}
        if settings["step_min_s"] > settings["step_max_s"]:
            raise UserError(
                f"{system.scenario.path}: algorithm.step_min_s = "
                f"{settings['step_min_s']:g} is above algorithm.step_max_s = "
                f"{settings['step_max_s']:g}"
            )
        require_fmu_state(
            system,
            f"algorithm {cls.name!r}",
            "a rejected step is rolled back through; run them with method = "
            "'gauss-seidel' and extrapolation = 'linear' (a fixed step) instead",
        )

    def setup(self, plan) -> None:
        super().setup(plan)
        self.fast = False
        for node in self.coupling.nodes:
            node.no_prior_state = 0
        s = self.settings
        self.step_min, self.step_max = s["step_min_s"], s["step_max_s"]
        self.first_step = self.rung(min(self.step_max, self.system.scenario.algorithm.step_s))
        self.until = math.inf
        self.ends_by: float | None = None  # the end of a step in which an FMU ended the run
        self.dense: Dense | None = None
        self.smallest, self.largest = math.inf, 0.0
        self._pending: list = []
        if s["samples"] == "steps":
            self.step_times = self._step_times

    def rung(self, h: float) -> float:
        """``h`` rounded down to the ladder step_max * 2^(-j/4), within the bounds."""
        if h >= self.step_max:
            return self.step_max
        j = math.ceil(-RUNGS_PER_OCTAVE * math.log2(h / self.step_max) - 1e-9)
        return max(self.step_min, self.step_max * 2.0 ** (-j / RUNGS_PER_OCTAVE))

    # ------------------------------------------------------------------ the run
    def start(self, time_s: float) -> None:
        super().start(time_s)
        self.fmu_time = self.now = time_s
        self.h = self.first_step
        self.previous_error: float | None = None

    def inputs_changed(self, time_s: float, ports: tuple) -> None:
        super().inputs_changed(time_s, ports)  # propagated again, what jumped restarts
        if self.dense is not None:
            self.dense.jumped()
        self.h, self.previous_error = min(self.h, self.first_step), None

    def lookahead(self, until_s: float) -> None:
        self.until = until_s

    def do_step(self, time_s: float, step_s: float) -> None:
        target = time_s + step_s
        close = 1e-12 * max(1.0, abs(target))
        while self.fmu_time < target - close:
            self._advance(max(self.until, target))
        self.now = target

    def _advance(self, limit: float) -> None:
        """One accepted step from the FMUs' time toward ``limit``."""
        t = self.fmu_time
        if self.ends_by is not None:  # an FMU ended the run before this: halve the way there
            end = self.ends_by
            limit = min(limit, max(t + 0.5 * (end - t), min(end, t + self.step_min)))
        remaining = limit - t
        h = self.h if remaining > 1.2 * self.h else remaining
        nodes = self.coupling.nodes
        for node in nodes:
            node.save()
        rejected = False
        while True:
            try:
                self.step(t, h, saved=True)
            except Terminated as exc:  # an FMU ends the run inside the step
                if h <= self.step_min:  # located: the last point all FMUs share is t
                    self.now = t
                    raise Terminated(exc.instance, str(exc), time_s=t) from None
                self.ends_by, error = t + h, math.inf
            except FmuCallError as exc:  # a step an FMU discards is retried smaller
                if exc.status != DISCARD or h <= self.step_min:
                    raise
                error = math.inf
            else:
                error = self.last_error
            retry = self.retry(h, error)
            if retry is None:
                break
            for node in nodes:
                node.restore()
            self.rejected += 1
            rejected, h = True, retry
        self._accept(t, h, error, rejected)

    def step(self, time_s: float, step_s: float, saved: bool = False) -> None:
        """A step of the sweep; its error counts the recorded variables too (their own
        deviation from their extrapolation), so the samples between steps are as good."""
        super().step(time_s, step_s, saved)
        if self.dense is not None:
            self.last_error = max(
                self.last_error,
                self.dense.deviation(time_s + step_s, self.order, self.rtol, self.atol),
            )

    def retry(self, step_s: float, error: float) -> float | None:
        """None to accept a step of ``step_s`` with local error ``error`` (<= 1, or the
        step already ``step_min_s``), else the step to roll back and try instead (a step
        an FMU discarded or ended the run in has an infinite error)."""
        if error <= 1.0 or step_s <= self.step_min:
            return None
        if error == math.inf:
            return max(self.step_min, 0.5 * step_s)
        shrink = SAFETY * min(error, 1e300) ** (-1.0 / self._q())
        return max(self.step_min, step_s * max(SHRINK, shrink))

    def _q(self) -> int:
        """The order in h of the error estimate: the degree the history allows, plus one."""
        return min(self.order, len(self.history.times) - 1) + 1

    def _accept(self, t: float, h: float, error: float, rejected: bool) -> None:
        q = self._q()
        self.errors.accept(error)
        self.iterated += self.last_iterated
        self.history.push(t + h, self.coupling.outputs)
        self.fmu_time = t + h
        self.steps += 1
        self.smallest, self.largest = min(self.smallest, h), max(self.largest, h)
        if self.dense is not None:
            self.dense.push(t + h)
        if self.step_times is not None:
            self._pending.append(t + h)
        e = max(error, 1e-10)
        factor = (
            SAFETY
            * e ** (-0.7 / q)
            * (
                self.previous_error ** (0.4 / q)
                if self.previous_error is not None
                else e ** (-0.3 / q)
            )
        )
        factor = min(1.0 if rejected else GROW, max(SHRINK, factor))
        self.h = self.rung(max(self.step_min, min(self.step_max, h * factor)))
        self.previous_error = e

    # ------------------------------------------------------------------ samples
    def sampler(self, ports):
        self.dense = Dense(self.coupling, ports)
        self.dense.restart(self.fmu_time)
        dense = self.dense

        def sample(time_s: float | None = None) -> list:
            return dense.at(self.now if time_s is None else time_s)

        return sample

    def _step_times(self, time_s: float) -> list:
        close = 1e-12 * max(1.0, abs(time_s))
        due = [t for t in self._pending if t <= time_s + close]
        del self._pending[: len(due)]
        return due

    def report(self) -> dict:
        return {
            **super().report(),
            "smallest_step_s": self.smallest if self.steps else None,
            "largest_step_s": self.largest if self.steps else None,
        }


class Dense:
    """The recorded values at the accepted steps (``times``, ``rows``) and their
    interpolation at a sample time: connected outputs from the output slots, every other
    recorded variable read once per step tried (one fmi2GetReal per instance). ``since``,
    per column, the first point after its last discontinuity (a column that jumped when the
    master wrote an input is never interpolated across the jump)."""

    def __init__(self, coupling, ports):
        slots = coupling.plan.output_slots()
        members = {m.name: m.instance for m in coupling.plan.members}
        extra: dict = {}
        for p in ports:
            if p not in slots and p.variable not in extra.setdefault(p.instance, []):
                extra[p.instance].append(p.variable)
        self.reads, where = [], {}
        for name, variables in extra.items():
            if variables:
                inst = members[name]
                buf = Buffers([inst.vr(v) for v in variables])
                self.reads.append((inst, buf))
                where.update({(name, v): (buf.value, k) for k, v in enumerate(variables)})
        self.picks = [
            (coupling.outputs, slots[p]) if p in slots else where[(p.instance, p.variable)]
            for p in ports
        ]
        self.extra = tuple(k for k, p in enumerate(ports) if p not in slots)
        self.times: list = []
        self.rows: list = []
        self.since = [0] * len(ports)
        self.pending = None  # the row read at the end of the step being tried

    def read(self) -> list:
        for inst, buf in self.reads:
            inst.get_many(buf)
        return [a[i] for a, i in self.picks]

    def restart(self, time_s: float) -> None:
        self.times, self.rows = [time_s], [self.read()]
        self.since = [0] * len(self.since)

    def jumped(self) -> None:
        """The row at the last point again, after the master wrote inputs there."""
        row, last = self.read(), len(self.rows) - 1
        self.since = [
            last if a != b else k for a, b, k in zip(row, self.rows[-1], self.since, strict=True)
        ]
        self.rows[-1] = row

    def push(self, time_s: float) -> None:
        self.times.append(time_s)
        self.rows.append(self.pending if self.pending is not None else self.read())
        self.pending = None

    def _polynomial(self, low: int, last: int, time_s: float, columns) -> dict | list:
        """The polynomials through the points max(low, since[c]) .. last of each column at
        ``time_s``: a row when no column restarted after ``low``, else {column: value}."""

        def through(start: int) -> list:
            times = self.times[start : last + 1]
            return combine(
                lagrange(times, time_s) if len(times) > 1 else [1.0], self.rows[start : last + 1]
            )

        since = self.since
        if max(since) <= low:  # the usual case: one polynomial for the whole row
            return through(low)
        first = {c: max(low, since[c]) for c in columns}
        values = {}
        for start in set(first.values()):
            row = through(start)
            values.update({c: row[c] for c in columns if first[c] == start})
        return values

    def deviation(self, time_s: float, order: int, rtol: float, atol: float) -> float:
        """The largest error, in atol + rtol |y|, of the recorded variables that are not
        connected outputs, at the end of the step being tried (``time_s``), against the
        polynomial of degree ``order`` through their last points (the row is kept); a
        variable with one point since its last discontinuity does not count."""
        if not self.extra:
            return 0.0
        self.pending = row = self.read()
        last = len(self.times) - 1
        low = max(0, last - order)
        counted = [c for c in self.extra if max(low, self.since[c]) < last or not order]
        predicted = self._polynomial(low, last, time_s, counted)
        return max(
            (abs(predicted[c] - row[c]) / (atol + rtol * abs(row[c])) for c in counted), default=0.0
        )

    def at(self, time_s: float) -> list:
        """The row at ``time_s`` (within the accepted points): the point itself, or per
        column the cubic through the point after it and the three before (fewer at the
        start and after the column's last discontinuity)."""
        times = self.times
        close = 1e-12 * max(1.0, abs(time_s))
        j = bisect_left(times, time_s - close)
        j = min(j, len(times) - 1)
        if j > 3:  # a later sample needs no earlier point
            drop = j - 3
            del times[:drop], self.rows[:drop]
            self.since = [k - drop if k > drop else 0 for k in self.since]
            j = 3
        if abs(times[j] - time_s) <= close:
            return list(self.rows[j])
        columns = range(len(self.since))
        values = self._polynomial(max(0, j - 3), j, time_s, columns)
        return values if isinstance(values, list) else [values[c] for c in columns]
