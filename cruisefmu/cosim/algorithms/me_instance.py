"""A Model Exchange instance for the ``model-exchange`` algorithm: an ``Instance`` (the
calls the master and the initializers make, the log, the failures) instantiated with
fmuType fmi2ModelExchange, and the Model Exchange calls as bare pointers (``fast_*``) and
typed methods, each raising ``FmuCallError`` for a status worse than fmi2Warning; an FMI 3.0
FMU's (``ModelExchangeInstance3``, over ``Instance3``) has the same methods over FMI 3.0's
calls, whose C shapes are FMI 2.0's but for the event update (fmi3UpdateDiscreteStates,
given to the algorithm as an fmi2EventInfo).

It knows which FMI 2.0 mode it is in: ``set`` of a parameter (or of an input that is not
continuous) while the FMU is in continuousTimeMode enters event mode first, since FMI 2.0
takes those only at an event; the algorithm then runs the event iteration (its
``inputs_changed``) before it integrates again.
"""

from __future__ import annotations

import ctypes
from ctypes import POINTER, byref, c_bool, c_double, c_int, c_size_t, c_void_p

from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model

from ..fmi2 import WARNING
from ..instance import Instance, Instance3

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


_SIGNATURES = {  # argument types after the fmi2Component (the roles' names: FMI 2.0's)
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
_SIGNATURES3 = {  # FMI 3.0's calls for the same roles, argument types after the fmi3Instance
    "fmi3SetTime": (c_double,),
    "fmi3SetContinuousStates": (c_void_p, c_size_t),
    "fmi3GetContinuousStates": (c_void_p, c_size_t),
    "fmi3GetContinuousStateDerivatives": (c_void_p, c_size_t),
    "fmi3GetEventIndicators": (c_void_p, c_size_t),
    "fmi3GetNominalsOfContinuousStates": (c_void_p, c_size_t),
    "fmi3EnterEventMode": (),
    "fmi3EnterContinuousTimeMode": (),
    "fmi3UpdateDiscreteStates": (POINTER(c_bool),) * 5 + (POINTER(c_double),),
    "fmi3CompletedIntegratorStep": (c_bool, POINTER(c_bool), POINTER(c_bool)),
}
ROLES3 = dict(zip(_SIGNATURES, _SIGNATURES3, strict=True))
"""FMI 2.0's name of each Model Exchange call -> FMI 3.0's."""


class _ModelExchange:
    """What a Model Exchange instance does whatever its FMI version, over ``roles`` (FMI
    2.0's name of each call -> its own) and ``_typed`` (its own name -> the typed function);
    mixed into an ``Instance`` or an ``Instance3``."""

    interface = "modelExchange"
    roles: dict = {name: name for name in _SIGNATURES}
    signatures: dict = _SIGNATURES

    def _bind(self) -> None:
        md = self.info.description  # type: ignore[attr-defined]
        self.nx, self.nz = md.numberOfContinuousStates, md.numberOfEventIndicators
        self.continuous_inputs = {
            v.name
            for v in md.modelVariables
            if v.causality == "input" and v.variability == "continuous"
        }
        self.mode: str | None = None  # initialization until exit_initialization_mode
        dll = self.fmu.dll  # type: ignore[attr-defined]
        self._typed = {}
        for call, args in self.signatures.items():
            function = dll[call]
            function.restype, function.argtypes = c_int, (c_void_p, *args)
            self._typed[call] = function
        bare = ctypes.PYFUNCTYPE(c_int)

        def pointer(role: str):
            return bare(ctypes.cast(dll[self.roles[role]], c_void_p).value or 0)

        self.fast_set_time = pointer("fmi2SetTime")
        self.fast_set_states = pointer("fmi2SetContinuousStates")
        self.fast_derivatives = pointer("fmi2GetDerivatives")
        self.fast_indicators = pointer("fmi2GetEventIndicators")
        self.info_buffer = EventInfo()

    def _call(self, role: str, *args) -> None:
        call = self.roles[role]
        status = self._typed[call](self.component, *args)  # type: ignore[attr-defined]
        if status > WARNING:
            self.fail(call, status)  # type: ignore[attr-defined]

    # ------------------------------------------------------------------ modes
    def exit_initialization_mode(self) -> None:
        super().exit_initialization_mode()  # type: ignore[misc]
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
        super().set(variable, value)  # type: ignore[misc]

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


class ModelExchangeInstance(_ModelExchange, Instance):
    """One FMI 2.0 FMU of the system instantiated for Model Exchange; ``nx`` states, ``nz``
    event indicators, ``continuous_inputs`` (the inputs fmi2SetReal takes in
    continuousTimeMode)."""

    fmu_class = FMU2Model

    def __init__(self, name: str, system, log_all: bool = True):
        super().__init__(name, system, log_all)
        self._bind()


class ModelExchangeInstance3(_ModelExchange, Instance3):
    """One FMI 3.0 FMU instantiated for Model Exchange (fmi3InstantiateModelExchange), with
    ``ModelExchangeInstance``'s methods; failures name FMI 3.0's calls."""

    fmu_class = FMU3Model
    roles = ROLES3
    signatures = _SIGNATURES3

    def __init__(self, name: str, system, log_all: bool = True):
        super().__init__(name, system, log_all)
        self._bind()
        self._flags = [c_bool() for _ in range(5)]
        self._next_time = c_double()

    def new_discrete_states(self) -> EventInfo:
        """fmi3UpdateDiscreteStates, its answers as fmi2NewDiscreteStates gives them."""
        needed, terminate, nominals, values, defined = self._flags
        self._call("fmi2NewDiscreteStates", *map(byref, self._flags), byref(self._next_time))
        info = self.info_buffer
        info.newDiscreteStatesNeeded = needed.value
        info.terminateSimulation = terminate.value
        info.nominalsOfContinuousStatesChanged = nominals.value
        info.valuesOfContinuousStatesChanged = values.value
        info.nextEventTimeDefined = defined.value
        info.nextEventTime = self._next_time.value
        return info

    def completed_integrator_step(self) -> tuple[bool, bool]:
        enter, terminate = c_bool(False), c_bool(False)
        self._call("fmi2CompletedIntegratorStep", True, byref(enter), byref(terminate))
        return enter.value, terminate.value
