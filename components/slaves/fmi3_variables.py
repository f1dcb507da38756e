"""What an FMI 3.0 instance adds to a slave's variables (``ModelSlave``, fmi_version "3.0").

* ``time``, the independent variable FMI 3.0 requires (causality independent, unit s): the
  FMU's time;
* one local Float64 per event indicator, named as the indicator
  (``ContinuousModel.indicators``), whose value is that indicator: FMI 3.0's
  ModelStructure/EventIndicator refers to a variable.

Both follow every variable of the slave (their value references come after pythonfmu's,
so every other one is the FMI 2.0 twin's), are computed and never set, and are not in the
FMI 2.0 model description. The FMI 3.0 value types these FMUs have no variable of (every
type but Float64) are refused by ``other_type``, naming the first value reference.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .access import InputError
from .computed_variables import TIME, Extra
from .fmi_states import CallError

if TYPE_CHECKING:
    from .members import SlaveMembers
else:
    SlaveMembers = object


class Fmi3VariablesMixin(SlaveMembers):
    """The variables above and the other value types, for ``ModelSlave``."""

    _extras = None

    def fmi3_variables(self) -> dict[int, Extra]:
        """value reference -> the variable, for an FMI 3.0 instance (empty in FMI 2.0)."""
        if self._extras is None:
            extras = {}
            if self.fmi_version == "3.0":
                first = len(self.vars)
                extras[first] = Extra(TIME, "independent", "Simulation time", "s")
                for i, (name, text) in enumerate(self.indicators, start=1):
                    extras[first + i] = Extra(name, "local", f"Event indicator: {text}", None)
            self._extras = extras
        return self._extras

    def _refresh_extras(self, indicators: bool) -> None:
        """The time, and with ``indicators`` the event indicators, into the outputs' cache
        (for a getter)."""
        self._outputs[TIME] = self._time
        if indicators:
            try:
                values = self.event_indicators(
                    self.modes if self.modes is not None else self.choose_modes()
                )
            except Exception as exc:
                raise InputError(f"no event indicators for the current values: {exc}") from None
            self._outputs.update(zip(self.indicator_names, values))

    def _refuse_extra(self, vr: int) -> CallError:
        extra = self.fmi3_variables()[vr]
        what = (
            "the independent variable: it moves with fmi3DoStep or fmi3SetTime"
            if extra.name == TIME
            else "an event indicator, computed by the model"
        )
        return CallError(f"{extra.name} (valueReference {vr}) is {what}")

    def other_type(self, call: str, type_name: str, vrs) -> None:
        """fmi3Get/Set of a value type these FMUs have no variable of: refused (after the
        state check), naming the first value reference."""
        self.check_call(call)
        vr = vrs[0] if vrs else None
        var = self.vars.get(vr) if isinstance(vr, int) else None
        extra = self.fmi3_variables().get(vr) if isinstance(vr, int) else None
        name = var.name if var is not None else extra.name if extra is not None else None
        if name is None:
            raise CallError(f"valueReference {vr!r} is not a variable of {self.modelName}")
        article = "an" if type_name[0] in "IU" else "a"
        raise CallError(
            f"{name} (valueReference {vr}) is a Float64, not {article} {type_name} "
            f"(every variable of {self.modelName} is a Float64)"
        )
