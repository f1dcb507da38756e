"""Fast FMI access to a slave's variables (``ModelSlave``): fmi2GetReal without a Python
call per variable, and an fmi2SetReal that checks every value reference and value before it
writes any (all or nothing).

Outputs are computed on demand from the current inputs and internal state
(``compute_outputs``); outputs named in ``derived_outputs``, and the continuous states and
their derivatives (``continuous.ContinuousModel``), only when a getReal asks for one of them.
"""

from __future__ import annotations

import math
from collections import ChainMap
from operator import itemgetter
from typing import TYPE_CHECKING

from pythonfmu import Fmi2Causality, Fmi2Variability, Real

from .fmi_states import CONTINUOUS_TIME_MODE, CallError

if TYPE_CHECKING:
    from .members import SlaveMembers
else:
    SlaveMembers = object

# what _reader's table calls the computed variables (TIME and INDICATOR: FMI 3.0's time and
# event indicators, fmi3_variables)
OUTPUT, DERIVED, CONTINUOUS, TIME, INDICATOR = 1, 2, 3, 4, 5


class InputError(ValueError):
    """An input or parameter value the model cannot accept: fmi2Error from the call that
    sets it or reads outputs computed from it, fmi2Discard from fmi2DoStep."""


class VariableAccessMixin(SlaveMembers):
    # Outputs named in ``derived_outputs`` are computed by ``compute_derived_outputs``
    # only when a getReal asks for one of them (the airframe's load factors need a
    # force evaluation that its other outputs do not).
    derived_outputs: tuple = ()

    def _reader(self, vrs) -> tuple:
        """(read, outputs, derived, continuous, time, indicators) for this list of value
        references: ``read()`` returns their values as a list; the others tell whether an
        output, a derived output, a state or derivative, FMI 3.0's time, an event indicator
        is among them. Built once per distinct list (the master asks for the same few at every
        step)."""
        table = self._real_table
        if table is None:
            derived = set(self.derived_outputs)
            table = {
                vr: (
                    v.name,
                    CONTINUOUS
                    if v.name in self._continuous
                    else 0
                    if v.causality != Fmi2Causality.output
                    else DERIVED
                    if v.name in derived
                    else OUTPUT,
                )
                for vr, v in self.vars.items()
                if isinstance(v, Real)
            }
            table.update(
                {
                    vr: (extra.name, TIME if extra.causality == "independent" else INDICATOR)
                    for vr, extra in self.fmi3_variables().items()
                }
            )
            self._real_table = table
        entries = [table[vr] for vr in vrs]  # KeyError: not a Real
        names = [name for name, _ in entries]
        kinds = {kind > 0 for _, kind in entries}
        if len(names) == 1:
            read_one = itemgetter(names[0])
            source = self._outputs if entries[0][1] else self.__dict__
            read = lambda: [read_one(source)]  # noqa: E731
        elif len(kinds) == 1:  # all computed or all other variables: one C-level getter
            read_many = itemgetter(*names)
            source = self._outputs if kinds == {True} else self.__dict__
            read = lambda: list(read_many(source))  # noqa: E731
        else:
            outputs, d = self._outputs, self.__dict__
            read = lambda: [outputs[n] if k else d[n] for n, k in entries]  # noqa: E731
        found = {kind for _, kind in entries}
        return (
            read,
            bool(found - {0, TIME, INDICATOR}),
            DERIVED in found,
            CONTINUOUS in found,
            TIME in found,
            INDICATOR in found,
        )

    def get_real(self, vrs):
        """pythonfmu's get_real without a Python call per variable: outputs are
        refreshed once, then read from the cache."""
        if not self._readable:
            raise self._refuse("fmi2GetReal")
        key = tuple(vrs)
        reader = self._readers.get(key)
        if reader is None:
            try:
                reader = self._reader(vrs)
            except KeyError:
                return super().get_real(vrs)  # not a Real: pythonfmu's own error
            if len(self._readers) < 64:
                self._readers[key] = reader
        read, outputs, derived, continuous, time, indicators = reader
        if outputs and self._dirty:
            self._refresh()
        if derived and self._derived_dirty:
            self._refresh_derived()
        if continuous and self._continuous_dirty:
            self._refresh_continuous()
        if time or indicators:
            self._refresh_extras(indicators)
        return read()

    def _plan(self, vrs) -> tuple:
        """(names, first fixed parameter or None, range checks [(position, name)], whether
        parameters are among them) of an fmi2SetReal of these value references; CallError
        for one that cannot be set at all (nothing is written then)."""
        names, fixed, checks = [], None, []
        for i, vr in enumerate(vrs):
            var = self.vars.get(vr) if isinstance(vr, int) else None
            if var is None and isinstance(vr, int) and vr in self.fmi3_variables():
                raise self._refuse_extra(vr)
            if var is None:
                raise CallError(f"valueReference {vr!r} is not a variable of {self.modelName}")
            if not isinstance(var, Real):
                raise CallError(f"{var.name} (valueReference {vr}) is not a Real")
            if var.causality == Fmi2Causality.output:
                raise CallError(
                    f"{var.name} (valueReference {vr}) is an output: outputs cannot be set"
                )
            if var.name in self._computed:
                raise CallError(
                    self._say(
                        f"{var.name} (valueReference {vr}) is computed by the model: a continuous "
                        "state is set through its start parameters or fmi2SetContinuousStates, a "
                        "derivative not at all"
                    )
                )
            names.append(var.name)
            if var.causality == Fmi2Causality.parameter:
                checks.append((i, var.name))
                if fixed is None and var.variability == Fmi2Variability.fixed:
                    fixed = var.name
        return names, fixed, checks, bool(checks)

    def set_real(self, vrs, values):
        """Write every value or none (CallError/InputError name the first refused one)."""
        if not self._writable:
            raise self._refuse("fmi2SetReal")
        if vrs == self._set_vrs:
            assert self._set_plan is not None  # set with _set_vrs
            names, fixed, checks, parameters = self._set_plan
        else:
            plan = self._plan(vrs)
            self._set_vrs, self._set_plan = list(vrs), plan
            names, fixed, checks, parameters = plan
        if len(values) != len(names):
            raise CallError(f"{len(values)} values for {len(names)} value references")
        if fixed is not None and self._running:
            raise CallError(
                self._say(
                    f"{fixed} is a fixed parameter: it can be set only "
                    f"before fmi2ExitInitializationMode (state {self._state})"
                )
            )
        if parameters and self._state == CONTINUOUS_TIME_MODE:
            raise CallError(
                f"{names[checks[0][0]]} is a parameter: in Model Exchange it can "
                "be set only in eventMode, not in continuousTimeMode (inputs only)"
            )
        total = sum(values)
        if total - total != 0.0:  # a NaN or inf among them (or an overflow of huge values)
            for name, value in zip(names, values):
                if not math.isfinite(value):
                    raise InputError(f"{name}={value!r} is not a finite number")
        if parameters:
            for i, name in checks:
                self._check_range(name, values[i])
            if self._running:  # tunable parameters between steps: checked with the others
                self.check_parameters(ChainMap(dict(zip(names, values)), self.__dict__))
        # the C side passes Python floats; plain attributes, so the instance dict is updated
        self.__dict__.update(zip(names, values))
        self._dirty = self.inputs_changed = True
        if parameters:
            self.parameters_changed = True

    # no Integer, Boolean or String variables: pythonfmu's errors, after the state check
    def get_integer(self, vrs):
        self.check_call("fmi2GetInteger")
        return super().get_integer(vrs)

    def get_boolean(self, vrs):
        self.check_call("fmi2GetBoolean")
        return super().get_boolean(vrs)

    def get_string(self, vrs):
        self.check_call("fmi2GetString")
        return super().get_string(vrs)

    def set_integer(self, vrs, values):
        self.check_call("fmi2SetInteger")
        return super().set_integer(vrs, values)

    def set_boolean(self, vrs, values):
        self.check_call("fmi2SetBoolean")
        return super().set_boolean(vrs, values)

    def set_string(self, vrs, values):
        self.check_call("fmi2SetString")
        return super().set_string(vrs, values)

    def _refresh(self) -> None:
        try:
            outputs = self.compute_outputs()
        except Exception as exc:
            raise InputError(f"no outputs for the current values: {exc}") from None
        self._outputs.update(outputs)
        self._dirty = False
        self._derived_dirty = self._continuous_dirty = True

    def _refresh_derived(self) -> None:
        try:
            outputs = self.compute_derived_outputs()
        except Exception as exc:
            raise InputError(f"no outputs for the current values: {exc}") from None
        self._outputs.update(outputs)
        self._derived_dirty = False

    def _refresh_continuous(self) -> None:
        try:
            super()._refresh_continuous()
        except Exception as exc:
            raise InputError(f"no derivatives for the current values: {exc}") from None

    def _output(self, name: str) -> float:
        if self._dirty:
            self._refresh()
        if self._derived_dirty and name in self.derived_outputs:
            self._refresh_derived()
        return self._outputs[name]
