"""Scenario files (TOML, docs/scenarios.md) read into the records of ``records``.

Every error is one line naming the file and the key. ``[initial]`` selects an
initializer plug-in with a flag key (``trim = true``); which keys exist is not known
here: the caller passes ``initializers``, {key: class or "module:Class"}, and the
chosen class parses its own keys (``cruisefmu.flight.INITIALIZERS`` holds the trim).
"""
from __future__ import annotations

import hashlib
import math
import tomllib
from pathlib import Path
from typing import Mapping

from ..errors import UserError
from .initializers import load_plugin
from .records import (METHODS, NAME_RE, Algorithm, Connection, Export, InstanceSpec, Reference,
                      Scenario, check_times, parse_port, show_key)


class _Reader:
    """Typed access to a TOML table with errors that name the file and key."""

    def __init__(self, path: Path, table: dict, key: str = ""):
        self.path, self.table, self.key = path, table, key

    def _where(self, name: str) -> str:
        return f"{self.path}: {self.key + '.' if self.key else ''}{show_key(name)}"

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
        return _Reader(self.path, value, f"{self.key + '.' if self.key else ''}{show_key(name)}")

    def number(self, name: str, default=None, positive=False, finite=True) -> float:
        value = self.table.get(name, default)
        if value is None:
            raise self.fail(name, "a number")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(name, "a number", value)
        try:
            value = float(value)
        except OverflowError:  # an integer beyond the float range
            raise self.fail(name, "a finite number", value) from None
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


def read_toml(path: Path, what: str) -> dict:
    """A TOML file as a dict; a one-line UserError naming the file otherwise."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"{path}: {what} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read {what} ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: not valid TOML: {exc}") from None


def load(path: Path | str, initializers: Mapping | None = None) -> Scenario:
    """Read and check a scenario file (structure only; FMUs are checked by the system).
    ``initializers``: {``[initial]`` flag key: class or "module:Class"}."""
    path = Path(path)
    return parse(read_toml(path, "scenario file"), path, initializers)


def require_file(path: Path, where: str, what: str, hint: str = "") -> None:
    """A one-line UserError unless ``path`` is a readable file; ``hint`` ends the not-found message."""
    try:
        found = path.is_file()
    except OSError as exc:  # e.g. a file name too long
        raise UserError(f"{where}: cannot read {what} {path} ({exc.strerror})") from None
    if not found:
        raise UserError(f"{where}: {what} {path} not found" + hint)


def load_parameter_file(path: Path, where: str) -> tuple[dict, str]:
    """A parameter file: TOML with a ``[parameters]`` table name -> number.
    Other top-level tables (e.g. the design tool's ``[design]`` record) are
    ignored. Returns (parameters, sha256 of the file)."""
    require_file(path, where, "parameter file",
                 " (written by 'cruisefmu design')" if path.parent.name == "designs" else "")
    data = read_toml(path, "parameter file")
    table = data.get("parameters")
    if not isinstance(table, dict):
        raise UserError(f"{path}: parameters: expected a [parameters] table of name = number")
    r = _Reader(path, table, "parameters")
    values = {name: r.number(name) for name in table}
    return values, hashlib.sha256(path.read_bytes()).hexdigest()


def _resolve(base: Path, text: str, where: str) -> Path:
    try:
        p = Path(text).expanduser()
        return p if p.is_absolute() else (base / p).resolve()
    except (RuntimeError, ValueError, OSError) as exc:  # ~unknown_user, a NUL byte
        raise UserError(f"{where}: not a usable path {text!r} ({exc})") from None


def _initializer(init: _Reader, instances: dict, initializers: Mapping):
    """The initializer that ``[initial]`` selects with ``<key> = true``, parsed by its
    own class, or None."""
    chosen = None
    for key in initializers:
        flag = init.table.get(key, False)
        if not isinstance(flag, bool):
            raise init.fail(key, "true or false", flag)
        if flag:
            if chosen is not None:
                raise UserError(f"{init._where(key)}: only one initializer, {chosen} = true "
                                f"is already set")
            chosen = key
    own = {"start_values", *initializers}
    if chosen is None:
        for name in init.table:
            if name in own:
                continue
            for key, target in initializers.items():
                if name in load_plugin(target).keys:
                    raise UserError(f"{init._where(name)}: only used with {key} = true")
        init.unknown(own)
        return None
    cls = load_plugin(initializers[chosen])
    init.unknown(own | set(cls.keys))
    return cls.parse(init, instances)


def parse(data: dict, path: Path, initializers: Mapping | None = None) -> Scenario:
    """A scenario from the TOML document ``data`` read from ``path``."""
    root = _Reader(path, data)
    root.unknown({"name", "description", "algorithm", "instances", "connections", "initial",
                  "references", "record", "export"})
    base = path.parent
    instances = {}
    inst_table = root.sub("instances", required=True)
    if not inst_table.table:
        raise root.fail("instances", "at least one instance")
    for name in inst_table.table:
        if not NAME_RE.fullmatch(name):
            raise UserError(f"{path}: instances.{show_key(name)}: an instance name is letters, digits "
                            f"and '_' (no dots)")
        r = inst_table.sub(name, required=True)
        r.unknown({"fmu", "parameters", "parameter_file"})
        fmu = _resolve(base, r.string("fmu"), r._where("fmu"))
        params = r.sub("parameters")
        values = {k: params.number(k) for k in params.table}
        pfile, file_values, digest = None, {}, None
        if "parameter_file" in r.table:
            pfile = _resolve(base, r.string("parameter_file"), r._where("parameter_file"))
            file_values, digest = load_parameter_file(pfile, r._where("parameter_file"))
        instances[name] = InstanceSpec(name, fmu, values, pfile, file_values, digest)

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
    alg.unknown({"step_s", "start_time_s", "stop_time_s", "method", "record_stride", "order",
                 "iterate_loops"})
    step = alg.number("step_s", 0.01)
    if step <= 0:
        raise alg.fail("step_s", "a communication step > 0", step)
    start = alg.number("start_time_s", 0.0)
    stop = alg.number("stop_time_s", 30.0)
    check_times(step, start, stop, alg._where("stop_time_s"))
    stride = alg.number("record_stride", 1)
    if stride < 1 or stride != int(stride):
        raise alg.fail("record_stride", "a whole number >= 1", stride)
    order = alg.table.get("order", [])
    if (not isinstance(order, list) or any(not isinstance(o, str) or o not in instances
                                           for o in order)
            or len(set(order)) != len(order)):
        raise alg.fail("order", f"a list of distinct instance names ({', '.join(instances)})", order)
    iterate = alg.table.get("iterate_loops", False)
    if not isinstance(iterate, bool):
        raise alg.fail("iterate_loops", "true or false", iterate)
    algorithm = Algorithm(step, start, stop, alg.string("method", "gauss-seidel", METHODS),
                          int(stride), tuple(order), iterate)

    init = root.sub("initial")
    initializer = _initializer(init, instances, initializers or {})
    sv = init.sub("start_values")
    start_values = {parse_port(k, f"{path}: initial.start_values.{show_key(k)}"): sv.number(k)
                    for k in sv.table}

    references = []
    raw = data.get("references", [])
    if not isinstance(raw, list):
        raise root.fail("references", "an array of tables [[references]]", raw)
    for i, item in enumerate(raw):
        if not isinstance(item, dict):
            raise UserError(f"{path}: references[{i}]: expected a table")
        r = _Reader(path, item, f"references[{i}]")
        r.unknown({"variable", "kind", "time_s", "duration_s", "delta", "value", "delta_deg",
                   "value_deg"})
        kind = r.string("kind", "step", ("step", "ramp"))
        time_s = r.number("time_s", 0.0)
        if time_s < start:
            raise r.fail("time_s", f"a time >= start_time_s={start:g}", time_s)
        k = (time_s - start) / step
        if not math.isfinite(k) or abs(k - round(k)) > 1e-6 * max(1.0, k):
            raise r.fail("time_s", f"a communication point (a multiple of step_s={step:g} s)", time_s)
        duration = r.number("duration_s", 0.0)
        if kind == "ramp" and duration <= 0:
            raise r.fail("duration_s", "a ramp duration > 0", duration)
        if kind == "step" and duration != 0:
            raise r.fail("duration_s", "no duration for a step (kind = 'ramp' has one)", duration)
        given = [key for key in ("delta", "value", "delta_deg", "value_deg") if key in item]
        if len(given) != 1:
            raise UserError(f"{path}: references[{i}]: expected exactly one of 'delta', 'value', "
                            f"'delta_deg' or 'value_deg'")
        key = given[0]
        amount = r.number(key)
        degrees = key.endswith("_deg")
        if degrees:
            amount = math.radians(amount)
        is_delta = key.startswith("delta")
        references.append(Reference(parse_port(item.get("variable"),
                                               f"{path}: references[{i}].variable"),
                                    kind, time_s, duration, amount if is_delta else None,
                                    None if is_delta else amount, degrees))

    rec = data.get("record", {})
    if not isinstance(rec, dict):
        raise root.fail("record", "a table with 'variables'", rec)
    _Reader(path, rec, "record").unknown({"variables"})
    variables = rec.get("variables", [])
    if not isinstance(variables, list):
        raise UserError(f"{path}: record.variables: expected a list of 'instance.variable'")
    record = tuple(parse_port(v, f"{path}: record.variables") for v in variables)

    export = _export(root.sub("export"))

    name = root.string("name", path.stem)
    if not name.strip() or any(c in name for c in "/\\") or name in (".", ".."):
        raise root.fail("name", "a name usable as a folder name (no '/')", name)
    return Scenario(name, path, instances, tuple(connections), algorithm,
                    root.string("description", ""), initializer, start_values, tuple(references), record,
                    export=export)


def _export(table: _Reader) -> Export:
    """``[export]``: ``inputs`` and ``outputs``, lists of 'instance.variable' (absent: the
    default); which ports they may name is checked against the FMUs by the exporter."""
    table.unknown({"inputs", "outputs"})
    lists = {}
    for key in ("inputs", "outputs"):
        if key not in table.table:
            lists[key] = None
            continue
        value = table.table[key]
        if not isinstance(value, list):
            raise table.fail(key, "a list of 'instance.variable'", value)
        ports = tuple(parse_port(v, table._where(key)) for v in value)
        twice = sorted({str(p) for p in ports if ports.count(p) > 1})
        if twice:
            raise UserError(f"{table._where(key)}: {', '.join(twice)} listed twice")
        lists[key] = ports
    return Export(lists["inputs"], lists["outputs"])
