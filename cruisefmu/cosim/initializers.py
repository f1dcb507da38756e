"""Initializers: plug-ins that compute start values in initialization mode.

The generic layer knows none of them. A scenario's ``[initial]`` table selects one
with a flag key (``trim = true`` selects the one registered as ``"trim"``); the
initializer parses its own keys from that table, checks the system before any FMU
is loaded, and computes start values with the instances in initialization mode.
Registrations are ``"module:attribute"`` strings, imported only when a scenario uses
them (the cruisefmu package registers its flight trim in ``cruisefmu/__init__.py``).
"""
from __future__ import annotations

import importlib

_REGISTRY: dict[str, str | type] = {}


class Initializer:
    """The interface. ``parse`` builds one from the ``[initial]`` table reader and the
    instance names; ``check(system)`` raises UserError for a system it cannot serve;
    ``start_values(master)`` returns ({Port: value}, record for run.json)."""
    key = ""

    @classmethod
    def parse(cls, table, instances: dict) -> "Initializer":
        raise NotImplementedError

    def check(self, system) -> None:
        pass

    def start_values(self, master) -> tuple[dict, dict]:
        raise NotImplementedError

    def replace(self, **changes) -> "Initializer":
        """The same initializer with some fields changed (a sweep axis)."""
        import dataclasses
        return dataclasses.replace(self, **changes)


def register(key: str, target: str | type) -> None:
    """Make ``[initial] <key> = true`` select ``target`` (a class or "module:Class")."""
    _REGISTRY[key] = target


def registered() -> tuple[str, ...]:
    return tuple(_REGISTRY)


def get(key: str) -> type:
    target = _REGISTRY[key]
    if isinstance(target, str):
        module, _, attribute = target.partition(":")
        target = _REGISTRY[key] = getattr(importlib.import_module(module), attribute)
    return target
