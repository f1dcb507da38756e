"""Scenario files (TOML): typed records, parsed apart from running.

A scenario declares FMU instances, connections, parameters, the initial
condition (a trim or explicit start values), reference signals as timed
events on unconnected inputs, the algorithm and what to record. See
docs/scenarios.md for the format; every error names the file and key.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from .errors import UserError

METHODS = ("gauss-seidel", "jacobi")


@dataclass(frozen=True)
class Port:
    instance: str
    variable: str

    def __str__(self) -> str:
        return f"{self.instance}.{self.variable}"


@dataclass(frozen=True)
class InstanceSpec:
    name: str
    fmu: Path
    parameters: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Connection:
    source: Port
    targets: tuple


@dataclass(frozen=True)
class Reference:
    """A timed change of an unconnected input: a step at time_s or a ramp from
    time_s over duration_s; by ``delta`` from its initial value or to ``value``."""
    port: Port
    kind: str
    time_s: float
    duration_s: float = 0.0
    delta: float | None = None
    value: float | None = None

    def level(self, t: float, initial: float) -> float | None:
        """Value at time t, or None before the event starts."""
        if t < self.time_s - 1e-9:
            return None
        final = initial + self.delta if self.delta is not None else self.value
        if self.kind == "step" or t >= self.time_s + self.duration_s:
            return final
        return initial + (final - initial) * (t - self.time_s) / self.duration_s


@dataclass(frozen=True)
class TrimSpec:
    airspeed_mps: float
    altitude_m: float
    flight_path_rad: float
    airframe: str = "airframe"
    engine: str = "engine"
    autopilot: str | None = "autopilot"


@dataclass(frozen=True)
class Algorithm:
    step_s: float = 0.01
    start_time_s: float = 0.0
    stop_time_s: float = 30.0
    method: str = "gauss-seidel"
    record_stride: int = 1
    order: tuple = ()

    @property
    def steps(self) -> int:
        return int(round((self.stop_time_s - self.start_time_s) / self.step_s))


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    instances: dict
    connections: tuple
    algorithm: Algorithm
    description: str = ""
    trim: TrimSpec | None = None
    start_values: dict = field(default_factory=dict)
    references: tuple = ()
    record: tuple = ()

    def with_fmu(self, instance: str, fmu: Path) -> "Scenario":
        """The same scenario with one instance's FMU file swapped."""
        if instance not in self.instances:
            raise UserError(f"--swap {instance}=...: no instance {instance!r} in {self.path} "
                            f"(instances: {', '.join(self.instances)})")
        instances = dict(self.instances)
        instances[instance] = replace(instances[instance], fmu=Path(fmu))
        return replace(self, instances=instances)

    def with_parameter(self, port: Port, value: float) -> "Scenario":
        if port.instance not in self.instances:
            raise UserError(f"--set {port}: no instance {port.instance!r} in {self.path}")
        instances = dict(self.instances)
        spec = instances[port.instance]
        instances[port.instance] = replace(spec, parameters={**spec.parameters, port.variable: value})
        return replace(self, instances=instances)


# ----------------------------------------------------------------------------- parsing
class _Reader:
    """Typed access to a TOML table with errors that name the file and key."""

    def __init__(self, path: Path, table: dict, key: str = ""):
        self.path, self.table, self.key = path, table, key

    def _where(self, name: str) -> str:
        return f"{self.path}: {self.key + '.' if self.key else ''}{name}"

    def fail(self, name: str, expected: str, got=None) -> UserError:
        tail = f", got {got!r}" if got is not None else ""
        return UserError(f"{self._where(name)}: expected {expected}{tail}")

    def sub(self, name: str, required: bool = False) -> "_Reader":
        value = self.table.get(name, None)
        if value is None:
            if required:
                raise self.fail(name, "a table")
            value = {}
        if not isinstance(value, dict):
            raise self.fail(name, "a table", value)
        return _Reader(self.path, value, f"{self.key + '.' if self.key else ''}{name}")

    def number(self, name: str, default=None, positive=False, finite=True) -> float:
        value = self.table.get(name, default)
        if value is None:
            raise self.fail(name, "a number")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(name, "a number", value)
        value = float(value)
        if finite and not math.isfinite(value):
            raise self.fail(name, "a finite number", value)
        if positive and value <= 0:
            raise self.fail(name, "a number > 0", value)
        return value

    def string(self, name: str, default=None, choices=None) -> str:
        value = self.table.get(name, default)
        if not isinstance(value, str):
            raise self.fail(name, "a string" if choices is None else f"one of {', '.join(choices)}",
                            value)
        if choices is not None and value not in choices:
            raise self.fail(name, f"one of {', '.join(choices)}", value)
        return value

    def unknown(self, allowed) -> None:
        for name in self.table:
            if name not in allowed:
                raise UserError(f"{self._where(name)}: unknown key (expected one of "
                                f"{', '.join(sorted(allowed))})")


def parse_port(text, where: str) -> Port:
    if not isinstance(text, str) or text.count(".") != 1 or not all(text.split(".")):
        raise UserError(f"{where}: expected 'instance.variable', got {text!r}")
    instance, variable = text.split(".")
    return Port(instance, variable)


def load(path: Path | str) -> Scenario:
    """Read and check a scenario file (structure only; FMUs are checked by the system)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"{path}: scenario file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read scenario file ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: not valid TOML: {exc}") from None
    return parse(data, path)


def parse(data: dict, path: Path) -> Scenario:
    root = _Reader(path, data)
    root.unknown({"name", "description", "algorithm", "instances", "connections", "initial",
                  "references", "record"})
    base = path.parent
    instances = {}
    inst_table = root.sub("instances", required=True)
    if not inst_table.table:
        raise root.fail("instances", "at least one instance")
    for name in inst_table.table:
        r = inst_table.sub(name, required=True)
        r.unknown({"fmu", "parameters"})
        fmu = (base / r.string("fmu")).resolve() if not Path(r.string("fmu")).is_absolute() \
            else Path(r.string("fmu"))
        params = r.sub("parameters")
        values = {k: params.number(k) for k in params.table}
        instances[name] = InstanceSpec(name, fmu, values)

    connections = []
    raw = data.get("connections", [])
    if not isinstance(raw, list):
        raise root.fail("connections", "an array of tables [[connections]]", raw)
    for i, item in enumerate(raw):
        where = f"{path}: connections[{i}]"
        if not isinstance(item, dict):
            raise UserError(f"{where}: expected a table with 'from' and 'to'")
        r = _Reader(path, item, f"connections[{i}]")
        r.unknown({"from", "to"})
        targets = item.get("to")
        if isinstance(targets, str):
            targets = [targets]
        if not isinstance(targets, list) or not targets:
            raise r.fail("to", "a port 'instance.variable' or a list of them", targets)
        connections.append(Connection(parse_port(item.get("from"), f"{where}.from"),
                                      tuple(parse_port(t, f"{where}.to") for t in targets)))

    alg = root.sub("algorithm")
    alg.unknown({"step_s", "start_time_s", "stop_time_s", "method", "record_stride", "order"})
    step = alg.number("step_s", 0.01)
    if step <= 0:
        raise alg.fail("step_s", "a communication step > 0", step)
    start = alg.number("start_time_s", 0.0)
    stop = alg.number("stop_time_s", 30.0)
    if stop <= start:
        raise alg.fail("stop_time_s", f"a stop time after start_time_s={start:g}", stop)
    n = (stop - start) / step
    if abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise alg.fail("stop_time_s", f"a whole number of steps of {step:g} s", stop)
    stride = alg.number("record_stride", 1)
    if stride < 1 or stride != int(stride):
        raise alg.fail("record_stride", "a whole number >= 1", stride)
    order = alg.table.get("order", [])
    if not isinstance(order, list) or any(o not in instances for o in order):
        raise alg.fail("order", f"a list of instance names ({', '.join(instances)})", order)
    algorithm = Algorithm(step, start, stop, alg.string("method", "gauss-seidel", METHODS),
                          int(stride), tuple(order))

    init = root.sub("initial")
    init.unknown({"trim", "airspeed_mps", "altitude_m", "flight_path_deg", "airframe", "engine",
                  "autopilot", "start_values"})
    trim = None
    if init.table.get("trim", False) is True:
        trim = TrimSpec(init.number("airspeed_mps", positive=True), init.number("altitude_m"),
                        math.radians(init.number("flight_path_deg", 0.0)),
                        init.string("airframe", "airframe"), init.string("engine", "engine"),
                        init.table.get("autopilot", "autopilot"))
        for role in ("airframe", "engine"):
            if getattr(trim, role) not in instances:
                raise init.fail(role, f"an instance name ({', '.join(instances)})", getattr(trim, role))
        if trim.autopilot is not None and trim.autopilot not in instances:
            trim = replace(trim, autopilot=None)
    elif "trim" in init.table and init.table["trim"] is not False:
        raise init.fail("trim", "true or false", init.table["trim"])
    sv = init.sub("start_values")
    start_values = {parse_port(k, f"{path}: initial.start_values.{k}"): sv.number(k)
                    for k in sv.table}

    references = []
    raw = data.get("references", [])
    if not isinstance(raw, list):
        raise root.fail("references", "an array of tables [[references]]", raw)
    for i, item in enumerate(raw):
        if not isinstance(item, dict):
            raise UserError(f"{path}: references[{i}]: expected a table")
        r = _Reader(path, item, f"references[{i}]")
        r.unknown({"variable", "kind", "time_s", "duration_s", "delta", "value"})
        kind = r.string("kind", "step", ("step", "ramp"))
        time_s = r.number("time_s", 0.0)
        k = (time_s - start) / step
        if abs(k - round(k)) > 1e-6:
            raise r.fail("time_s", f"a communication point (a multiple of step_s={step:g} s)", time_s)
        duration = r.number("duration_s", 0.0)
        if kind == "ramp" and duration <= 0:
            raise r.fail("duration_s", "a ramp duration > 0", duration)
        has_delta, has_value = "delta" in item, "value" in item
        if has_delta == has_value:
            raise UserError(f"{path}: references[{i}]: expected exactly one of 'delta' or 'value'")
        references.append(Reference(parse_port(item.get("variable"), f"{path}: references[{i}].variable"),
                                    kind, time_s, duration,
                                    r.number("delta") if has_delta else None,
                                    r.number("value") if has_value else None))

    rec = data.get("record", {})
    if not isinstance(rec, dict):
        raise root.fail("record", "a table with 'variables'", rec)
    variables = rec.get("variables", [])
    if not isinstance(variables, list):
        raise UserError(f"{path}: record.variables: expected a list of 'instance.variable'")
    record = tuple(parse_port(v, f"{path}: record.variables") for v in variables)

    name = root.string("name", path.stem)
    return Scenario(name, path, instances, tuple(connections), algorithm,
                    root.string("description", ""), trim, start_values, tuple(references), record)
