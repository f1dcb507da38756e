"""The scenario as typed records: what a TOML file (``scenario_file``), an SSP package
(``ssp.read``) or the Python API's ``SystemBuilder`` describes, apart from running it.

A scenario declares FMU instances (each with parameters written inline or read from a
separate ``parameter_file``), connections, the initial condition (an initializer plug-in
and/or explicit start values), reference signals as timed events on unconnected inputs,
the algorithm and what to record.

Changes (``--swap``, ``--set``, ``--stop-time``, or the API's ``swap=``, ``set=``,
``stop_time=``) are applied to the record with ``with_fmu``, ``with_setting`` and
``with_stop_time``; a file is never edited.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..errors import UserError
from .algorithms import algorithm_class
from .initializers import Initializer
from .ports import Port

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class InstanceSpec:
    """One FMU instance. ``parameters`` are the ones written in the scenario;
    ``file_parameters`` come from ``parameter_file`` and are overridden by them."""

    name: str
    fmu: Path
    parameters: dict = field(default_factory=dict)
    parameter_file: Path | None = None
    file_parameters: dict = field(default_factory=dict)
    parameter_file_sha256: str | None = None
    original_fmu: Path | None = None  # the scenario's FMU when --swap replaced it

    @property
    def all_parameters(self) -> dict:
        """File parameters overridden by the inline ones."""
        return {**self.file_parameters, **self.parameters}


@dataclass(frozen=True)
class Connection:
    source: Port
    targets: tuple


@dataclass(frozen=True)
class Reference:
    """A timed change of an unconnected input: a step at time_s or a ramp from
    time_s over duration_s; by ``delta`` from the input's initial value or to
    ``value`` (SI units; ``in_degrees`` records that the file gave degrees)."""

    port: Port
    kind: str
    time_s: float
    duration_s: float = 0.0
    delta: float | None = None
    value: float | None = None
    in_degrees: bool = False

    def target(self, initial: float) -> float:
        if self.delta is not None:
            return initial + self.delta
        assert self.value is not None  # every reader gives a delta or a value
        return self.value


@dataclass(frozen=True)
class Algorithm:
    """``[algorithm]``: the master's grid (``step_s`` from ``start_time_s`` to
    ``stop_time_s``: communication points, events, signals and samples), the algorithm
    (``method``, a name of ``cruisefmu.cosim.algorithms.ALGORITHMS``) and its ``options``
    as given (the keys it takes, e.g. ``rtol``; ``all_options`` adds its defaults)."""

    step_s: float = 0.01
    start_time_s: float = 0.0
    stop_time_s: float = 30.0
    method: str = "gauss-seidel"
    record_stride: int | float = 1  # as given: a whole number (an int) once ``checked``
    order: tuple = ()
    # an algebraic loop of direct feedthrough is an error unless this is true; then the
    # initialization's propagation iterates it (a bounded number of passes)
    iterate_loops: bool = False
    options: dict = field(default_factory=dict)

    @property
    def all_options(self) -> dict:
        """The options in effect: the algorithm's defaults, overridden by the given ones."""
        return {**algorithm_class(self.method).defaults(), **self.options}

    @property
    def steps(self) -> int:
        return int(round((self.stop_time_s - self.start_time_s) / self.step_s))

    def checked(self, where: str, instances=None) -> Algorithm:
        """This algorithm, its values checked (the one place: scenario files, the Python
        builder); a UserError naming ``where.<key>`` otherwise. ``instances``: the names
        ``order`` may list (unchecked when None)."""

        def fail(key: str, expected: str, got) -> UserError:
            return UserError(f"{where}.{key}: expected {expected}, got {got!r}")

        options = algorithm_class(self.method, f"{where}.method").check_options(self.options, where)
        if not (
            isinstance(self.step_s, (int, float)) and math.isfinite(self.step_s) and self.step_s > 0
        ):
            raise fail("step_s", "a communication step > 0", self.step_s)
        if not math.isfinite(self.start_time_s):
            raise fail("start_time_s", "a finite time", self.start_time_s)
        check_times(self.step_s, self.start_time_s, self.stop_time_s, f"{where}.stop_time_s")
        stride = self.record_stride
        if isinstance(stride, bool) or stride != int(stride) or stride < 1:
            raise fail("record_stride", "a whole number >= 1", stride)
        order = self.order
        if instances is not None and (
            any(o not in instances for o in order) or len(set(order)) != len(order)
        ):
            raise fail(
                "order", f"a list of distinct instance names ({', '.join(instances)})", list(order)
            )
        return replace(self, record_stride=int(stride), order=tuple(order), options=options)


@dataclass(frozen=True)
class Export:
    """``[export]``: the ports ``cruisefmu export-fmu`` exposes when it packs the system as
    one FMU. ``None`` is the default: every unconnected input, and the recorded outputs."""

    inputs: tuple | None = None
    outputs: tuple | None = None


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    instances: dict
    connections: tuple
    algorithm: Algorithm
    description: str = ""
    initializer: Initializer | None = None  # from [initial]
    start_values: dict = field(default_factory=dict)
    references: tuple = ()
    record: tuple = ()
    settings: dict = field(default_factory=dict)  # --set: Port -> value, checked by the system
    # --set initial.KEY=VALUE: {KEY: value}, already applied to the initializer (a record of
    # what changed it, for run.json and the variant's folder)
    initial_settings: dict = field(default_factory=dict)
    # the stop time before --stop-time changed it (None: unchanged), for the variant's folder
    file_stop_time_s: float | None = field(default=None, compare=False)
    signals: tuple = ()  # events.Signal objects (Python API)
    export: Export = Export()  # [export]: the ports of export-fmu
    # what the reader had to assume, a line each (an SSP package that gives no step); the
    # command line prints them as warnings
    notes: tuple = field(default=(), compare=False)
    # how the changes are named in messages: {"set": "--set" or "set=", "swap", "record",
    # "signals"} (``cruisefmu.api.with_changes`` fills it in; the system's checks use it)
    change_names: dict = field(default_factory=dict, compare=False)
    # line of each [[connections]] / [[references]] block in the file, 1-based, when known
    block_lines: dict = field(default_factory=dict, compare=False)

    def named(self, change: str, instance: str | None = None) -> str:
        """How the change ``change`` ("set", "swap", "record", "signals") is named; a swap
        by the option that made it for that ``instance`` (``--swap-each`` of compare)."""
        if instance is not None and f"{change}:{instance}" in self.change_names:
            return self.change_names[f"{change}:{instance}"]
        return self.change_names.get(
            change, {"set": "--set", "swap": "--swap", "signals": "signal"}.get(change, change)
        )

    def block(self, table: str, index: int) -> str:
        """The 0-based ``index``-th ``[[table]]`` block as a reader counts it:
        ``[[connections]] 14 (line 57)``, with the line of its header when known."""
        return block_label(table, index, self.block_lines.get(table, ()))

    def with_fmu(self, instance: str, fmu: Path | str, where: str = "--swap") -> Scenario:
        """The same scenario with one instance's FMU file swapped; ``where`` names the
        option or argument in messages (``--swap``, ``swap=``)."""
        if instance not in self.instances:
            raise UserError(
                f"{where} {instance}=...: no instance {instance!r} in {self.path} "
                f"(instances: {', '.join(self.instances)})"
            )
        instances = dict(self.instances)
        spec = instances[instance]
        instances[instance] = replace(
            spec, fmu=Path(fmu).resolve(), original_fmu=spec.original_fmu or spec.fmu
        )
        return replace(
            self, instances=instances, change_names={**self.change_names, f"swap:{instance}": where}
        )

    def with_setting(self, port: Port, value: float, where: str = "--set") -> Scenario:
        """``--set``: a parameter or an unconnected input's start value; it wins over every
        other layer (a parameter is set before initialization and no initializer overwrites
        it; an input is set after the initializer). ``where`` names the option in messages."""
        if port.instance not in self.instances:
            raise UserError(
                f"{where} {port}: no instance {port.instance!r} in {self.path} "
                f"(instances: {', '.join(self.instances)})"
            )
        if not math.isfinite(value):
            raise UserError(f"{where} {port}={value!r}: expected a finite number")
        return replace(self, settings={**self.settings, port: float(value)})

    def with_parameter(self, port: Port, value: float) -> Scenario:
        """The same scenario with one more inline parameter."""
        if port.instance not in self.instances:
            raise UserError(f"--set {port}: no instance {port.instance!r} in {self.path}")
        instances = dict(self.instances)
        spec = instances[port.instance]
        instances[port.instance] = replace(
            spec, parameters={**spec.parameters, port.variable: value}
        )
        return replace(self, instances=instances)

    def with_signal(self, signal) -> Scenario:
        """The same scenario with one more input signal (``cruisefmu.cosim.events``)."""
        if signal.port.instance not in self.instances:
            raise UserError(
                f"signal {signal.port}: no instance {signal.port.instance!r} "
                f"(instances: {', '.join(self.instances)})"
            )
        return replace(self, signals=self.signals + (signal,))

    def with_initializer(self, initializer) -> Scenario:
        return replace(self, initializer=initializer)

    def with_algorithm(
        self, method: str | None = None, options=None, where: str = "--algorithm", names=None
    ) -> Scenario:
        """The same scenario run by the algorithm ``method`` (None: its own) with
        ``options`` ({key: value}) over the scenario's. ``where`` names the change, and
        ``names`` each option ({"rtol": "--rtol"}; default ``<where> 'rtol'``), in
        messages. The scenario's own options that ``method`` does not take are left out,
        a note each; a given option it does not take is a UserError naming it."""
        alg = self.algorithm
        method = alg.method if method is None else method
        cls = algorithm_class(method, where)
        options = dict(options or {})
        labels = {key: (names or {}).get(key, f"{where} {key!r}") for key in options}
        given = cls.check_options(options, where, labels)
        kept = {k: v for k, v in alg.options.items() if k in cls.options}
        notes = tuple(
            f"{where} {method}: the scenario's algorithm.{k} = {v!r} is not an option "
            f"of {method}; left out"
            for k, v in alg.options.items()
            if k not in cls.options
        )
        return replace(
            self,
            algorithm=replace(alg, method=method, options={**kept, **given}),
            notes=self.notes + notes,
        )

    def with_stop_time(self, stop_time_s: float, where: str = "--stop-time") -> Scenario:
        where = f"{where}{'' if where.endswith('=') else ' '}{stop_time_s:g}"
        alg = self.algorithm
        check_times(alg.step_s, alg.start_time_s, stop_time_s, where)
        return replace(
            self,
            algorithm=replace(alg, stop_time_s=float(stop_time_s)),
            file_stop_time_s=(
                alg.stop_time_s if self.file_stop_time_s is None else self.file_stop_time_s
            ),
        )


def check_times(step: float, start: float, stop: float, where: str) -> None:
    if not math.isfinite(stop) or stop <= start:
        raise UserError(f"{where}: expected a stop time after start_time_s={start:g}, got {stop!r}")
    n = (stop - start) / step
    if not math.isfinite(n):
        raise UserError(f"{where}: expected a finite number of steps of {step:g} s, got {stop!r}")
    if abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise UserError(f"{where}: expected a whole number of steps of {step:g} s, got {stop!r}")


def block_label(table: str, index: int, lines=()) -> str:
    """``[[connections]] 14 (line 57)``: the 0-based ``index``-th block numbered from 1,
    with the line of its header from ``lines`` (one per block) when there is one."""
    line = f" (line {lines[index]})" if index < len(lines) else ""
    return f"[[{table}]] {index + 1}{line}"


def show_key(name: str) -> str:
    """A key as written in a message: quoted if it is empty or not printable
    (a newline in a key must not break the one-line message)."""
    return name if name and name.isprintable() else repr(name)


def parse_port(text, where: str) -> Port:
    """``"instance.variable"`` as a Port; a one-line UserError naming ``where`` otherwise."""
    if (
        not isinstance(text, str)
        or text.count(".") != 1
        or not all(text.split("."))
        or not text.isprintable()
    ):
        raise UserError(f"{where}: expected 'instance.variable', got {text!r}")
    instance, variable = text.split(".")
    return Port(instance, variable)
