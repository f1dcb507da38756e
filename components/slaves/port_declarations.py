"""How a slave declares its variables (``ModelSlave``, in ``__init__``) and checks its
parameter values.

* Ports are Real variables whose FMI unit follows from the name's suffix
  (``model_description.UNIT_SUFFIXES``): ``input``, ``output`` (computed on demand,
  ``access``), ``parameter`` (fixed) and ``tunable`` (settable between steps).
* Parameters carry a range, ``[low, high]`` (``min``/``max`` in the XML; None: unbounded,
  but finite), checked whenever one is set, and ``ordered`` pairs of limits checked with the
  slave's own relations (``check_parameters``) at the end of initialization and, for tunable
  parameters, at each fmi2SetReal after it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Callable

from pythonfmu import Fmi2Causality, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial

from .access import InputError
from .model_description import number, unit_of

if TYPE_CHECKING:
    from .members import SlaveMembers
else:
    SlaveMembers = object


class PortDeclarationsMixin(SlaveMembers):
    """The declarations and checks above, for ``ModelSlave``."""

    def _init_port_declarations(self) -> None:
        self.units = {}
        # parameter -> (min, max), None where unbounded (every value must be finite)
        self.ranges = {}
        self._ordered = []  # (low, high) parameter pairs that must keep low < high

    # ------------------------------------------------------------------ ports
    def _add(
        self,
        name: str,
        value: float,
        causality,
        description: str,
        variability=None,
        initial=None,
        getter: Callable[[], float] | None = None,
        unit="suffix",
        low: float | None = None,
        high: float | None = None,
    ) -> None:
        value = float(value)
        setattr(self, name, value)
        self.units[name] = unit_of(name) if unit == "suffix" else unit
        if causality == Fmi2Causality.parameter:
            self.ranges[name] = (
                None if low is None else float(low),
                None if high is None else float(high),
            )
            self._check_range(name, value)

        def setter(v, _name=name):  # pythonfmu's path; fmi2SetReal writes the dict directly
            setattr(self, _name, float(v))
            self._dirty = self.inputs_changed = self.parameters_changed = True

        self.register_variable(
            Real(
                name,
                causality=causality,
                description=description,
                variability=variability,
                initial=initial,
                getter=getter,
                setter=setter,
            ),
            nested=False,
        )

    def parameter(
        self,
        name: str,
        value: float,
        description: str,
        low: float | None = None,
        high: float | None = None,
    ) -> None:
        """A fixed parameter in [low, high] (None: unbounded, but finite)."""
        self._add(
            name,
            value,
            Fmi2Causality.parameter,
            description,
            Fmi2Variability.fixed,
            Fmi2Initial.exact,
            low=low,
            high=high,
        )

    def tunable(
        self,
        name: str,
        value: float,
        description: str,
        unit="suffix",
        low: float | None = None,
        high: float | None = None,
    ) -> None:
        """A tunable parameter in [low, high]: settable between steps, used from then on."""
        self._add(
            name,
            value,
            Fmi2Causality.parameter,
            description,
            Fmi2Variability.tunable,
            Fmi2Initial.exact,
            unit=unit,
            low=low,
            high=high,
        )

    def input(self, name: str, value: float, description: str) -> None:
        self._add(name, value, Fmi2Causality.input, description, Fmi2Variability.continuous)

    def output(self, name: str, description: str) -> None:
        self._outputs[name] = 0.0
        self._computed.add(name)
        self.units[name] = unit_of(name)
        self.register_variable(
            Real(
                name,
                causality=Fmi2Causality.output,
                description=description,
                variability=Fmi2Variability.continuous,
                getter=lambda _n=name: self._output(_n),
            ),
            nested=False,
        )

    def ordered(self, low: str, high: str) -> None:
        """Parameters ``low`` < ``high`` (a pair of limits), checked with the others
        (``check_parameters``)."""
        self._ordered.append((low, high))

    # ------------------------------------------------------------------ parameter checks
    def range_text(self, name: str) -> str:
        """'[1, 10000] kg', '>= 0 W', 'any finite value'."""
        low, high = self.ranges.get(name, (None, None))
        unit = self.units.get(name)
        unit = f" {unit}" if unit and unit != "1" else ""
        if low is not None and high is not None:
            return f"[{number(low)}, {number(high)}]{unit}"
        if low is not None:
            return f">= {number(low)}{unit}"
        if high is not None:
            return f"<= {number(high)}{unit}"
        return "any finite value"

    def _check_range(self, name: str, value: float) -> None:
        low, high = self.ranges[name]
        if (low is not None and not value >= low) or (high is not None and not value <= high):
            raise InputError(f"{name}={value!r} is outside its range {self.range_text(name)}")

    def check_parameters(self, values: Mapping[str, float]) -> None:
        """Raise InputError for parameter values that do not fit together (``values``: name
        -> value of every variable). Subclasses add their own relations to these pairs."""
        for low, high in self._ordered:
            if not values[low] < values[high]:
                raise InputError(f"{low}={values[low]!r} must be below {high}={values[high]!r}")
