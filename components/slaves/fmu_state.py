"""The FMU state of a slave (fmi2GetFMUstate/fmi2SetFMUstate and their serialization):
every variable but the outputs, the model's internal state, and the state machine's
state and time, as JSON-ready values (floats stay exact)."""
from __future__ import annotations

import math
from typing import Any, Dict

from pythonfmu import Fmi2Causality

from .fmi_states import ALLOWED, CallError


class FmuStateMixin:
    """``_get_fmu_state``/``_set_fmu_state`` for ``ModelSlave`` (pythonfmu calls them);
    a state that is not this FMU's, or holds a value out of range, is refused and
    nothing changes."""

    def _get_fmu_state(self) -> Dict[str, Any]:
        values = {}
        for var in self.vars.values():
            if var.causality != Fmi2Causality.output:
                values[var.name] = self.__dict__[var.name]
        return {"variables": values, "internal": self.internal_state(),
                "running": self._running, "terminated": self._terminated_message if
                self.terminated else None,
                "fmi": {"state": self._state, "time": self._time, "start_time": self._start_time,
                        "stop_time": self._stop_time, "failed": self._failed,
                        "discarded": self._discarded}}

    def _set_fmu_state(self, state: Dict[str, Any]):
        try:
            values, fmi = dict(state["variables"]), dict(state["fmi"])
            internal, running = state["internal"], bool(state["running"])
            message = state.get("terminated")
            saved_state = fmi["state"]
        except (KeyError, TypeError, ValueError) as exc:
            raise CallError(f"not an FMU state of {self.modelName} ({exc})") from None
        settable = {v.name for v in self.vars.values() if v.causality != Fmi2Causality.output}
        if set(values) != settable or saved_state not in ALLOWED["fmi2SetFMUstate"]:
            raise CallError(f"not an FMU state of {self.modelName}")
        for name, value in values.items():
            if not (isinstance(value, float) and math.isfinite(value)):
                raise CallError(f"{name}={value!r} in the state is not a finite "
                                "number")
            if name in self.ranges:
                self._check_range(name, value)
        self.__dict__.update(values)
        self._dirty = self.inputs_changed = self.parameters_changed = True
        self.restore_internal_state(internal)
        self._running = running
        self.terminated, self._terminated_message = message is not None, message or ""
        self._start_time, self._stop_time = fmi["start_time"], fmi["stop_time"]
        self._time, self._failed, self._discarded = fmi["time"], fmi["failed"], fmi["discarded"]
        self._enter(saved_state)
        self._dirty = self._derived_dirty = True
