"""What the parts of ``base.ModelSlave`` use of one another, declared once for the type checker.

``ModelSlave`` is pythonfmu's ``Fmi2Slave`` with mixins of one job each (``access``,
``continuous``, ``fmi3_variables``, ``fmu_state``, ``model_exchange``, ``port_declarations``);
each reaches attributes and methods that another part defines. For mypy, every mixin derives
from ``SlaveMembers``, the declarations below; at run time it derives from ``object``::

    if TYPE_CHECKING:
        from .members import SlaveMembers
    else:
        SlaveMembers = object

so the classes and their order of resolution are what they were. mypy checks every
definition in the parts against these declarations (they are overridden there), and reads the
members of pythonfmu 0.7's ``Fmi2Slave`` (a library without types) from the first section.
Nothing imports this module at run time.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pythonfmu.enums import Fmi2Status
    from pythonfmu.variables import ScalarVariable

    from .computed_variables import Extra, StateVariable
    from .fmi_states import CallError, Machine, StateError

    class SlaveMembers:
        # ------------------------------------------------ pythonfmu 0.7's Fmi2Slave
        vars: dict[int, ScalarVariable]  # value reference -> variable (an OrderedDict)
        instance_name: str
        modelName: str | None  # the class's name
        log_categories: dict[str, str]

        def register_variable(self, var: ScalarVariable, nested: bool = True) -> None: ...
        def log(
            self,
            msg: str,
            status: Fmi2Status = ...,
            category: str | None = None,
            debug: Any = None,
        ) -> None: ...
        def get_real(self, vrs: list[int]) -> list[float]: ...
        def get_integer(self, vrs: list[int]) -> list[int]: ...
        def get_boolean(self, vrs: list[int]) -> list[bool]: ...
        def get_string(self, vrs: list[int]) -> list[str]: ...
        def set_integer(self, vrs: list[int], values: list[int]) -> None: ...
        def set_boolean(self, vrs: list[int], values: list[bool]) -> None: ...
        def set_string(self, vrs: list[int], values: list[str]) -> None: ...

        # ------------------------------------------------ base.ModelSlave
        interface: str  # fmi_states.CO_SIMULATION or MODEL_EXCHANGE
        fmi_version: str  # "2.0" or "3.0"
        _machine: Machine
        _stepping: str | None
        _state: str
        _readable: bool
        _writable: bool
        _dirty: bool  # the outputs are stale
        _derived_dirty: bool
        _running: bool
        _outputs: dict[str, float]  # the computed variables' cache
        _computed: set[str]
        _failed: str | None
        _discarded: str
        terminated: bool
        _terminated_message: str
        parameters_changed: bool
        inputs_changed: bool
        _start_time: float
        _stop_time: float | None
        _time: float

        def _enter(self, state: str) -> None: ...
        def _refuse(self, key: str) -> StateError: ...
        def _allow(self, key: str) -> None: ...
        def _bad_state(self, field: str, value: Any, expected: str) -> CallError: ...
        def _say(self, text: str) -> str: ...
        def check_call(self, call: str) -> None: ...
        def compute_outputs(self) -> dict[str, float]: ...
        def compute_derived_outputs(self) -> dict[str, float]: ...
        def internal_state(self) -> dict[str, Any]: ...
        def restore_internal_state(self, state: dict[str, Any]) -> None: ...
        @staticmethod
        def _clean(msg: str) -> str: ...

        # ------------------------------------------------ port_declarations.PortDeclarationsMixin
        units: dict[str, str | None]
        ranges: dict[str, tuple[float | None, float | None]]
        _ordered: list[tuple[str, str]]

        def _check_range(self, name: str, value: float) -> None: ...
        def check_parameters(self, values: Mapping[str, float]) -> None: ...

        # ------------------------------------------------ access.VariableAccessMixin
        derived_outputs: tuple
        _real_table: dict[int, tuple[str, int]] | None  # value reference -> (name, kind)
        _readers: dict[tuple, tuple]
        _set_vrs: list | None
        _set_plan: tuple | None

        def _refresh(self) -> None: ...
        def _output(self, name: str) -> float: ...

        # ------------------------------------------------ continuous.ContinuousModel
        indicators: tuple
        states: list[StateVariable]
        modes: tuple | None  # None: every clip as it is (Co-Simulation)
        _continuous: set[str]
        _continuous_dirty: bool

        @property
        def indicator_names(self) -> tuple: ...
        def state_vector(self) -> list: ...
        def set_state_vector(self, x: list) -> None: ...
        def derivatives(self, modes: tuple | None) -> list: ...
        def nominals(self) -> list: ...
        def event_indicators(self, modes: tuple | None) -> list: ...
        def choose_modes(self) -> tuple: ...
        def ended(self) -> str | None: ...
        def _refresh_continuous(self) -> None: ...

        # ------------------------------------------------ fmi3_variables.Fmi3VariablesMixin
        def fmi3_variables(self) -> dict[int, Extra]: ...
        def _refresh_extras(self, indicators: bool) -> None: ...
        def _refuse_extra(self, vr: int) -> CallError: ...

        # ------------------------------------------------ model_exchange.ModelExchangeMixin
        _reported_nominals: list | None
