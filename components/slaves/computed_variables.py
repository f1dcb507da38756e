"""The variables a slave computes beside its outputs, as records: each continuous state and
its derivative (``StateVariable``, declared by ``continuous.ContinuousModel.continuous_state``)
and the variables of FMI 3.0 only, time and the event indicators (``Extra``,
``fmi3_variables``). A leaf, so that the declarations of ``members`` can name them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

# the unit of a derivative, from its state's unit (model_description.BASE_UNITS has each)
DERIVATIVE_UNITS = {
    "m/s": "m/s2",
    "rad/s": "rad/s2",
    "rad": "rad/s",
    "m": "m/s",
    "1": "1/s",
    "rad.s": "rad",
    "rad.s2": "rad.s",
}


@dataclass(frozen=True)
class StateVariable:
    """One continuous state: its FMI variable, unit, nominal value and description."""

    name: str
    unit: str
    nominal: float
    description: str

    @property
    def derivative(self) -> str:
        return f"der({self.name})"

    @property
    def derivative_unit(self) -> str:
        return DERIVATIVE_UNITS[self.unit]


TIME = "time"


class Extra(NamedTuple):
    """A variable of FMI 3.0 only: its name, causality, description and unit (or None)."""

    name: str
    causality: str
    description: str
    unit: object
