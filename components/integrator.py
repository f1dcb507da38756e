"""Fixed-step classical Runge-Kutta (RK4), global error O(h^4).

The state is a list of floats (what the FMUs integrate: the stage arithmetic on
Python floats), a float, or any vector type with ``+`` and multiplication by a
float, such as the tool's numpy arrays; this module needs neither.
"""

from __future__ import annotations

import math
from typing import Any, Callable

Derivative = Callable[[float, Any], Any]
MAX_SUBSTEPS = 100_000  # per call of advance: a bound instead of a hang


def rk4_step(f: Derivative, t: float, x, h: float):
    """One RK4 step; for a list state ``f`` must return a list too."""
    if isinstance(x, list):
        return rk4_step_list(f, t, x, h)
    k1 = f(t, x)
    k2 = f(t + 0.5 * h, x + 0.5 * h * k1)
    k3 = f(t + 0.5 * h, x + 0.5 * h * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_step_list(f: Callable[[float, list], list], t: float, x: list, h: float) -> list:
    """RK4 on a list of floats: the same operations in the same order as rk4_step."""
    hh = 0.5 * h
    k1 = f(t, x)
    k2 = f(t + hh, [a + hh * b for a, b in zip(x, k1)])
    k3 = f(t + hh, [a + hh * b for a, b in zip(x, k2)])
    k4 = f(t + h, [a + h * b for a, b in zip(x, k3)])
    h6 = h / 6.0
    return [a + h6 * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]


def advance(f: Derivative, t: float, x, duration: float, max_step: float):
    """Integrate over ``duration`` with equal RK4 steps no longer than ``max_step``."""
    if duration <= 0.0:
        return x
    if not (max_step > 0.0 and math.isfinite(duration)):
        raise ValueError(f"cannot integrate {duration!r} s with steps of {max_step!r} s")
    n = max(1, math.ceil(duration / max_step - 1e-9))
    if n > MAX_SUBSTEPS:
        raise ValueError(
            f"{duration:g} s in steps of at most {max_step:g} s needs {n:.3g} RK4 "
            f"steps (more than {MAX_SUBSTEPS}): the internal step is too small"
        )
    h = duration / n
    step = rk4_step_list if isinstance(x, list) else rk4_step
    for i in range(n):
        x = step(f, t + i * h, x, h)
    return x
