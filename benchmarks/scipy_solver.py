"""scipy's solve_ivp methods behind the ``model-exchange`` algorithm's solver interface (that
of cruisefmu.cosim.algorithms.cvode.Cvode), for the comparison of benchmarks/model_exchange.py
and docs/decisions.md. What CVODE does and scipy leaves to its user is written here: the
method's ``OdeSolver`` stepped across communication points (no restart at each: what that
costs, ``SolveIvp`` below shows), its dense output interpolated at them, the event
indicators' sign changes located on the dense output with brentq and the event taken just
past the root (brentq's root may lie before the crossing: the mode chosen there would be the
old one, and the same root found again at once), and an indicator that is zero where the
integration starts left out until it moves (a command held at its limit: found again at
once, without end). ``Lsoda``, ``Bdf``, ``Rk45``: the algorithm with each method;
``IvpLsoda``, ``IvpBdf``, ``IvpRk45``: with ``solve_ivp`` called once per communication
interval instead (``SolveIvp``)."""
from __future__ import annotations

import ctypes

import numpy as np
from scipy.integrate import BDF, LSODA, RK45, solve_ivp
from scipy.optimize import brentq

from cruisefmu.cosim.algorithms.model_exchange import ModelExchange

METHODS = {"LSODA": LSODA, "BDF": BDF, "RK45": RK45}
PAST = 1e-12   # s after a located root: the point the event is taken at (relative, >= 1e-12 s)


class ScipySolver:
    """The interface of ``Cvode`` over one of scipy's methods (``method``)."""
    method_name = "LSODA"

    def __init__(self, n, nz, rhs, roots, t0, x0, rtol, atol, method=None):
        method = method or self.method_name
        self.n, self.nz, self.method = n, nz, METHODS[method]
        self._rhs_c, self._roots_c = rhs, roots
        self.rtol = rtol
        self.y = np.zeros(max(n, 1))
        self.x = ctypes.cast(self.y.ctypes.data, ctypes.POINTER(ctypes.c_double))
        self.rhs_evaluations = self.root_evaluations = self.steps = 0
        self.reinit(t0, x0, atol)

    def _f(self, t, y):
        self.rhs_evaluations += 1
        y = np.ascontiguousarray(y, dtype=float)
        dy = np.empty(self.n)
        self._rhs_c(t, ctypes.cast(y.ctypes.data, ctypes.POINTER(ctypes.c_double)),
                    ctypes.cast(dy.ctypes.data, ctypes.POINTER(ctypes.c_double)))
        return dy

    def _g(self, t, y) -> np.ndarray:
        self.root_evaluations += 1
        y = np.ascontiguousarray(y, dtype=float)
        z = np.empty(max(self.nz, 1))
        self._roots_c(t, ctypes.cast(y.ctypes.data, ctypes.POINTER(ctypes.c_double)),
                      ctypes.cast(z.ctypes.data, ctypes.POINTER(ctypes.c_double)))
        return z[:self.nz]

    def reinit(self, t, x, atol) -> None:
        self.steps = self.rhs_evaluations = self.root_evaluations = 0   # as CVODE's counters
        self.y[:self.n] = [x[i] for i in range(self.n)]
        self.time = t
        self.solver = self.method(self._f, t, self.y[:self.n].copy(), np.inf, rtol=self.rtol,
                                  atol=np.array([atol[i] for i in range(self.n)]))
        self.z = self._g(t, self.y[:self.n])
        self.active = self.z != 0.0
        self.dense = self.root = None

    def advance(self, tout: float):
        """To tout or the first root before it: (time, indices of the roots found there). A
        root past tout is kept for the next call (CVODE's CV_NORMAL)."""
        while True:
            if self.dense is None:   # the next step of the method, its crossings located
                message = self.solver.step()
                if self.solver.status == "failed":
                    raise RuntimeError(f"{self.method.__name__} failed: {message}")
                self.steps += 1
                self.dense, self.root = self.solver.dense_output(), None
                self._locate(self.dense)
            if self.root is not None and self.root[0] <= tout:
                t, found = self.root
                self.y[:self.n] = self.dense(t)
                self.time = t
                return t, found
            if self.dense.t >= tout:
                self.y[:self.n] = self.dense(tout)
                self.time = tout
                return tout, []
            self.dense = None

    def _locate(self, sol) -> None:
        """The indicators' sign changes over the step ``sol``: ``self.root`` = (the time just
        past the first root, the indicators crossed by then), or the step's end values kept."""
        z_new = self._g(sol.t, sol(sol.t))
        crossed = [i for i in range(self.nz) if self.active[i] and
                   ((self.z[i] <= 0.0 < z_new[i]) or (z_new[i] <= 0.0 < self.z[i]))]
        if crossed:
            times = {i: brentq(lambda s, i=i: self._g(s, sol(s))[i], sol.t_old, sol.t,
                               xtol=1e-14, rtol=4 * np.finfo(float).eps) for i in crossed}
            root = min(times.values())
            t = min(root + max(PAST, PAST * abs(root)), sol.t)
            self.root = (t, sorted(i for i, r in times.items() if r <= t))
        else:
            self.z, self.active = z_new, self.active | (z_new != 0.0)

    def statistics(self) -> dict:
        """Since the last start, as CVODE counts (the method's own right-hand sides)."""
        return {"steps": self.steps, "rhs_evaluations": self.rhs_evaluations,
                "root_evaluations": self.root_evaluations}

    def free(self) -> None:
        self.solver = None


class SolveIvp(ScipySolver):
    """``solve_ivp`` as it is meant to be called: once per communication interval (from
    where the last call ended to tout: a restart, its first step chosen again), the active
    indicators as terminal events, the event taken just past the root on the dense output."""

    def advance(self, tout: float):
        active = [i for i in range(self.nz) if self.active[i]]
        events = [self._event_function(i) for i in active]
        sol = solve_ivp(self._f, (self.time, tout), self.y[:self.n].copy(), method=self.method,
                        rtol=self.rtol, atol=self.atol, events=events or None,
                        dense_output=bool(events))
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp {self.method.__name__} failed: {sol.message}")
        self.steps += len(sol.t) - 1
        found = [i for i, times in zip(active, sol.t_events or []) if len(times)]
        if not found:
            self.y[:self.n], self.time = sol.y[:, -1], tout
            self.z = self._g(tout, self.y[:self.n])
            self.active |= self.z != 0.0
            return tout, []
        root = min(sol.t_events[active.index(i)][0] for i in found)
        t = min(root + max(PAST, PAST * abs(root)), tout)
        self.y[:self.n], self.time = sol.sol(t), t
        return t, found

    def _event_function(self, i: int):
        def g(t, y):
            return self._g(t, y)[i]
        g.terminal = True
        return g

    def reinit(self, t, x, atol) -> None:
        self.steps = self.rhs_evaluations = self.root_evaluations = 0
        self.y[:self.n] = [x[i] for i in range(self.n)]
        self.time, self.atol = t, np.array([atol[i] for i in range(self.n)])
        self.z = self._g(t, self.y[:self.n])
        self.active = self.z != 0.0


def _with(method: str, solver_class=ScipySolver, how: str = "OdeSolver, stepped"):
    solver = type(f"{solver_class.__name__}{method}", (solver_class,), {
        "method_name": method, "description": f"scipy {method} ({how})"})
    suffix = method.lower() if solver_class is ScipySolver else f"ivp-{method.lower()}"
    return type(method.capitalize(), (ModelExchange,), {"solver_class": solver,
                                                       "name": f"model-exchange-{suffix}"})


Lsoda, Bdf, Rk45 = (_with(m) for m in ("LSODA", "BDF", "RK45"))
IvpLsoda, IvpBdf, IvpRk45 = (_with(m, SolveIvp, "solve_ivp at each communication point")
                             for m in ("LSODA", "BDF", "RK45"))
