"""The FMU state of a slave (fmi2GetFMUstate/fmi2SetFMUstate and their serialization):
every variable but the computed ones (outputs, states, derivatives), the model's internal
state and modes, and the state machine's interface, state and time, as JSON-ready values
(floats stay exact).

A state is checked field by field before anything is set (fmi2SetFMUstate, and already
fmi2DeSerializeFMUstate): its shape, every value's type, finiteness and range, the state
machine's name and the times; one bad field is a CallError (fmi2Error) with one message
naming it, and the instance stays as it was.
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING, Any

from .fmi_states import CallError

if TYPE_CHECKING:
    from typing import TypeGuard  # Python 3.10 (only in annotations here)

    from .members import SlaveMembers
else:
    SlaveMembers = object

KEYS = {"variables", "internal", "modes", "running", "terminated", "fmi"}
FMI_KEYS = {"interface", "state", "time", "start_time", "stop_time", "failed", "discarded"}
NOT_RUNNING = {"instantiated", "initializationMode"}  # before fmi2ExitInitializationMode


def is_number(value) -> TypeGuard[float]:
    """A finite float (JSON gives floats for them; bool and int are not the FMU's)."""
    return isinstance(value, float) and math.isfinite(value)


def is_mode(value) -> bool:
    """-1, 0 or 1 (a limit mode; frozen modes are 0 or 1)."""
    return type(value) is int and value in (-1, 0, 1)


def are_actuator_modes(modes, count: int) -> bool:
    """``count`` pairs [position mode, rate mode] (components.actuators.modes, as JSON)."""
    return (
        isinstance(modes, list)
        and len(modes) == count
        and all(isinstance(m, list) and len(m) == 2 and all(map(is_mode, m)) for m in modes)
    )


class FmuStateMixin(SlaveMembers):
    """``_get_fmu_state``/``_set_fmu_state`` for ``ModelSlave`` (the runtime calls them);
    slaves check their own parts with ``check_internal_state`` and ``check_modes``."""

    def _get_fmu_state(self) -> dict[str, Any]:
        values = {
            var.name: self.__dict__[var.name]
            for var in self.vars.values()
            if var.name not in self._computed
        }
        modes = self.modes
        return {
            "variables": values,
            "internal": self.internal_state(),
            "modes": None if modes is None else json.loads(json.dumps(modes)),
            "running": self._running,
            "terminated": self._terminated_message if self.terminated else None,
            "fmi": {
                "interface": self.interface,
                "state": self._state,
                "time": self._time,
                "start_time": self._start_time,
                "stop_time": self._stop_time,
                "failed": self._failed,
                "discarded": self._discarded,
            },
        }

    def _bad_state(self, field: str, value, expected: str) -> CallError:
        return CallError(f"not an FMU state of {self.modelName}: {field}={value!r} ({expected})")

    def _checked_state(self, state) -> dict[str, Any]:
        """``state`` if every field is one this FMU could have written, else CallError
        naming the first bad one; nothing is changed."""
        if not isinstance(state, dict) or set(state) != KEYS:
            raise CallError(
                f"not an FMU state of {self.modelName} (expected the keys "
                f"{', '.join(sorted(KEYS))})"
            )
        values, fmi = state["variables"], state["fmi"]
        settable = {v.name for v in self.vars.values() if v.name not in self._computed}
        if not isinstance(values, dict) or set(values) != settable:
            raise CallError(
                f"not an FMU state of {self.modelName} (its variables are not this FMU's)"
            )
        for name, value in values.items():
            if not is_number(value):
                raise CallError(f"{name}={value!r} in the state is not a finite number")
            if name in self.ranges:
                self._check_range(name, value)
        if not isinstance(fmi, dict) or set(fmi) != FMI_KEYS:
            raise CallError(
                f"not an FMU state of {self.modelName} (expected fmi with the "
                f"keys {', '.join(sorted(FMI_KEYS))})"
            )
        self._check_machine(fmi, state["running"], state["terminated"])
        modes = state["modes"]
        if self.interface == "modelExchange" and fmi["state"] not in NOT_RUNNING:
            self.check_modes(modes)
        elif modes is not None:
            raise self._bad_state(
                "modes",
                modes,
                "expected null: modes are chosen in Model "
                "Exchange from the end of the initialization on",
            )
        self.check_internal_state(state["internal"], values)
        return state

    def _check_machine(self, fmi: dict, running, terminated) -> None:
        if fmi["interface"] != self.interface:
            raise self._bad_state(
                "fmi.interface", fmi["interface"], f"this instance is {self.interface}"
            )
        states = self._machine.states
        if fmi["state"] not in states:
            raise self._bad_state("fmi.state", fmi["state"], f"expected one of {', '.join(states)}")
        if running is not (fmi["state"] not in NOT_RUNNING):
            raise self._bad_state(
                "running",
                running,
                f"expected {fmi['state'] not in NOT_RUNNING} in state {fmi['state']}",
            )
        start, stop, time = fmi["start_time"], fmi["stop_time"], fmi["time"]
        for field, value in (("fmi.start_time", start), ("fmi.time", time)):
            if not is_number(value):
                raise self._bad_state(field, value, "expected a finite time in s")
        if stop is not None and not (is_number(stop) and stop >= start):
            raise self._bad_state(
                "fmi.stop_time", stop, f"expected null or a finite time >= start_time={start!r} s"
            )
        if time < start:
            raise self._bad_state("fmi.time", time, f"before start_time={start!r} s")
        for field, value, none in (
            ("fmi.failed", fmi["failed"], True),
            ("fmi.discarded", fmi["discarded"], False),
            ("terminated", terminated, True),
        ):
            if not (isinstance(value, str) or (none and value is None)):
                raise self._bad_state(
                    field, value, "expected a text" + (" or null" if none else "")
                )
        failed = self._machine.failed  # FMI 2.0: error, a state of failures only; FMI 3.0:
        if (
            fmi["failed"] is not None
            and fmi["state"] != failed
            or (  # terminated
                failed == "error" and fmi["state"] == failed and fmi["failed"] is None
            )
        ):
            raise self._bad_state(
                "fmi.failed",
                fmi["failed"],
                "a text exactly in state error"
                if failed == "error"
                else "null, or a text in state terminated",
            )

    def _set_fmu_state(self, state: dict[str, Any]):
        state = self._checked_state(state)
        fmi = state["fmi"]
        self.__dict__.update(state["variables"])
        self._dirty = self.inputs_changed = self.parameters_changed = True
        self.restore_internal_state(state["internal"])
        self.modes = self.restore_modes(state["modes"])
        self._running = state["running"]
        message = state["terminated"]
        self.terminated, self._terminated_message = message is not None, message or ""
        self._start_time, self._stop_time = fmi["start_time"], fmi["stop_time"]
        self._time, self._failed, self._discarded = fmi["time"], fmi["failed"], fmi["discarded"]
        self._reported_nominals = None
        self._enter(fmi["state"])
        self._dirty = self._derived_dirty = self._continuous_dirty = True

    def _fmu_state_from_bytes(self, data: bytes) -> dict[str, Any]:
        """fmi2DeSerializeFMUstate: the JSON checked as fmi2SetFMUstate checks it."""
        try:
            state = json.loads(bytes(data).decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            raise CallError(f"not a serialized FMU state of {self.modelName} ({exc})") from None
        return self._checked_state(state)

    # ------------------------------------------------------------ the slaves' parts
    def check_internal_state(self, internal, variables) -> None:
        """CallError unless ``internal`` is what ``internal_state`` could return."""

    def check_modes(self, modes) -> None:
        """CallError unless ``modes`` is what ``choose_modes`` could return (as JSON)."""
        if modes != []:
            raise self._bad_state("modes", modes, "expected [], this FMU has no modes")

    def restore_modes(self, modes):
        """The modes of a checked state, as ``choose_modes`` returns them (tuples)."""
        if modes is None:
            return None
        return tuple(tuple(m) if isinstance(m, list) else m for m in modes)
