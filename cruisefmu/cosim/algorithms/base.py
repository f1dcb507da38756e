"""The algorithm interface (docs/master.md, "The algorithm interface"; libcosim's
``algorithm`` is the model): what the master calls, in this order.

* ``check(system)`` (class method, at ``build_system``): refuse a system the algorithm
  cannot run, before any FMU is loaded (e.g. FMUs that cannot roll back).
* ``Algorithm(system, options)``: the options are the scenario's ``[algorithm]`` keys of
  this algorithm (``options``), checked by ``check_options``.
* ``instantiate(name, pool)`` per instance, in call order: the instance to run (the
  interface the algorithm needs: Co-Simulation here).
* ``setup(plan)``: the typed plan of the coupling (``coupling.Plan``), built once; the
  algorithm makes its value buffers (``coupling.Coupling``).
* ``propagate(when)`` in initialization mode and again after it: move the connected
  values until they settle; returns the warnings for ``run.json``.
* ``start(time_s)``: the run starts (an algorithm's history, a solver's state).
* per communication step [t, t + h] of the master's grid: ``inputs_changed(t, ports)``
  when the master wrote inputs or parameters at t (a reference step, a signal, an event,
  a ``set``: a discontinuity a solver restarts at), then ``do_step(t, h)``, which advances
  every instance to t + h exactly, in as many steps of its own as it likes, and leaves the
  connected values at t + h.
* ``lookahead(until_s)`` before a step, for an algorithm that ``looks_ahead``: how far
  its FMUs may go before the master next writes an input or stops.
* ``sampler(ports)``: what the recorder reads after a step; ``values()``: the connected
  values; ``report()``: what the algorithm did, for ``run.json`` and ``Result``;
  ``close()``: before the instances are freed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import ClassVar

from ...errors import UserError
from .coupling import Coupling, Plan


@dataclass(frozen=True)
class Option:
    """One ``[algorithm]`` key an algorithm takes: its ``default``, what it expects (for
    messages) and ``convert``, which returns the value or None when it is not acceptable."""

    default: object
    expected: str
    convert: Callable[[object], object]


def _real(value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def number(default: float, above: float | None = None) -> Option:
    """A finite number, greater than ``above`` when given (``rtol``, ``step_min_s``)."""

    def convert(value):
        x = _real(value)
        return None if x is None or (above is not None and not x > above) else x

    return Option(
        default, "a finite number" + (f" > {above:g}" if above is not None else ""), convert
    )


def whole(default: int, minimum: int) -> Option:
    """A whole number >= ``minimum`` (``max_iterations``)."""

    def convert(value):
        x = _real(value)
        return int(x) if x is not None and x == int(x) and x >= minimum else None

    return Option(default, f"a whole number >= {minimum}", convert)


def one_of(default: str, *choices: str) -> Option:
    """One of the given strings (``extrapolation``)."""
    return Option(
        default,
        f"one of {', '.join(choices)}",
        lambda value: value if isinstance(value, str) and value in choices else None,
    )


class Algorithm:
    """The interface, with the parts every algorithm shares: the instantiation, the
    coupling's buffers and propagation, the sampler and the report. A subclass sets
    ``name`` and ``options`` and writes ``do_step``; ``steps`` counts its steps.

    ``looks_ahead``: the algorithm steps across communication points; the master then
    calls ``lookahead(until_s)`` before each ``do_step``. ``step_times``: None, or a
    function of the master's time giving the times at which the recorder samples instead
    of its grid (an adaptive algorithm's own step times)."""

    name: ClassVar[str] = ""
    options: ClassVar[Mapping[str, Option]] = {}
    looks_ahead: ClassVar[bool] = False
    step_times: Callable[[float], list[float]] | None = None

    @classmethod
    def check_options(cls, given: Mapping, where: str, names: Mapping | None = None) -> dict:
        """The given options converted, every key one of ``options``; a one-line UserError
        naming ``where.<key>`` (or ``names[key]``, e.g. a command-line flag) otherwise."""
        names = names or {}
        checked = {}
        for key, value in given.items():
            label = names.get(key, f"{where}.{key}")
            option = cls.options.get(key)
            if option is None:
                takes = ", ".join(cls.options) or "none"
                raise UserError(
                    f"{label}: not an option of algorithm {cls.name!r} (its options: {takes})"
                )
            converted = option.convert(value)
            if converted is None:
                raise UserError(f"{label}: expected {option.expected}, got {value!r}")
            checked[key] = converted
        return checked

    @classmethod
    def defaults(cls) -> dict:
        return {key: option.default for key, option in cls.options.items()}

    @classmethod
    def check(cls, system) -> None:
        """A UserError for a system this algorithm cannot run (nothing is loaded yet)."""

    @classmethod
    def solves_loops(cls, options: Mapping) -> bool:
        """Whether, with ``options`` (the scenario's, checked), the algorithm solves an
        algebraic loop of direct feedthrough in every step (the blueprint refuses a loop
        otherwise, unless ``algorithm.iterate_loops``)."""
        return False

    def __init__(self, system, options: Mapping | None = None):
        self.system = system
        self.settings = {**self.defaults(), **(options or {})}
        self.steps = 0

    # ------------------------------------------------------------------ setup
    def instantiate(self, name: str, pool=None):
        """The instance ``name`` of the system (a Co-Simulation ``Instance`` of its FMU's
        FMI version), from ``pool`` when there is one."""
        from ..instance import open_instance  # fmpy: only once something runs

        if pool is not None:
            return pool.acquire(name, self.system)
        return open_instance(name, self.system)

    def setup(self, plan: Plan) -> None:
        """The plan of the coupling, once the instances exist."""
        self.plan = plan
        self.coupling = Coupling(plan)
        self.steps = 0

    # ------------------------------------------------------------------ initialization
    def propagate(self, when: str) -> list[str]:
        """Move the connected values until they settle (``Coupling.propagate``)."""
        return self.coupling.propagate(when)

    def start(self, time_s: float) -> None:
        """The run starts at ``time_s``, the system initialized."""

    # ------------------------------------------------------------------ stepping
    def inputs_changed(self, time_s: float, ports: tuple) -> None:
        """The master wrote ``ports`` (unconnected inputs, tunable parameters) at
        ``time_s``, before the step from it: their values may jump there."""

    def lookahead(self, until_s: float) -> None:
        """(``looks_ahead`` only) The master writes no input before ``until_s`` and asks
        for nothing past it: the FMUs may be stepped up to it, the values at the master's
        times in between come from ``sampler``."""

    def do_step(self, time_s: float, step_s: float) -> None:
        """Advance every instance from ``time_s`` to ``time_s + step_s`` exactly and leave
        the connected values there (an algorithm that ``looks_ahead`` may be past it, within
        ``lookahead``, its sampler giving the values at ``time_s + step_s``). Raises
        ``FmuCallError`` or ``Terminated``."""
        raise NotImplementedError

    # ------------------------------------------------------------------ reading
    def sampler(self, ports) -> Callable[[float], list]:
        """A function of the master's time giving the values of ``ports`` then (the time
        reached; the time of a sample an algorithm has passed)."""
        return self.coupling.sampler(ports)

    def values(self) -> dict:
        """Port -> value of every connected output and input, as the algorithm moved them."""
        return self.coupling.values()

    def report(self) -> dict:
        """What the algorithm did, for run.json and ``Result`` (counts, largest errors)."""
        return {"steps": self.steps}

    def close(self) -> None:
        """Before the instances are freed (an algorithm's saved FMU states, say)."""
