"""SUNDIALS CVODE for the ``model-exchange`` algorithm: BDF (variable order 1 to 5, error
controlled) with Newton iteration and a dense direct linear solver, and root finding for
the state events, through the ctypes bindings fmpy ships (``fmpy.sundials``, SUNDIALS 7;
docs/decisions.md says why CVODE). The few functions fmpy leaves unbound (the statistics,
the clean-up, the error handlers) are bound here from the same libraries.

The right-hand side and the root function are given as functions of (t, x, out), x and out
ctypes double pointers into CVODE's own vectors (no copy). An exception raised in one of
them is kept and raised again from ``advance``; CVODE is told the evaluation failed,
recoverably for ``Recoverable`` (CVODE then retries a smaller step: what FMI 2.0 asks of a
host after fmi2Discard), unrecoverably otherwise. CVODE's own errors become ``SolverError``
with its message (its handler prints nothing).
"""

from __future__ import annotations

from ctypes import (
    CFUNCTYPE,
    POINTER,
    byref,
    c_char_p,
    c_int,
    c_long,
    c_void_p,
    create_string_buffer,
)

from fmpy.sundials.cvode import (
    CV_BDF,
    CV_NORMAL,
    CV_ROOT_RETURN,
    CVode,
    CVodeCreate,
    CVodeFree,
    CVodeGetRootInfo,
    CVodeInit,
    CVodeReInit,
    CVodeRootInit,
    CVodeSetMaxNumSteps,
    CVodeSetNoInactiveRootWarn,
    CVodeSVtolerances,
    CVRhsFn,
    CVRootFn,
)
from fmpy.sundials.cvode_ls import CVodeSetLinearSolver
from fmpy.sundials.libraries import sundials_core, sundials_cvode
from fmpy.sundials.nvector_serial import NV_DATA_S, N_VDestroy_Serial, N_VNew_Serial
from fmpy.sundials.sundials_context import SUNContext_Create
from fmpy.sundials.sundials_types import SUN_COMM_NULL, SUNContext, realtype
from fmpy.sundials.sundials_version import SUNDIALSGetVersionNumber
from fmpy.sundials.sunlinsol_dense import SUNLinSol_Dense
from fmpy.sundials.sunmatrix_dense import SUNDenseMatrix

MAX_STEPS = 100_000  # steps per advance: a bound instead of a hang
STATISTICS = {
    "steps": "CVodeGetNumSteps",
    "rhs_evaluations": "CVodeGetNumRhsEvals",
    "root_evaluations": "CVodeGetNumGEvals",
    "error_test_failures": "CVodeGetNumErrTestFails",
    "jacobian_evaluations": "CVodeGetNumJacEvals",
    "jacobian_rhs_evaluations": "CVodeGetNumLinRhsEvals",
}  # its finite differences
# SUNErrHandlerFn(line, function, file, message, code, user data, context)
ERROR_HANDLER = CFUNCTYPE(None, c_int, c_char_p, c_char_p, c_char_p, c_int, c_void_p, c_void_p)


def _bound(library, name: str, restype, *argtypes):
    function = getattr(library, name)
    function.restype, function.argtypes = restype, argtypes
    return function


_COUNT = {
    key: _bound(sundials_cvode, name, c_int, c_void_p, POINTER(c_long))
    for key, name in STATISTICS.items()
}
_CLEAR_HANDLERS = _bound(sundials_core, "SUNContext_ClearErrHandlers", c_int, c_void_p)
_PUSH_HANDLER = _bound(
    sundials_core, "SUNContext_PushErrHandler", c_int, c_void_p, ERROR_HANDLER, c_void_p
)
_FREE_CONTEXT = _bound(sundials_core, "SUNContext_Free", c_int, POINTER(c_void_p))
_FREE_MATRIX = _bound(sundials_core, "SUNMatDestroy", None, c_void_p)
_FREE_SOLVER = _bound(sundials_core, "SUNLinSolFree", c_int, c_void_p)


def version() -> str:
    """The SUNDIALS version fmpy ships, e.g. "7.5.0"."""
    numbers = [c_int() for _ in range(3)]
    label = create_string_buffer(8)
    SUNDIALSGetVersionNumber(*(byref(n) for n in numbers), label, 8)
    return ".".join(str(n.value) for n in numbers)


SOLVER = (
    f"SUNDIALS {version()} CVODE: BDF (orders 1-5), Newton with a dense direct solver, root "
    "finding (fmpy.sundials)"
)


class Recoverable(Exception):
    """An evaluation the solver may retry with a smaller step (fmi2Discard)."""


class SolverError(RuntimeError):
    """CVODE gave up: its flag and message."""


class Cvode:
    """One CVODE solver of ``n`` states and ``nz`` root functions. ``rhs(t, x, dx)`` and
    ``roots(t, x, z)`` fill dx and z; ``atol``: the absolute tolerance of each state (n
    floats), ``rtol`` the relative one. ``x`` points at the states after ``advance``."""

    description = SOLVER  # for reports

    def __init__(self, n: int, nz: int, rhs, roots, t0: float, x0, rtol: float, atol):
        self.n, self.nz, self.rtol = n, nz, rtol
        self._rhs, self._roots = rhs, roots
        self.failure: BaseException | None = None
        self.message = ""
        self.context = SUNContext()
        self._check(SUNContext_Create(SUN_COMM_NULL, byref(self.context)), "SUNContext_Create")
        self._handler = ERROR_HANDLER(self._error)
        _CLEAR_HANDLERS(self.context)
        _PUSH_HANDLER(self.context, self._handler, None)
        self.y = N_VNew_Serial(n, self.context)
        self.abstol = N_VNew_Serial(n, self.context)
        self.x, self._atol = NV_DATA_S(self.y), NV_DATA_S(self.abstol)
        self._set(x0, atol)
        self.memory = CVodeCreate(CV_BDF, self.context)
        self._f, self._g = CVRhsFn(self._call_rhs), CVRootFn(self._call_roots)
        self._check(CVodeInit(self.memory, self._f, t0, self.y), "CVodeInit")
        self._check(CVodeSVtolerances(self.memory, rtol, self.abstol), "CVodeSVtolerances")
        if nz:
            self._check(CVodeRootInit(self.memory, nz, self._g), "CVodeRootInit")
            self._check(CVodeSetNoInactiveRootWarn(self.memory), "CVodeSetNoInactiveRootWarn")
        self.matrix = SUNDenseMatrix(n, n, self.context)
        self.solver = SUNLinSol_Dense(self.y, self.matrix, self.context)
        self._check(
            CVodeSetLinearSolver(self.memory, self.solver, self.matrix), "CVodeSetLinearSolver"
        )
        self._check(CVodeSetMaxNumSteps(self.memory, MAX_STEPS), "CVodeSetMaxNumSteps")
        self._found = (c_int * max(nz, 1))()
        self.t = realtype(t0)

    @property
    def time(self) -> float:
        """The time reached."""
        return self.t.value

    def _error(self, line, function, file, message, code, data, context) -> None:
        self.message = (message or b"").decode("utf-8", "replace")

    def _check(self, flag: int, call: str) -> None:
        if flag < 0:
            raise SolverError(
                f"{call} failed (flag {flag}){': ' if self.message else ''}{self.message}"
            )

    def _set(self, x, atol) -> None:
        for i in range(self.n):
            self.x[i] = x[i]
            self._atol[i] = atol[i]

    # ------------------------------------------------------------------ the callbacks
    def _call_rhs(self, t, y, ydot, _data) -> int:
        return self._guard(self._rhs, t, NV_DATA_S(y), NV_DATA_S(ydot))

    def _call_roots(self, t, y, gout, _data) -> int:
        return self._guard(self._roots, t, NV_DATA_S(y), gout)

    def _guard(self, fn, t, x, out) -> int:
        try:
            fn(t, x, out)
            return 0
        except Recoverable as exc:
            self.failure = exc  # kept in case CVODE gives up after it
            return 1
        except BaseException as exc:  # raised again from advance
            self.failure = exc
            return -1

    # ------------------------------------------------------------------ driving it
    def advance(self, tout: float) -> tuple[float, list[int]]:
        """Integrate towards tout (CVODE may step past it and interpolate there): the time
        reached, tout or a root's, and the indices of the root functions that changed sign
        there (none at tout)."""
        self.failure, self.message = None, ""
        flag = CVode(self.memory, tout, self.y, byref(self.t), CV_NORMAL)
        failure, self.failure = self.failure, None
        if failure is not None and (flag < 0 or not isinstance(failure, Recoverable)):
            raise failure
        if flag < 0:
            raise SolverError(
                f"CVODE could not go on at t={self.t.value:.9g} s (flag {flag})"
                f"{': ' if self.message else ''}{self.message}"
            )
        if flag == CV_ROOT_RETURN:
            self._check(CVodeGetRootInfo(self.memory, self._found), "CVodeGetRootInfo")
            return self.t.value, [i for i in range(self.nz) if self._found[i]]
        return self.t.value, []

    def reinit(self, t: float, x, atol) -> None:
        """Start again at t from x (after an event: the method's history is discarded)."""
        self._set(x, atol)
        self._check(CVodeReInit(self.memory, t, self.y), "CVodeReInit")
        self._check(CVodeSVtolerances(self.memory, self.rtol, self.abstol), "CVodeSVtolerances")

    def statistics(self) -> dict:
        """CVODE's counters since the last start (``reinit`` sets them to 0)."""
        out = {}
        for key, function in _COUNT.items():
            value = c_long(0)
            out[key] = int(value.value) if function(self.memory, byref(value)) == 0 else 0
        return out

    def free(self) -> None:
        if self.memory is None:
            return
        CVodeFree(byref(c_void_p(self.memory)))
        self.memory = None
        _FREE_SOLVER(self.solver)
        _FREE_MATRIX(self.matrix)
        N_VDestroy_Serial(self.y)
        N_VDestroy_Serial(self.abstol)
        _FREE_CONTEXT(byref(self.context))
