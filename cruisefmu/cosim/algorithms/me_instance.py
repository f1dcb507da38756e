"""A Model Exchange instance for the ``model-exchange`` algorithm: an ``Instance`` (the
calls the master and the initializers make, the log, the failures) instantiated with
fmuType fmi2ModelExchange, and the Model Exchange calls as bare pointers (``fast_*``) and
typed methods, each raising ``FmuCallError`` for a status worse than fmi2Warning.

It knows which FMI 2.0 mode it is in: ``set`` of a parameter (or of an input that is not
continuous) while the FMU is in continuousTimeMode enters event mode first, since FMI 2.0
takes those only at an event; the algorithm then runs the event iteration (its
``inputs_changed``) before it integrates again.
"""

from __future__ import annotations

import ctypes
from ctypes import POINTER, byref, c_double, c_int, c_size_t, c_void_p

from fmpy.fmi2 import FMU2Model

from ..fmi2 import WARNING
from ..instance import Instance

EVENT, CONTINUOUS = "eventMode", "continuousTimeMode"


class EventInfo(ctypes.Structure):
    """fmi2EventInfo."""

    _fields_ = [
        ("newDiscreteStatesNeeded", c_int),
        ("terminateSimulation", c_int),
        ("nominalsOfContinuousStatesChanged", c_int),
        ("valuesOfContinuousStatesChanged", c_int),
        ("nextEventTimeDefined", c_int),
        ("nextEventTime", c_double),
    ]


_SIGNATURES = {  # argument types after the fmi2Component
    "fmi2SetTime": (c_double,),
    "fmi2SetContinuousStates": (c_void_p, c_size_t),
    "fmi2GetContinuousStates": (c_void_p, c_size_t),
    "fmi2GetDerivatives": (c_void_p, c_size_t),
    "fmi2GetEventIndicators": (c_void_p, c_size_t),
    "fmi2GetNominalsOfContinuousStates": (c_void_p, c_size_t),
    "fmi2EnterEventMode": (),
    "fmi2EnterContinuousTimeMode": (),
    "fmi2NewDiscreteStates": (POINTER(EventInfo),),
    "fmi2CompletedIntegratorStep": (c_int, POINTER(c_int), POINTER(c_int)),
}


class ModelExchangeInstance(Instance):
    """One FMU of the system instantiated for Model Exchange; ``nx`` states, ``nz`` event
    indicators, ``continuous_inputs`` (the inputs fmi2SetReal takes in continuousTimeMode)."""

    fmu_class = FMU2Model
    interface = "modelExchange"

    def __init__(self, name: str, system, log_all: bool = True):
        super().__init__(name, system, log_all)
        md = self.info.description
        self.nx, self.nz = md.numberOfContinuousStates, md.numberOfEventIndicators
        self.continuous_inputs = {
            v.name
            for v in md.modelVariables
            if v.causality == "input" and v.variability == "continuous"
        }
        self.mode: str | None = None  # initialization until exit_initialization_mode
        dll = self.fmu.dll
        self._typed = {}
        for call, args in _SIGNATURES.items():
            function = dll[call]
            function.restype, function.argtypes = c_int, (c_void_p, *args)
            self._typed[call] = function
        bare = ctypes.PYFUNCTYPE(c_int)
        pointer = lambda call: bare(ctypes.cast(dll[call], c_void_p).value or 0)  # noqa: E731
        self.fast_set_time = pointer("fmi2SetTime")
        self.fast_set_states = pointer("fmi2SetContinuousStates")
        self.fast_derivatives = pointer("fmi2GetDerivatives")
        self.fast_indicators = pointer("fmi2GetEventIndicators")
        self.info_buffer = EventInfo()

    def _call(self, call: str, *args) -> None:
        status = self._typed[call](self.component, *args)
        if status > WARNING:
            self.fail(call, status)

    # ------------------------------------------------------------------ modes
    def exit_initialization_mode(self) -> None:
        super().exit_initialization_mode()
        self.mode = EVENT

    def enter_event_mode(self) -> None:
        if self.mode != EVENT:
            self._call("fmi2EnterEventMode")
            self.mode = EVENT

    def enter_continuous_time_mode(self) -> None:
        self._call("fmi2EnterContinuousTimeMode")
        self.mode = CONTINUOUS

    def new_discrete_states(self) -> EventInfo:
        info = self.info_buffer
        self._call("fmi2NewDiscreteStates", byref(info))
        return info

    def completed_integrator_step(self) -> tuple[bool, bool]:
        enter, terminate = c_int(0), c_int(0)
        self._call("fmi2CompletedIntegratorStep", 1, byref(enter), byref(terminate))
        return bool(enter.value), bool(terminate.value)

    def set(self, variable: str, value: float) -> None:
        """fmi2SetReal; a parameter or a discrete input in continuousTimeMode: at an event."""
        if self.mode == CONTINUOUS and variable not in self.continuous_inputs:
            self.enter_event_mode()
        super().set(variable, value)

    # ------------------------------------------------------------------ states
    def states(self, out, offset: int = 0) -> None:
        """fmi2GetContinuousStates into out[offset:offset + nx] (a ctypes double array)."""
        self._call("fmi2GetContinuousStates", ctypes.addressof(out) + 8 * offset, self.nx)

    def nominals(self, out, offset: int = 0) -> None:
        self._call("fmi2GetNominalsOfContinuousStates", ctypes.addressof(out) + 8 * offset, self.nx)

    def reset(self) -> bool:
        """Never kept by a pool for another run: freed (an instance of this interface is
        not what a Co-Simulation run would take)."""
        return False
