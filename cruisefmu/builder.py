"""``SystemBuilder``: a system built in Python instead of TOML (docs/api.md), giving the same
``Scenario`` record the TOML parser makes and checking each call as it is made; and the
parsing of a port and of a signal function that ``cruisefmu.api`` shares with it."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

from .cosim import scenario_file
from .cosim.events import FunctionSignal
from .cosim.records import (
    NAME_RE,
    Algorithm,
    Connection,
    InstanceSpec,
    Port,
    Reference,
    Scenario,
    parse_port,
)
from .cosim.system import (
    FmuInfo,
    System,
    build_system,
    check_connection,
    check_parameter,
    read_fmu,
    require_port,
)
from .errors import UserError


def as_port(text, where: str) -> Port:
    return text if isinstance(text, Port) else parse_port(text, where)


def function_signal(name: str, function, where: str) -> FunctionSignal:
    """An input driven by ``function(t_s)``; anything but a callable is a one-line UserError
    (a constant value is ``set=``'s)."""
    port = as_port(name, f"{where} {name!r}")
    if not callable(function):
        raise UserError(
            f"{where} {{{str(port)!r}: {function!r}}}: expected a function of the "
            f"time t_s giving the input's value; a constant is set={{{str(port)!r}: "
            f"{function!r}}}"
        )
    return FunctionSignal(port, function)


class SystemBuilder:
    """A system built in Python instead of TOML; gives the same ``Scenario`` record a
    file would, so every check of the blueprint applies::

        b = SystemBuilder("engines", step_s=0.01, stop_time_s=2.0)
        b.add("simple", "fmus/EngineSimple.fmu", parameters={"throttle_start_norm": 0.4})
        b.connect("simple.thrust_N", "other.thrust_N")
        result = simulate(b)
    """

    def __init__(
        self,
        name: str = "system",
        step_s: float = 0.01,
        stop_time_s: float = 10.0,
        method: str = "gauss-seidel",
        start_time_s: float = 0.0,
        record_stride: int = 1,
    ):
        self.name = name
        self._instances: dict[str, InstanceSpec] = {}
        self._connections: list[Connection] = []
        self._start_values: dict[Port, float] = {}
        self._references: list[Reference] = []
        self._signals: list[FunctionSignal] = []
        self._record: list[Port] = []
        self._initializer = None
        # instance -> FmuInfo, read by add: every later call is checked at once
        self._fmus: dict[str, FmuInfo] = {}
        self.algorithm(
            method=method,
            step_s=step_s,
            stop_time_s=stop_time_s,
            start_time_s=start_time_s,
            record_stride=record_stride,
        )

    @property
    def path(self) -> Path:
        return Path(f"<python:{self.name}>")

    def algorithm(
        self,
        method: str | None = None,
        step_s: float | None = None,
        stop_time_s: float | None = None,
        start_time_s: float | None = None,
        record_stride: int | None = None,
        order: Iterable[str] | None = None,
        iterate_loops: bool | None = None,
        **options,
    ):
        """The ``[algorithm]`` table: what is given changes; ``options`` are the
        algorithm's own keys (e.g. ``rtol=1e-4``), kept while the method stays."""
        old = getattr(self, "_algorithm", Algorithm())
        same = method is None or method == old.method
        new = Algorithm(
            step_s if step_s is not None else old.step_s,
            start_time_s if start_time_s is not None else old.start_time_s,
            stop_time_s if stop_time_s is not None else old.stop_time_s,
            method if method is not None else old.method,
            record_stride if record_stride is not None else old.record_stride,
            tuple(order) if order is not None else old.order,
            bool(iterate_loops) if iterate_loops is not None else old.iterate_loops,
            {**(old.options if same else {}), **options},
        ).checked(f"{self.path}: algorithm")
        self._algorithm = new
        return self

    def add(
        self,
        name: str,
        fmu: Path | str,
        parameters: Mapping[str, float] | None = None,
        parameter_file: Path | str | None = None,
    ):
        """An FMU instance, with parameters (and a parameter file under them). The FMU is
        read now: a missing or unreadable file, or a parameter it does not have, is a
        one-line UserError naming this call."""
        where = f"{self.path}: add({name!r}, {str(fmu)!r})"
        if not NAME_RE.fullmatch(name):
            raise UserError(f"{self.path}: instance {name!r}: a name is letters, digits and '_'")
        if name in self._instances:
            raise UserError(f"{self.path}: instance {name!r} is already added")
        info = read_fmu(Path(fmu), name, where)
        pfile: Path | None = None
        file_values: dict = {}
        digest: str | None = None
        if parameter_file is not None:
            pfile = Path(parameter_file).resolve()
            file_values, digest = scenario_file.load_parameter_file(
                pfile, f"{self.path}: {name}.parameter_file"
            )
        values = {k: float(v) for k, v in (parameters or {}).items()}
        for param, value in {**file_values, **values}.items():
            check_parameter(
                {name: info}, Port(name, param), value, f"{where}: parameters {param!r}"
            )
        self._fmus[name] = info
        self._instances[name] = InstanceSpec(
            name, Path(fmu).resolve(), values, pfile, file_values, digest
        )
        return self

    def _checked(self, port, where: str, causalities=None) -> Port:
        """``port`` parsed and found among the instances added so far."""
        port = as_port(port, where)
        require_port(self._fmus, port, where, causalities)
        return port

    def connect(self, source: str, *targets: str):
        """``source`` output to one or more inputs (``"instance.variable"``), checked now:
        instances added, an output to inputs, one type and unit."""
        where = f"{self.path}: connect({', '.join(repr(str(p)) for p in (source, *targets))})"
        if not targets:
            raise UserError(f"{where}: expected at least one target")
        src = self._checked(source, where, ("output",))
        dsts = tuple(as_port(t, where) for t in targets)
        for target in dsts:
            check_connection(self._fmus, src, target, where)
        self._connections.append(Connection(src, dsts))
        return self

    def start(self, port: str, value: float):
        """A start value: a parameter or an unconnected input (``initial.start_values``)."""
        where = f"{self.path}: start({str(port)!r}, {value!r})"
        checked = self._checked(port, where, ("input", "parameter"))
        self._fmus[checked.instance].check_value(checked, float(value), where)
        self._start_values[checked] = float(value)
        return self

    def step(
        self, port: str, time_s: float, value: float | None = None, delta: float | None = None
    ):
        """A step of an unconnected input at ``time_s``: to ``value`` or by ``delta``."""
        self._references.append(self._reference(port, "step", time_s, 0.0, value, delta))
        return self

    def ramp(
        self,
        port: str,
        time_s: float,
        duration_s: float,
        value: float | None = None,
        delta: float | None = None,
    ):
        self._references.append(self._reference(port, "ramp", time_s, duration_s, value, delta))
        return self

    def _reference(self, port, kind, time_s, duration_s, value, delta) -> Reference:
        if (value is None) == (delta is None):
            raise UserError(f"{self.path}: {kind} {port}: expected exactly one of value or delta")
        return Reference(
            self._checked(port, f"{self.path}: {kind}({str(port)!r})", ("input",)),
            kind,
            float(time_s),
            float(duration_s),
            delta,
            value,
        )

    def signal(self, port: str, function: Callable[[float], float]):
        """Drive an unconnected input by ``function(t_s)`` at every communication point."""
        self._checked(port, f"{self.path}: signal({str(port)!r})", ("input",))
        self._signals.append(function_signal(port, function, f"{self.path}: signal()"))
        return self

    def record(self, *ports: str):
        self._record += [self._checked(p, f"{self.path}: record({str(p)!r})") for p in ports]
        return self

    def initializer(self, initializer):
        """An initializer plug-in, e.g. ``TrimInitializer(54.0, 2438.0)``."""
        self._initializer = initializer
        return self

    def scenario(self) -> Scenario:
        if not self._instances:
            raise UserError(f"{self.path}: expected at least one instance (SystemBuilder.add)")
        algorithm = self._algorithm.checked(f"{self.path}: algorithm", self._instances)
        return Scenario(
            self.name,
            self.path,
            dict(self._instances),
            tuple(self._connections),
            algorithm,
            "",
            self._initializer,
            dict(self._start_values),
            tuple(self._references),
            tuple(self._record),
            signals=tuple(self._signals),
        )

    def system(self) -> System:
        """The checked blueprint (FMUs read, wiring and values checked)."""
        return build_system(self.scenario())
