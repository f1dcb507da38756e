"""``Port``: one variable of one instance (``instance.variable``), the name every part of
the co-simulation layer gives a connected, recorded, set or driven variable. Its own module
so that the coupling of the algorithms needs none of the scenario's records (``records``
re-exports it with them)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Port:
    instance: str
    variable: str

    def __str__(self) -> str:
        return f"{self.instance}.{self.variable}"
