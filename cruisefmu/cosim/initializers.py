"""Initializers: plug-ins that compute start values in initialization mode.

The generic layer knows none of them and keeps no registry. Whoever reads a scenario
passes the initializers it offers, {flag key: class or "module:Class"}, e.g.
``cruisefmu.flight.INITIALIZERS``; a scenario's ``[initial]`` table selects one with
its flag key (``trim = true``). The initializer parses its own keys from that table,
checks the system before any FMU is loaded, and computes start values with the
instances in initialization mode. A "module:Class" string is imported only when a
scenario uses it.
"""

from __future__ import annotations

import importlib
from typing import Any, ClassVar


class Initializer:
    """The interface. ``parse`` builds one from the ``[initial]`` table reader and the
    instance names; ``check(system)`` raises UserError for a system it cannot serve;
    ``start_values(master)`` returns ({Port: value}, record for run.json). Optional:
    ``as_toml()``, the ``[initial]`` keys that give it back, which ``--set initial.KEY``
    needs (``scenario_file.with_initial``)."""

    key = ""
    keys: tuple = ()  # the [initial] keys it reads besides its flag
    __dataclass_fields__: ClassVar[dict[str, Any]]  # an initializer is a dataclass (replace)

    @classmethod
    def parse(cls, table, instances: dict) -> Initializer:
        raise NotImplementedError

    def check(self, system) -> None:
        pass

    def start_values(self, master) -> tuple[dict, dict]:
        raise NotImplementedError

    def replace(self, **changes) -> Initializer:
        """The same initializer with some fields changed (a sweep axis)."""
        import dataclasses

        return dataclasses.replace(self, **changes)


def load_plugin(target: str | type) -> type:
    """A class, or the class a ``"module:Class"`` string names (imported now)."""
    if isinstance(target, str):
        module, _, attribute = target.partition(":")
        return getattr(importlib.import_module(module), attribute)
    return target
