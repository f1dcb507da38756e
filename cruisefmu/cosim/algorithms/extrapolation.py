"""Input extrapolation over a step (docs/master.md, "Input extrapolation"): the output
slots at the last communication points (``History``) and the polynomial through them that
stands for an input over [t, t + h].

An FMU holds an input constant over its step, so the value set is the **mean** of the
polynomial over [t, t + h] (its integral over the step, which is what the FMU's state
integrates; two-point Gauss-Legendre, exact for a cubic), and the value the polynomial
reaches at t + h is what an output with direct feedthrough from the input is computed
from at the end (``end``). Of degree 0 (``constant``: the output held, the zero-order
hold), 1 (``linear``) or 2 (``quadratic``), through the last points of the history, or
where the source of an input has already stepped (Gauss-Seidel), through its new value at
t + h and the points before: interpolation. The degree is lower while the history is
shorter: after the start, and for a slot whose value jumped when the master wrote an input
(``jumped``: the others keep their points).

An FMU that interpolates its inputs (canInterpolateInputs) takes the polynomial itself:
its value at t and its first and second derivatives there (``StepWeights.taylor``,
``taylor_through``: fmi2SetRealInputDerivatives), so no mean stands for it.

The extrapolation's value at t + h against the source's actual output there is the
*mismatch* of the connection: the local error of the coupling in the step, what
``report`` keeps per connection and the adaptive step controls.
"""

from __future__ import annotations

import math

ORDERS = {"constant": 0, "linear": 1, "quadratic": 2}
"""``extrapolation`` -> the degree of the polynomial."""

_GAUSS = 0.5 / math.sqrt(3.0)  # the two Gauss-Legendre points of [0, 1]: 1/2 -+ this


def lagrange(times, x: float) -> list:
    """The Lagrange weights of the points ``times`` at ``x``: the polynomial through
    (times[j], y[j]) is sum(w[j] * y[j]) there."""
    weights = []
    for j, tj in enumerate(times):
        w = 1.0
        for m, tm in enumerate(times):
            if m != j:
                w *= (x - tm) / (tj - tm)
        weights.append(w)
    return weights


def derivative_weights(times, x: float) -> tuple:
    """The weights of the first and second derivatives at ``x`` of the polynomial through
    the points ``times`` (one to three): (sum(w1[j] y[j]), sum(w2[j] y[j])) are its y' and
    y'' there. With l_j(x) = prod_(m != j) (x - t_m) / d_j, d_j = prod_(m != j) (t_j - t_m)."""
    n = len(times)
    if n == 1:
        return [0.0], [0.0]
    if n == 2:
        a, b = times
        w = 1.0 / (a - b)
        return [w, -w], [0.0, 0.0]
    a, b, c = times
    da, db, dc = (a - b) * (a - c), (b - a) * (b - c), (c - a) * (c - b)
    first = [(2.0 * x - b - c) / da, (2.0 * x - a - c) / db, (2.0 * x - a - b) / dc]
    return first, [2.0 / da, 2.0 / db, 2.0 / dc]


def step_weights(times, t: float, h: float) -> tuple:
    """(mean, end) weights of the polynomial through ``times`` over [t, t + h]: its mean
    over the step and its value at t + h."""
    if len(times) == 1:
        return [1.0], [1.0]
    low = lagrange(times, t + h * (0.5 - _GAUSS))
    high = lagrange(times, t + h * (0.5 + _GAUSS))
    return [0.5 * (a + b) for a, b in zip(low, high, strict=True)], lagrange(times, t + h)


def combine(weights, points) -> list:
    """sum(weights[j] * points[j]) slot by slot, for one to four points."""
    if len(points) == 1:
        return [weights[0] * a for a in points[0]] if weights[0] != 1.0 else list(points[0])
    if len(points) == 2:
        w0, w1 = weights
        return [w0 * a + w1 * b for a, b in zip(*points, strict=True)]
    if len(points) == 3:
        w0, w1, w2 = weights
        return [w0 * a + w1 * b + w2 * c for a, b, c in zip(*points, strict=True)]
    w0, w1, w2, w3 = weights
    return [w0 * a + w1 * b + w2 * c + w3 * d for a, b, c, d in zip(*points, strict=True)]


class History:
    """The output slots at the last communication points, oldest first (``times``,
    ``points``: lists of slot values), as many as a polynomial of degree ``order`` needs;
    ``depth``, per slot, how many of them it has had since its last discontinuity."""

    def __init__(self, order: int):
        self.order = order
        self.times: list = []
        self.points: list = []
        self.depth: list = []

    def restart(self, time_s: float, values) -> None:
        """The history begins again at ``time_s`` (the start)."""
        self.times = [time_s]
        self.points = [list(values)]
        self.depth = [1] * len(self.points[0])

    def jumped(self, values, candidates=None) -> list:
        """The values at the last point after the master wrote inputs there: the slots
        whose value changed (a discontinuity; among ``candidates``, the slots that can
        jump, when given) begin again, the others keep their history. Returns the slots
        that jumped."""
        last = self.points[-1]
        changed = [
            k
            for k, (a, b) in enumerate(zip(last, values, strict=True))
            if a != b and (candidates is None or k in candidates)
        ]
        self.points[-1] = list(values)
        for k in changed:
            self.depth[k] = 1
        return changed

    def push(self, time_s: float, values) -> None:
        """The values at ``time_s``, a step after the last point."""
        self.times.append(time_s)
        self.points.append(list(values))
        top = self.order + 1
        self.depth = [d + 1 if d < top else top for d in self.depth]
        if len(self.times) > top:
            del self.times[0], self.points[0]

    def measured(self) -> list:
        """The slots whose deviation measures an error: those with two points or more
        (with one, nothing is known of how they move), every slot when constant."""
        if not self.order:
            return list(range(len(self.depth)))
        return [k for k, d in enumerate(self.depth) if d > 1]

    def weights(self, t: float, h: float, taylor: bool = False) -> StepWeights:
        """The weights of the step [t, t + h] (t the last point of the history); with
        ``taylor`` the derivatives at t too."""
        return StepWeights(self, t, h, taylor)


class StepWeights:
    """The polynomials of one step [t, t + h]: ``mean`` and ``end`` of every output slot
    extrapolated from its points, and ``interpolated``, the mean of the polynomial through
    a slot's points and its new value at t + h."""

    def __init__(self, history: History, t: float, h: float, taylor: bool = False):
        times, points, depth, order = history.times, history.points, history.depth, history.order
        self.depth, self.points = depth, points
        self.forward = {}  # depth -> (weights, the points before the new value)
        by_depth = {}
        for d in set(depth):
            mean_w, end_w = step_weights(times[-d:], t, h)
            by_depth[d] = (combine(mean_w, points[-d:]), combine(end_w, points[-d:]))
            back = min(order, d)
            self.forward[d] = (
                step_weights(times[-back:] + [t + h] if back else [t + h], t, h)[0],
                points[-back:] if back else [],
            )
        if taylor:  # the derivatives at t, for the FMUs that take them
            self.slopes = {}  # depth -> (y' weights, y'' weights) of the extrapolation
            self.forward_slopes = {}  # depth -> the same through the points and t + h
            for d in set(depth):
                self.slopes[d] = derivative_weights(times[-d:], t)
                back = min(order, d)
                self.forward_slopes[d] = derivative_weights(
                    (times[-back:] if back else []) + [t + h], t
                )
        if len(by_depth) == 1:
            ((self.mean, self.end),) = by_depth.values()
        else:
            self.mean = [by_depth[d][0][k] for k, d in enumerate(depth)]
            self.end = [by_depth[d][1][k] for k, d in enumerate(depth)]

    def taylor(self, slot: int) -> tuple:
        """(y, y', y'') at t of the polynomial extrapolated for the slot (y its last point)."""
        d = self.depth[slot]
        w1, w2 = self.slopes[d]
        points = self.points[-d:]
        return (
            points[-1][slot],
            sum(w * p[slot] for w, p in zip(w1, points, strict=True)),
            sum(w * p[slot] for w, p in zip(w2, points, strict=True)),
        )

    def taylor_through(self, slot: int, new: float) -> tuple:
        """(y, y', y'') at t of the polynomial through the slot's points and ``new`` at
        t + h (the interpolation of a source that has stepped)."""
        d = self.depth[slot]
        w1, w2 = self.forward_slopes[d]
        points = self.forward[d][1]
        # the weights have one entry more than the points: the last one is new's
        first = w1[-1] * new + sum(w * p[slot] for w, p in zip(w1, points, strict=False))
        second = w2[-1] * new + sum(w * p[slot] for w, p in zip(w2, points, strict=False))
        return self.points[-1][slot], first, second

    def interpolated(self, slot: int, new: float) -> float:
        """The mean over the step of the polynomial through the slot's points and ``new``
        at t + h."""
        w, points = self.forward[self.depth[slot]]
        value = w[-1] * new
        for wj, p in zip(w, points, strict=False):
            value += wj * p[slot]
        return value
