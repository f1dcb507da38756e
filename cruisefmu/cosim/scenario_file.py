"""Scenario files (TOML, docs/scenarios.md) read into the records of ``records``.

Every error is one line naming the file and the key. ``[initial]`` selects an
initializer plug-in with a flag key (``trim = true``); which keys exist is not known
here: the caller passes ``initializers``, {key: class or "module:Class"}, and the
chosen class parses its own keys (``cruisefmu.flight.INITIALIZERS`` holds the trim).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

from ..errors import UserError
from .algorithms import ALGORITHMS, algorithm_class
from .initializers import Initializer, load_plugin
from .records import (
    NAME_RE,
    Algorithm,
    Connection,
    Export,
    InstanceSpec,
    Reference,
    Scenario,
    block_label,
    parse_port,
    show_key,
)
from .toml_input import TableReader
from .toml_input import block_lines as block_lines
from .toml_input import load_parameter_file as load_parameter_file
from .toml_input import read_text as read_text
from .toml_input import read_toml as read_toml
from .toml_input import require_file as require_file


def load(path: Path | str, initializers: Mapping | None = None) -> Scenario:
    """Read and check a scenario file (structure only; FMUs are checked by the system).
    ``initializers``: {``[initial]`` flag key: class or "module:Class"}."""
    path = Path(path)
    text = read_text(path, "scenario file")
    return parse(
        read_toml(path, "scenario file", text),
        path,
        initializers,
        {t: block_lines(text, t) for t in ("connections", "references")},
    )


def _resolve(base: Path, text: str, where: str) -> Path:
    try:
        p = Path(text).expanduser()
        return p if p.is_absolute() else (base / p).resolve()
    except (RuntimeError, ValueError, OSError) as exc:  # ~unknown_user, a NUL byte
        raise UserError(f"{where}: not a usable path {text!r} ({exc})") from None


def _initializer(init: TableReader, instances: dict, initializers: Mapping) -> Initializer | None:
    """The initializer that ``[initial]`` selects with ``<key> = true``, parsed by its
    own class, or None."""
    chosen = None
    for key in initializers:
        flag = init.table.get(key, False)
        if not isinstance(flag, bool):
            raise init.fail(key, "true or false", flag)
        if flag:
            if chosen is not None:
                raise UserError(
                    f"{init._where(key)}: only one initializer, {chosen} = true is already set"
                )
            chosen = key
    own = {"start_values", *initializers}
    if chosen is None:
        for name in init.table:
            if name in own:
                continue
            for key, target in initializers.items():
                offered: type[Initializer] = load_plugin(target)
                if name in offered.keys:
                    raise UserError(f"{init._where(name)}: only used with {key} = true")
        init.unknown(own)
        return None
    cls: type[Initializer] = load_plugin(initializers[chosen])
    init.unknown(own | set(cls.keys))
    return cls.parse(init, instances)


def with_initial(sc: Scenario, key: str, value: float, where: str = "--set") -> Scenario:
    """The scenario with one number of its ``[initial]`` initializer changed
    (``--set initial.KEY=VALUE``, e.g. the trim's airspeed_mps), parsed and checked by the
    initializer as a file's value is; ``where`` names the option in messages."""
    init = sc.initializer
    label = f"{where} initial.{key}={value:g}"
    if init is None or not hasattr(init, "as_toml"):
        raise UserError(
            f"{label}: {sc.path} has no initializer whose keys can be set "
            "([initial] with e.g. trim = true)"
        )
    table = init.as_toml()
    numbers = [
        k
        for k in init.keys
        if isinstance(table.get(k), (int, float)) and not isinstance(table.get(k), bool)
    ]
    if key not in numbers:
        raise UserError(
            f"{label}: the {init.key} initializer has no number {key!r} (expected "
            f"one of {', '.join(numbers)})"
        )
    new = type(init).parse(TableReader(Path(where), {**table, key: value}, "initial"), sc.instances)
    return replace(sc, initializer=new, initial_settings={**sc.initial_settings, key: value})


TOP_KEYS = (
    "name",
    "description",
    "algorithm",
    "instances",
    "connections",
    "initial",
    "references",
    "record",
    "export",
)


def parse(
    data: dict, path: Path, initializers: Mapping | None = None, lines: Mapping | None = None
) -> Scenario:
    """A scenario from the TOML document ``data`` read from ``path``; ``lines``: the
    header line of each ``[[connections]]`` and ``[[references]]`` block (``block_lines``)."""
    lines = {
        t: v
        for t, v in (lines or {}).items()
        if isinstance(data.get(t), list) and len(v) == len(data[t])
    }
    root = TableReader(path, data)
    root.unknown(TOP_KEYS)
    instances = _instances(root)
    connections = _connections(root, lines.get("connections", ()))
    algorithm = _algorithm(root, instances)
    initializer, start_values = _initial(root, instances, initializers or {})
    references = _references(root, algorithm, lines.get("references", ()))
    record = _record(root)
    export = _export(root.sub("export"))
    name = root.string("name", path.stem)
    if not name.strip() or any(c in name for c in "/\\") or name in (".", ".."):
        raise root.fail("name", "a name usable as a folder name (no '/')", name)
    return Scenario(
        name,
        path,
        instances,
        connections,
        algorithm,
        root.string("description", ""),
        initializer,
        start_values,
        references,
        record,
        export=export,
        block_lines=lines,
    )


def _instances(root: TableReader) -> dict:
    """``[instances.<name>]``: FMU file, inline parameters, parameter file."""
    path, base = root.path, root.path.parent
    instances = {}
    inst_table = root.sub("instances", required=True)
    if not inst_table.table:
        raise root.fail("instances", "at least one instance")
    for name in inst_table.table:
        if not NAME_RE.fullmatch(name):
            raise UserError(
                f"{path}: instances.{show_key(name)}: an instance name is letters, "
                f"digits and '_' (no dots)"
            )
        r = inst_table.sub(name, required=True)
        r.unknown({"fmu", "parameters", "parameter_file"})
        fmu = _resolve(base, r.string("fmu"), r._where("fmu"))
        params = r.sub("parameters")
        values = {k: params.number(k) for k in params.table}
        pfile, digest = None, None
        file_values: dict[str, float] = {}
        if "parameter_file" in r.table:
            pfile = _resolve(base, r.string("parameter_file"), r._where("parameter_file"))
            file_values, digest = load_parameter_file(pfile, r._where("parameter_file"))
        instances[name] = InstanceSpec(name, fmu, values, pfile, file_values, digest)
    return instances


def _blocks(root: TableReader, table: str) -> list:
    raw = root.table.get(table, [])
    if not isinstance(raw, list):
        raise root.fail(table, f"an array of tables [[{table}]]", raw)
    return raw


def _connections(root: TableReader, lines) -> tuple:
    """``[[connections]]``: ``from`` one output ``to`` one or more inputs."""
    path, connections = root.path, []
    for i, item in enumerate(_blocks(root, "connections")):
        label = block_label("connections", i, lines)
        where = f"{path}: {label}"
        if not isinstance(item, dict):
            raise UserError(f"{where}: expected a table with 'from' and 'to'")
        r = TableReader(path, item, label)
        r.unknown({"from", "to"})
        targets = item.get("to")
        if isinstance(targets, str):
            targets = [targets]
        if not isinstance(targets, list) or not targets:
            raise r.fail("to", "a port 'instance.variable' or a list of them", targets)
        connections.append(
            Connection(
                parse_port(item.get("from"), f"{where}: from"),
                tuple(parse_port(t, f"{where}: to") for t in targets),
            )
        )
    return tuple(connections)


ALGORITHM_KEYS = (
    "step_s",
    "start_time_s",
    "stop_time_s",
    "method",
    "record_stride",
    "order",
    "iterate_loops",
)
"""The ``[algorithm]`` keys of every algorithm; the others are the options of the one that
``method`` names (its class's ``options``)."""


def _algorithm(root: TableReader, instances: dict) -> Algorithm:
    """``[algorithm]``: typed here, its values checked by ``Algorithm.checked``."""
    alg = root.sub("algorithm")
    method = alg.table.get("method", "gauss-seidel")
    if not isinstance(method, str) or method not in ALGORITHMS:
        raise alg.fail("method", f"one of {', '.join(ALGORITHMS)}", method)
    takes = algorithm_class(method).options
    for name in alg.table:
        if name in ALGORITHM_KEYS or name in takes:
            continue
        users = [n for n in ALGORITHMS if name in algorithm_class(n).options]
        if users:
            raise UserError(
                f"{alg._where(name)}: only used with method = "
                f"{' or '.join(map(repr, users))} (method is {method!r})"
            )
        alg.unknown({*ALGORITHM_KEYS, *takes})
    order = alg.table.get("order", [])
    if not isinstance(order, list) or any(not isinstance(o, str) for o in order):
        raise alg.fail(
            "order", f"a list of distinct instance names ({', '.join(instances)})", order
        )
    stride = alg.number("record_stride", 1)
    iterate = alg.table.get("iterate_loops", False)
    if not isinstance(iterate, bool):
        raise alg.fail("iterate_loops", "true or false", iterate)
    return Algorithm(
        alg.number("step_s", 0.01),
        alg.number("start_time_s", 0.0),
        alg.number("stop_time_s", 30.0),
        method,
        int(stride) if stride == int(stride) else stride,
        tuple(order),
        iterate,
        {k: alg.table[k] for k in takes if k in alg.table},
    ).checked(f"{root.path}: algorithm", instances)


def _initial(root: TableReader, instances: dict, initializers: Mapping) -> tuple:
    """``[initial]``: the initializer it selects and ``start_values``."""
    path = root.path
    init = root.sub("initial")
    initializer = _initializer(init, instances, initializers)
    sv = init.sub("start_values")
    start_values = {
        parse_port(k, f"{path}: initial.start_values.{show_key(k)}"): sv.number(k) for k in sv.table
    }
    return initializer, start_values


def _references(root: TableReader, algorithm: Algorithm, lines) -> tuple:
    """``[[references]]``: steps and ramps of unconnected inputs at communication points."""
    path, references = root.path, []
    start, step = algorithm.start_time_s, algorithm.step_s
    for i, item in enumerate(_blocks(root, "references")):
        label = block_label("references", i, lines)
        if not isinstance(item, dict):
            raise UserError(f"{path}: {label}: expected a table")
        r = TableReader(path, item, label)
        r.unknown(
            {"variable", "kind", "time_s", "duration_s", "delta", "value", "delta_deg", "value_deg"}
        )
        kind = r.string("kind", "step", ("step", "ramp"))
        time_s = r.number("time_s", 0.0)
        if time_s < start:
            raise r.fail("time_s", f"a time >= start_time_s={start:g}", time_s)
        k = (time_s - start) / step
        if not math.isfinite(k) or abs(k - round(k)) > 1e-6 * max(1.0, k):
            raise r.fail(
                "time_s", f"a communication point (a multiple of step_s={step:g} s)", time_s
            )
        duration = r.number("duration_s", 0.0)
        if kind == "ramp" and duration <= 0:
            raise r.fail("duration_s", "a ramp duration > 0", duration)
        if kind == "step" and duration != 0:
            raise r.fail("duration_s", "no duration for a step (kind = 'ramp' has one)", duration)
        given = [key for key in ("delta", "value", "delta_deg", "value_deg") if key in item]
        if len(given) != 1:
            raise UserError(
                f"{path}: {label}: expected exactly one of 'delta', 'value', "
                f"'delta_deg' or 'value_deg'"
            )
        key = given[0]
        amount = r.number(key)
        degrees = key.endswith("_deg")
        if degrees:
            amount = math.radians(amount)
        is_delta = key.startswith("delta")
        references.append(
            Reference(
                parse_port(item.get("variable"), f"{path}: {label}: variable"),
                kind,
                time_s,
                duration,
                amount if is_delta else None,
                None if is_delta else amount,
                degrees,
            )
        )
    return tuple(references)


def _record(root: TableReader) -> tuple:
    """``[record]``: the variables to record (none: every output)."""
    path = root.path
    rec = root.table.get("record", {})
    if not isinstance(rec, dict):
        raise root.fail("record", "a table with 'variables'", rec)
    TableReader(path, rec, "record").unknown({"variables"})
    variables = rec.get("variables", [])
    if not isinstance(variables, list):
        raise UserError(f"{path}: record.variables: expected a list of 'instance.variable'")
    return tuple(parse_port(v, f"{path}: record.variables") for v in variables)


def _export(table: TableReader) -> Export:
    """``[export]``: ``inputs`` and ``outputs``, lists of 'instance.variable' (absent: the
    default); which ports they may name is checked against the FMUs by the exporter."""
    table.unknown({"inputs", "outputs"})
    lists: dict[str, tuple | None] = {}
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
