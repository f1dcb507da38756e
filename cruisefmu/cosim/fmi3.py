"""Typed FMI 3.0 Co-Simulation calls into one loaded FMU binary, returning the status (the
counterpart of ``fmi2.Calls``, with the same methods).

fmpy loads the library and instantiates (``FMU3Slave``); the calls after that go through
the functions of its public ``dll`` with the C signatures of the FMI 3.0 headers. The three
calls of every communication step are given in the FMI 2.0 shape the algorithms call
(``fast_set_real(component, vr, size, value)``, ``fast_get_real``, ``fast_do_step(component,
t, h, no_prior_state)``): fmi3SetFloat64 and fmi3GetFloat64 with nValues the number of
value references, fmi3DoStep into preallocated results. A step that ends the simulation
(fmi3OK with terminateSimulation true) is reported as ``DISCARD`` with ``terminated()``
true and ``last_successful_time`` the moment it ended, as FMI 2.0 reports it
(cosim/instance.py: ``Instance.step_failed``).
"""

from __future__ import annotations

import ctypes
from ctypes import POINTER, c_bool, c_double, c_size_t, c_uint32, c_void_p

from .fmi2 import DISCARD, OK, Calls, typed_functions

_SIGNATURES = {  # argument types after the fmi3Instance
    "fmi3EnterInitializationMode": (c_bool, c_double, c_double, c_bool, c_double),
    "fmi3ExitInitializationMode": (),
    "fmi3Terminate": (),
    "fmi3Reset": (),
    "fmi3SetFloat64": (POINTER(c_uint32), c_size_t, POINTER(c_double), c_size_t),
    "fmi3GetFloat64": (POINTER(c_uint32), c_size_t, POINTER(c_double), c_size_t),
    "fmi3DoStep": (
        c_double,
        c_double,
        c_bool,
        POINTER(c_bool),
        POINTER(c_bool),
        POINTER(c_bool),
        POINTER(c_double),
    ),
    "fmi3GetFMUState": (POINTER(c_void_p),),
    "fmi3SetFMUState": (c_void_p,),
    "fmi3FreeFMUState": (POINTER(c_void_p),),
}
OPTIONAL = ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState")
"""Calls a binary may lack (canGetAndSetFMUState false)."""
# the FMI 2.0 names the algorithms and the master give the calls -> FMI 3.0's
NAMES = {
    "fmi2SetupExperiment": "fmi3EnterInitializationMode",
    "fmi2EnterInitializationMode": "fmi3EnterInitializationMode",
    "fmi2ExitInitializationMode": "fmi3ExitInitializationMode",
    "fmi2SetReal": "fmi3SetFloat64",
    "fmi2GetReal": "fmi3GetFloat64",
    "fmi2DoStep": "fmi3DoStep",
    "fmi2Terminate": "fmi3Terminate",
    "fmi2Reset": "fmi3Reset",
    "fmi2GetFMUstate": "fmi3GetFMUState",
    "fmi2SetFMUstate": "fmi3SetFMUState",
    "fmi2FreeFMUstate": "fmi3FreeFMUState",
}


class Calls3(Calls):
    """The FMI 3.0 functions of one library, bound to one instance. Each method returns the
    fmi3Status as an int (the numbers of fmi2Status); ``fast_*`` are the step's three calls
    in the shape of FMI 2.0's bare pointers."""

    EXIT, TERMINATE, RESET = "fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset"

    def __init__(self, dll, component: int, step: bool = True):
        self.component = c_void_p(component)
        # step: Co-Simulation (fmi3DoStep required); a Model Exchange instance may lack it
        optional = set(OPTIONAL) | (set() if step else {"fmi3DoStep"})
        self._typed = typed_functions(dll, _SIGNATURES, optional=optional)
        self._start_time = 0.0
        self._event, self._terminate, self._early = c_bool(), c_bool(), c_bool()
        self.last_successful_time = c_double(0.0)
        self._flags = (
            ctypes.byref(self._event),
            ctypes.byref(self._terminate),
            ctypes.byref(self._early),
            ctypes.byref(self.last_successful_time),
        )
        set_float64, get_float64 = self._typed["fmi3SetFloat64"], self._typed["fmi3GetFloat64"]
        do_step = self._typed.get("fmi3DoStep")

        def fast_set_real(component, vr, size, value):
            return set_float64(component, vr, size, value, size)

        def fast_get_real(component, vr, size, value):
            return get_float64(component, vr, size, value, size)

        self.fast_set_real, self.fast_get_real = fast_set_real, fast_get_real
        self.fast_do_step = None if do_step is None else self._stepper(do_step)

    def _stepper(self, do_step):
        """fmi3DoStep in fmi2DoStep's shape: terminateSimulation reported as DISCARD."""
        flags, terminate = self._flags, self._terminate

        def fast_do_step(component, time_s, step_s, no_prior_state):
            status = do_step(component, time_s, step_s, bool(no_prior_state), *flags)
            return DISCARD if status == OK and terminate.value else status

        return fast_do_step

    def setup_experiment(self, start_time: float, stop_time: float | None = None) -> int:
        """No call in FMI 3.0: the start time goes with fmi3EnterInitializationMode."""
        self._start_time, self._stop_time = start_time, stop_time
        return OK

    def enter_initialization_mode(self) -> int:
        stop = getattr(self, "_stop_time", None)
        return self._typed["fmi3EnterInitializationMode"](
            self.component,
            False,
            0.0,
            self._start_time,
            stop is not None,
            0.0 if stop is None else stop,
        )

    def reset(self) -> int:
        self._terminate.value = False
        return super().reset()

    def set_real(self, vrs, values) -> int:
        return self._typed["fmi3SetFloat64"](self.component, vrs, len(vrs), values, len(vrs))

    def get_real(self, vrs, values) -> int:
        return self._typed["fmi3GetFloat64"](self.component, vrs, len(vrs), values, len(vrs))

    def get_state(self, state: c_void_p) -> int:
        """fmi3GetFMUState into ``state`` (a new state when its value is None)."""
        return self._typed["fmi3GetFMUState"](self.component, ctypes.byref(state))

    def set_state(self, state: c_void_p) -> int:
        return self._typed["fmi3SetFMUState"](self.component, state)

    def free_state(self, state: c_void_p) -> int:
        return self._typed["fmi3FreeFMUState"](self.component, ctypes.byref(state))

    def has(self, name: str) -> bool:
        """Whether the binary exports the FMI function ``name`` (FMI 2.0's name or 3.0's)."""
        return NAMES.get(name, name) in self._typed

    def terminated(self) -> bool:
        """The last fmi3DoStep's terminateSimulation: the FMU asks to end the simulation."""
        return bool(self._terminate.value)
