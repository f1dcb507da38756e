"""Small root-finders for the trim, in numpy and plain Python (a run imports no scipy).

``newton``: a damped Newton method on a square system of a few equations, with a
forward-difference Jacobian and a backtracking line search on the residual norm
(Dennis & Schnabel, Numerical Methods for Unconstrained Optimization, 6.3).
``bracketed_root``: a scalar root inside a sign-changing bracket, by Illinois
regula falsi safeguarded with bisection (the bracket always shrinks, at least
geometrically every other step).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class NewtonResult:
    x: np.ndarray
    residual: float  # max |F(x)|
    converged: bool
    iterations: int
    message: str


def newton(
    residual: Callable[[np.ndarray], np.ndarray],
    guess: Sequence[float],
    typical: Sequence[float],
    xtol: float = 1e-13,
    max_iter: int = 60,
) -> NewtonResult:
    """Solve F(x) = 0 from ``guess``; ``typical`` are the unknowns' magnitudes (their scale
    for the differences and the step test). Converged when a full Newton step changes no
    unknown by more than ``xtol`` times max(|x_i|, typical_i), or F(x) = 0 exactly."""
    x = np.array(guess, dtype=float)
    scale = np.maximum(np.abs(np.asarray(typical, dtype=float)), _EPS)
    f = np.asarray(residual(x), dtype=float)
    for k in range(1, max_iter + 1):
        norm = float(np.dot(f, f))
        if norm == 0.0:
            return NewtonResult(x, 0.0, True, k - 1, "the residual is zero")
        if not math.isfinite(norm):
            return NewtonResult(
                x, math.inf, False, k - 1, "the equations gave a non-finite value on the way"
            )
        jac = np.empty((f.size, x.size))
        for j in range(x.size):  # forward differences, step sqrt(eps) relative
            h = math.sqrt(_EPS) * max(abs(x[j]), scale[j])
            xj = x.copy()
            xj[j] += h
            jac[:, j] = (np.asarray(residual(xj), dtype=float) - f) / (xj[j] - x[j])
        try:
            step = np.linalg.solve(jac, -f)
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(jac, -f, rcond=None)[0]
        if not np.all(np.isfinite(step)):
            return NewtonResult(
                x, float(np.max(np.abs(f))), False, k, "the Jacobian of the equations is singular"
            )
        small = bool(np.all(np.abs(step) <= xtol * np.maximum(np.abs(x), scale)))
        t = 1.0
        while True:  # backtrack until the squared residual decreases (Armijo, c = 1e-4)
            trial = x + t * step
            ft = np.asarray(residual(trial), dtype=float)
            nt = float(np.dot(ft, ft))
            if math.isfinite(nt) and nt <= (1.0 - 2e-4 * t) * norm:
                break
            t *= 0.5
            if t < 1e-10:
                break
        if t < 1e-10:  # no decrease along the Newton direction
            if small:  # already at the rounding floor of F
                return NewtonResult(
                    x, float(np.max(np.abs(f))), True, k, "the step is below the tolerance"
                )
            return NewtonResult(
                x,
                float(np.max(np.abs(f))),
                False,
                k,
                "the iteration is not making progress (the residual stopped "
                f"decreasing at {math.sqrt(norm):.3g})",
            )
        x, f = trial, ft
        if small and t == 1.0:
            return _polished(residual, jac, x, f, k)
    return NewtonResult(
        x,
        float(np.max(np.abs(f))),
        False,
        max_iter,
        f"no convergence in {max_iter} Newton iterations",
    )


def _polished(residual, jac, x, f, k) -> NewtonResult:
    """Up to two more steps with the last Jacobian, each kept only if it lowers max |F|:
    the converged point at the rounding floor of F."""
    best = float(np.max(np.abs(f)))
    for _ in range(2):
        if best == 0.0:
            break
        trial = x + np.linalg.lstsq(jac, -f, rcond=None)[0]
        ft = np.asarray(residual(trial), dtype=float)
        worst = float(np.max(np.abs(ft)))
        if not worst < best:
            break
        x, f, best = trial, ft, worst
    return NewtonResult(x, best, True, k, "the step is below the tolerance")


def bracketed_root(
    f: Callable[[float], float], lo: float, hi: float, xtol: float = 1e-14, max_iter: int = 200
) -> float:
    """x in [lo, hi] with f(x) = 0 (to within xtol in x), given f(lo) and f(hi) of opposite
    signs (ValueError otherwise, naming both values)."""
    a, b = float(lo), float(hi)
    fa, fb = f(a), f(b)
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    if not (math.isfinite(fa) and math.isfinite(fb)) or (fa > 0.0) == (fb > 0.0):
        raise ValueError(f"f({a:g}) = {fa:g} and f({b:g}) = {fb:g} do not bracket a root")
    ga, gb = fa, fb  # the values the secant uses: the Illinois rule halves a stale end's
    side = 0  # which end stayed the last time (-1: a, 1: b)
    checkpoint, since = abs(b - a), 0  # bisect when 3 steps did not halve the bracket
    for _ in range(max_iter):
        if abs(b - a) <= xtol:
            break
        since += 1
        if since > 3 and abs(b - a) > 0.5 * checkpoint:
            x, side = 0.5 * (a + b), 0
        else:
            x = b - gb * (b - a) / (gb - ga)  # regula falsi
            if not (min(a, b) < x < max(a, b)):
                x, side = 0.5 * (a + b), 0
        fx = f(x)
        if fx == 0.0:
            return x
        if (fx > 0.0) == (fb > 0.0):  # x replaces b; a stays
            b, fb, gb = x, fx, fx
            ga = 0.5 * ga if side == -1 else fa
            side = -1
        else:  # x replaces a; b stays
            a, fa, ga = x, fx, fx
            gb = 0.5 * gb if side == 1 else fb
            side = 1
        if abs(b - a) <= 0.5 * checkpoint:
            checkpoint, since = abs(b - a), 0
    return a if abs(fa) < abs(fb) else b
