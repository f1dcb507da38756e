"""Typed FMI 2.0 Co-Simulation calls into one loaded FMU binary, returning the status.

fmpy loads the library and instantiates (``FMU2Slave``); the calls after that go
through the functions of its public ``dll`` with the C signatures of the FMI 2.0
headers, so no fmpy wrapper checks, logs or raises on the way. The three calls of every
communication step are also given as bare pointers (``fast``): ctypes objects in, no
argument conversion, and the GIL kept (a Python FMU would take it straight back).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from ctypes import POINTER, c_double, c_int, c_size_t, c_uint, c_void_p

STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
OK, WARNING, DISCARD, ERROR, FATAL = range(5)
TERMINATED = 3  # fmi2StatusKind fmi2Terminated

_SIGNATURES = {  # argument types after the fmi2Component
    "fmi2SetupExperiment": (c_int, c_double, c_double, c_int, c_double),
    "fmi2EnterInitializationMode": (),
    "fmi2ExitInitializationMode": (),
    "fmi2Terminate": (),
    "fmi2Reset": (),
    "fmi2SetReal": (POINTER(c_uint), c_size_t, POINTER(c_double)),
    "fmi2GetReal": (POINTER(c_uint), c_size_t, POINTER(c_double)),
    "fmi2DoStep": (c_double, c_double, c_int),
    "fmi2GetBooleanStatus": (c_int, POINTER(c_int)),
    "fmi2GetFMUstate": (POINTER(c_void_p),),
    "fmi2SetFMUstate": (c_void_p,),
    "fmi2FreeFMUstate": (POINTER(c_void_p),),
    "fmi2SetRealInputDerivatives": (POINTER(c_uint), c_size_t, POINTER(c_int), POINTER(c_double)),
}
OPTIONAL = (
    "fmi2GetBooleanStatus",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SetRealInputDerivatives",
)
"""Calls a binary may lack: the status query, and those its capability flags make optional."""


def status_name(status: int) -> str:
    return STATUS[status] if 0 <= status < len(STATUS) else str(status)


def _address(dll, name: str) -> int:
    """The address of the library's function ``name`` (a symbol the loader resolved)."""
    address = ctypes.cast(dll[name], c_void_p).value
    assert address is not None, f"{name} resolved to NULL"
    return address


def typed_functions(dll, signatures: dict, optional=()) -> dict:
    """name -> the library's function with its C signature (an fmiXStatus, the instance,
    then ``signatures[name]``); AttributeError naming the ones missing, but ``optional``."""
    typed = {}
    for name, args in signatures.items():
        try:
            function = dll[name]  # a new pointer object: fmpy's own stays as fmpy set it
        except AttributeError:
            continue
        function.restype, function.argtypes = c_int, (c_void_p, *args)
        typed[name] = function
    missing = [n for n in signatures if n not in typed and n not in optional]
    if missing:
        raise AttributeError(f"the binary does not export {', '.join(missing)}")
    return typed


class Buffers:
    """Preallocated ctypes arrays for one batched fmi2SetReal/fmi2GetReal: ``vr`` (value
    references), ``size`` and ``value``; ``value`` may be given, a view into a larger array."""

    def __init__(self, vrs, value=None):
        self.n = len(vrs)
        self.size = c_size_t(self.n)
        self.vr = (c_uint * self.n)(*vrs)
        self.value = (c_double * self.n)() if value is None else value


class Calls:
    """The FMI functions of one library, bound to one component. Each method returns the
    fmi2Status as an int; ``set_real``/``get_real``/``do_step`` are also bare pointers
    (``fast_*``) for the stepping loop. ``step``: fmi2DoStep is required (a Co-Simulation
    instance); without it ``fast_do_step`` is None where the binary has none (Model Exchange)."""

    # the functions without arguments (fmi3.Calls3: FMI 3.0's)
    EXIT, TERMINATE, RESET = "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset"

    def __init__(self, dll, component: int, step: bool = True):
        self.component = c_void_p(component)
        optional = set(OPTIONAL) | (set() if step else {"fmi2DoStep"})
        self._typed = typed_functions(dll, _SIGNATURES, optional=optional)
        self._dll = dll
        bare = ctypes.PYFUNCTYPE(c_int)
        # the step's calls: ctypes pointers here, Python functions in fmi3.Calls3
        self.fast_set_real: Callable[..., int] = bare(_address(dll, "fmi2SetReal"))
        self.fast_get_real: Callable[..., int] = bare(_address(dll, "fmi2GetReal"))
        self.fast_do_step: Callable[..., int] | None = (
            bare(_address(dll, "fmi2DoStep")) if "fmi2DoStep" in self._typed else None
        )

    def setup_experiment(self, start_time: float, stop_time: float | None = None) -> int:
        return self._typed["fmi2SetupExperiment"](
            self.component,
            0,
            0.0,
            start_time,
            int(stop_time is not None),
            0.0 if stop_time is None else stop_time,
        )

    def enter_initialization_mode(self) -> int:
        return self._typed["fmi2EnterInitializationMode"](self.component)

    def exit_initialization_mode(self) -> int:
        return self._typed[self.EXIT](self.component)

    def terminate(self) -> int:
        return self._typed[self.TERMINATE](self.component)

    def reset(self) -> int:
        return self._typed[self.RESET](self.component)

    def set_real(self, vrs, values) -> int:
        return self._typed["fmi2SetReal"](self.component, vrs, len(vrs), values)

    def get_real(self, vrs, values) -> int:
        return self._typed["fmi2GetReal"](self.component, vrs, len(vrs), values)

    def input_derivatives_call(self):
        """fmi2SetRealInputDerivatives as a bare pointer (component, vr, n, order, value:
        ctypes objects), or None where the binary has none."""
        if "fmi2SetRealInputDerivatives" not in self._typed:
            return None
        address = ctypes.cast(self._dll["fmi2SetRealInputDerivatives"], c_void_p).value
        return ctypes.PYFUNCTYPE(c_int)(address) if address else None

    def get_state(self, state: c_void_p) -> int:
        """fmi2GetFMUstate into ``state`` (a new state when its value is None, else the one
        it holds, overwritten)."""
        return self._typed["fmi2GetFMUstate"](self.component, ctypes.byref(state))

    def set_state(self, state: c_void_p) -> int:
        return self._typed["fmi2SetFMUstate"](self.component, state)

    def free_state(self, state: c_void_p) -> int:
        return self._typed["fmi2FreeFMUstate"](self.component, ctypes.byref(state))

    def has(self, name: str) -> bool:
        """Whether the binary exports the FMI function ``name``."""
        return name in self._typed

    def terminated(self) -> bool:
        """fmi2GetBooleanStatus(fmi2Terminated); False where the FMU cannot answer."""
        function = self._typed.get("fmi2GetBooleanStatus")
        if function is None:
            return False
        value = c_int(0)
        return function(self.component, TERMINATED, ctypes.byref(value)) == OK and bool(value.value)
