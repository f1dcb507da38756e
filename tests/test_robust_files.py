"""Random and malformed scenario and sweep files: a clear error or a valid run, never a traceback.

Each example starts from a shipped scenario (or sweep) parsed into a dict, with
its FMU paths pointing at the session's fresh FMUs, and mutates it: keys
deleted, values replaced by other types, random strings, NaN, +-inf, huge,
tiny and negative numbers, unknown keys added, ports corrupted ("a.b.c",
"", ".x", valid ports of the wrong kind), list items duplicated; or the file
is replaced by random bytes, or the valid text is truncated or has a byte
flipped. The result is written as TOML (a small writer below; arrays of tables
as arrays of inline tables, which parse to the same dict) and must either load
and check (``cruisefmu.cosim.scenario.load`` + ``cruisefmu.cosim.system.build_system``,
``cruisefmu.studies.sweep.spec.load_sweep``) or raise ``UserError`` with a one-line
message naming the file; any other exception fails the example. A subset goes
through the command line in-process (``cruisefmu run ... --stop-time 0.05``,
``cruisefmu sweep`` for files that do not load): exit status 0, 1 or 2 and no
traceback on stdout or stderr.

The CLI examples keep to values that do not reach a known slave bug (an
invalid start parameter makes pythonfmu return fmi2Fatal, after which the
master's fmi2FreeInstance corrupts the heap; see tests/test_robust_fmus.py),
since a heap corruption would take this test process down: their pools hold
no FMU parameter names.
"""
from __future__ import annotations

import copy
import math
import shutil
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cruisefmu.cli import main
from cruisefmu.errors import UserError
from cruisefmu.api import load_scenario as load
from cruisefmu.studies.sweep.spec import load_sweep
from cruisefmu.cosim.system import build_system, read_fmu

from helpers.scenario_files import MANOEUVRES, SCENARIOS, SHIPPED, copy_scenario

SETTINGS = dict(deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow, HealthCheck.data_too_large])
FMU_MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")


# ----------------------------------------------------------------------------- TOML writer
def _string(s: str) -> str:
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_string(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML for {v!r}")


def dumps(data: dict) -> str:
    return "".join(f"{_string(k)} = {_value(v)}\n" for k, v in data.items())


def _same(a, b) -> bool:
    """Equality with NaN equal to NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def world(tmp_path_factory, fmu_dir):
    """A folder with the shipped scenarios (FMUs from fmu_dir, placeholder design)
    and the shipped sweeps (FMU axis values pointing at fmu_dir), and their parsed dicts."""
    root = tmp_path_factory.mktemp("robust_files")
    scen = root / "scenarios"
    texts = {}
    for name in SHIPPED:
        path = copy_scenario(name, scen, fmu_dir)
        texts[name] = path.read_text(encoding="utf-8")
    sweeps = scen / "sweeps"
    sweeps.mkdir()
    sweep_dicts = {}
    for path in sorted((SCENARIOS / "sweeps").glob("*.toml")):
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        for axis in data["axes"]:
            if axis["target"].startswith("fmu:"):
                axis["values"] = [str(fmu_dir / Path(v).name) for v in axis["values"]]
        sweep_dicts[path.stem] = data
    ports, parameter_ports = [], []
    for model in FMU_MODELS:
        info = read_fmu(fmu_dir / f"{model}.fmu", model)
        for name, v in info.variables.items():
            for inst in ("airframe", "engine", "autopilot"):
                (parameter_ports if v.causality == "parameter" else ports).append(f"{inst}.{name}")
    return {"root": root, "dir": scen, "sweeps": sweeps, "texts": texts,
            "scenarios": {n: tomllib.loads(t) for n, t in texts.items()},
            "sweep_dicts": sweep_dicts, "fmu_dir": fmu_dir,
            "ports": sorted(set(ports)), "parameter_ports": sorted(set(parameter_ports))}


def test_the_toml_writer_round_trips_the_shipped_files(world):
    for data in [*world["scenarios"].values(), *world["sweep_dicts"].values()]:
        assert _same(tomllib.loads(dumps(data)), data)
    odd = {"k\n\"\\\x7f": [1, -0.0, math.nan, -math.inf, 5e-324, 10 ** 30, "\x00é", {"": True}]}
    assert _same(tomllib.loads(dumps(odd)), odd)


def test_every_shipped_scenario_and_sweep_loads_unchanged(world):
    for name in SHIPPED:
        build_system(load(world["dir"] / f"{name}.toml"))
    for name, data in world["sweep_dicts"].items():
        path = world["sweeps"] / f"{name}.toml"
        path.write_text(dumps(data), encoding="utf-8")
        assert len(load_sweep(path).cases()) > 1


# ----------------------------------------------------------------------------- strategies
NASTY_NUMBERS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 0, 0.0, -0.0, -1, -1.0, -54.0,
                 1e-308, 5e-324, 1e-9, 0.005, 0.013, 1e16, 10 ** 30, -(10 ** 30), 10 ** 400,
                 -(10 ** 400), 2 ** 63, 2 ** 64, 7, 1, True, False)
BAD_STRINGS = ("", ".", "..", "a.b.c", ".x", "x.", "a..b", "airframe.", ".thrust_N",
               "airframe.nope", "nope.thrust_N", "airframe.thrust_N.x", "a b", "a/b", "/", "~",
               "~nobody/x.fmu", "x" * 300, "a\x00b", "\n", "line\nbreak", "é", "%s %d",
               "{fmus}", "gauss-seidel", "jacobi", "step", "ramp", "nan", "inf", "1e308",
               "designs/autopilot_complex.toml", "designs/nope.toml", "cruise.toml",
               "../fmus/Airframe.fmu", "Airframe.fmu", "airframe", "engine", "autopilot",
               "trim.airspeed_mps", "fmu:engine", "fmu:", "reference.autopilot.airspeed_ref_mps.delta",
               "airframe.mass_kg", "trim_throttle", "steady_throttle")
SCENARIO_KEYS = ("name", "description", "algorithm", "instances", "connections", "initial",
                 "references", "record", "step_s", "start_time_s", "stop_time_s", "method",
                 "record_stride", "order", "fmu", "parameters", "parameter_file", "from", "to",
                 "trim", "airspeed_mps", "altitude_m", "flight_path_deg", "airframe", "engine",
                 "autopilot", "start_values", "variable", "kind", "time_s", "duration_s",
                 "delta", "value", "delta_deg", "value_deg", "variables")
SWEEP_KEYS = ("name", "base", "axes", "metrics", "stop_time_s", "target", "values", "labels",
              "grid", "random", "start", "stop", "num", "distribution", "samples", "seed",
              "low", "high", "mean", "std")
ODD_KEYS = ("", "x", "a.b", "a b", "unknown", "line\nbreak", "é", "0", "-", "x" * 80)


def _pools(world, safe: bool, keys):
    fmus = [str(world["fmu_dir"] / f"{m}.fmu") for m in FMU_MODELS]
    ports = world["ports"] + ([] if safe else world["parameter_ports"])
    bad = st.sampled_from(BAD_STRINGS)
    strings = st.one_of(bad, bad, st.sampled_from(fmus), st.sampled_from(ports),
                        st.text(max_size=12))
    nasty = st.sampled_from(NASTY_NUMBERS)
    numbers = st.one_of(nasty, nasty, nasty, st.integers(-10 ** 6, 10 ** 6), st.floats(),
                        st.floats(-100.0, 5000.0))
    scalars = st.one_of(numbers, strings, st.booleans())
    key_pool = st.one_of(st.sampled_from(keys), st.sampled_from(keys), st.sampled_from(ODD_KEYS),
                         st.sampled_from(ports), st.text(max_size=8))
    values = st.one_of(scalars, st.lists(scalars, max_size=3),
                       st.dictionaries(key_pool, scalars, max_size=3),
                       st.lists(st.dictionaries(key_pool, scalars, max_size=3), max_size=2))
    return {"strings": strings, "numbers": numbers, "values": values, "keys": key_pool}


def _slots(data, path=""):
    """Every (path name, container, key) in a nested dict/list, in a stable order;
    list indices are written [] in the path name, so that the 16 connections of a
    scenario count as one kind of slot."""
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for k, v in items:
        name = f"{path}[]" if isinstance(data, list) else f"{path}.{k}"
        yield name, data, k
        if isinstance(v, (dict, list)):
            yield from _slots(v, name)


def _containers(data):
    """(path name, container) of every dict and list, the root included."""
    yield "", data
    for name, parent, k in _slots(data):
        if isinstance(parent[k], (dict, list)):
            yield name, parent[k]


def _pick(draw, items):
    """An item, each path name equally likely (then one of its items)."""
    groups: dict = {}
    for item in items:
        groups.setdefault(item[0], []).append(item)
    return draw(st.sampled_from(groups[draw(st.sampled_from(sorted(groups)))]))


@st.composite
def mutated(draw, bases: dict, pools: dict):
    """(base name, mutated copy of that base dict)."""
    name = draw(st.sampled_from(sorted(bases)))
    data = copy.deepcopy(bases[name])
    for _ in range(draw(st.sampled_from((1, 1, 1, 2, 2, 3, 4)))):  # mostly one change
        op = draw(st.sampled_from(("delete", "replace", "number", "number", "string", "string",
                                   "add", "append")))
        slots = list(_slots(data))
        # "number" and "string" keep the type of the slot, so that the value gets past
        # the type checks and reaches the range checks and the code using it
        if op == "number":
            slots = [x for x in slots if isinstance(x[1][x[2]], (int, float))
                     and not isinstance(x[1][x[2]], bool)]
        elif op == "string":
            slots = [x for x in slots if isinstance(x[1][x[2]], str)]
        if op in ("delete", "replace", "number", "string") and slots:
            _, parent, key = _pick(draw, slots)
            if op == "delete":
                del parent[key]
            else:
                parent[key] = draw({"replace": pools["values"], "number": pools["numbers"],
                                    "string": pools["strings"]}[op])
        elif op == "add":
            _, target = _pick(draw, [c for c in _containers(data) if isinstance(c[1], dict)])
            target[draw(pools["keys"])] = draw(pools["values"])
        elif op == "append":
            lists = [c for c in _containers(data) if isinstance(c[1], list)]
            if lists:
                _, target = _pick(draw, lists)
                item = copy.deepcopy(draw(st.sampled_from(target))) if target and draw(
                    st.booleans()) else draw(pools["values"])
                target.append(item)
    return name, data


@st.composite
def file_bytes(draw, texts: dict):
    """Random bytes, or a shipped text truncated or with one byte changed."""
    kind = draw(st.sampled_from(("random", "truncated", "flipped")))
    if kind == "random":
        return draw(st.binary(max_size=200))
    raw = texts[draw(st.sampled_from(sorted(texts)))].encode()
    if kind == "truncated":
        return raw[:draw(st.integers(0, len(raw)))]
    i = draw(st.integers(0, len(raw) - 1))
    return raw[:i] + bytes([draw(st.integers(0, 255))]) + raw[i + 1:]


# ----------------------------------------------------------------------------- checks
def _check_user_error(exc: UserError, path: Path, data=None) -> None:
    msg = str(exc)
    assert msg, "empty error message"
    assert "\n" not in msg and "\r" not in msg, f"multi-line error: {msg!r}"
    named = [str(path)]
    if isinstance(data, dict):  # an error inside a parameter file names that file
        for inst in (data.get("instances") or {}).values() if isinstance(
                data.get("instances"), dict) else ():
            if isinstance(inst, dict) and isinstance(inst.get("parameter_file"), str):
                named.append(inst["parameter_file"])
    assert any(n in msg for n in named), f"error does not name {path.name}: {msg!r}"


def _load_and_check(path: Path, data=None):
    try:
        system = build_system(load(path))
    except UserError as exc:
        _check_user_error(exc, path, data)
        return None
    return system


def _write(path: Path, data) -> Path:
    if isinstance(data, bytes):
        path.write_bytes(data)
    else:
        path.write_text(dumps(data), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def scenario_pools(world):
    return _pools(world, safe=False, keys=SCENARIO_KEYS)


@pytest.fixture(scope="module")
def safe_pools(world):
    return _pools(world, safe=True, keys=SCENARIO_KEYS)


def test_mutated_scenarios_load_or_give_a_one_line_error_naming_the_file(world, scenario_pools):
    outcomes = {"loaded": 0, "user error": 0}

    @settings(max_examples=1500, **SETTINGS)
    @given(case=mutated(world["scenarios"], scenario_pools))
    def check(case):
        name, data = case
        path = _write(world["dir"] / "mutated.toml", data)
        outcomes["loaded" if _load_and_check(path, data) is not None else "user error"] += 1

    check()
    # the mutations reach both sides (a mutation may be harmless, e.g. a new description)
    assert outcomes["loaded"] > 0 and outcomes["user error"] > 0, outcomes


def test_random_bytes_and_damaged_scenario_text_give_a_one_line_error(world):
    @settings(max_examples=150, **SETTINGS)
    @given(raw=file_bytes(world["texts"]))
    def check(raw):
        _load_and_check(_write(world["dir"] / "damaged.toml", raw))

    check()


@pytest.mark.parametrize("text", [
    "\x00", "[instances]\n", "instances = 3\n", "[instances.a]\nfmu = 3\n",
    '[instances.a]\nfmu = "a\\u0000b"\n', f'[instances.a]\nfmu = "{"x" * 300}.fmu"\n',
    '[instances.a]\nfmu = "nope.fmu"\nparameter_file = "' + "y" * 300 + '"\n',
    '[instances.a]\nfmu = "nope.fmu"\nparameter_file = "a\\u0000b"\n',
    '[instances."a\\n"]\nfmu = "nope.fmu"\n', '"line\\nbreak" = 1\n',
    '[algorithm]\nstop_time_s = 1e308\n', '[algorithm]\nstep_s = 5e-324\n',
    '[algorithm]\nstop_time_s = 1' + "0" * 400 + '\n', '[algorithm]\norder = [{}]\n',
    '[algorithm]\norder = [[1]]\n', '[[references]]\ntime_s = 1e308\n',
    '[initial]\nstart_values = {"a.b" = 1' + "0" * 400 + '}\n',
])
def test_handwritten_malformed_scenarios_give_a_one_line_error(world, text):
    """Cases the random search found or might miss: NUL bytes and over-long names in
    paths, huge integers, a huge stop time, unhashable order entries, newlines in keys."""
    body = text if text.startswith("[instances") or "instances" in text else \
        f'[instances.airframe]\nfmu = "{world["fmu_dir"] / "Airframe.fmu"}"\n' + text
    path = world["dir"] / "handwritten.toml"
    path.write_text(body, encoding="utf-8")
    with pytest.raises(UserError) as err:
        build_system(load(path))
    _check_user_error(err.value, path)


def _run_cli(argv, capsys) -> int:
    capsys.readouterr()
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse; not expected with these arguments
        code = exc.code
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err, out + err
    assert code in (0, 1, 2), (code, err)
    if code == 2:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and "error" in lines[0], err
    return code


def test_mutated_scenarios_through_the_cli_exit_0_1_or_2_without_a_traceback(world, safe_pools,
                                                                             capsys):
    codes = {0: 0, 1: 0, 2: 0}
    out = world["root"] / "cli_out"

    @settings(max_examples=40, **SETTINGS)
    @given(case=mutated({n: world["scenarios"][n] for n in ("cruise", *MANOEUVRES)}, safe_pools))
    def check(case):
        name, data = case
        path = _write(world["dir"] / "cli.toml", data)
        try:  # keep the runs short: at most 100 steps to the stop time
            sc = load(path).with_stop_time(0.05)
            if sc.algorithm.steps > 100:
                return
        except UserError:
            pass
        codes[_run_cli(["run", str(path), "--stop-time", "0.05", "--quiet", "--no-plots",
                        "--out", str(out)], capsys)] += 1
        shutil.rmtree(out, ignore_errors=True)

    check()
    print("cli codes", codes)
    assert codes[0] > 0 and codes[2] > 0, codes


# ----------------------------------------------------------------------------- sweeps
@pytest.fixture(scope="module")
def sweep_pools(world):
    return _pools(world, safe=True, keys=SWEEP_KEYS)


def _load_sweep_and_check(path: Path):
    try:
        sweep = load_sweep(path)
    except UserError as exc:
        _check_user_error(exc, path)
        return None
    assert sweep.cases()
    return sweep


def test_mutated_sweeps_load_or_give_a_one_line_error_naming_the_file(world, sweep_pools):
    outcomes = {"loaded": 0, "user error": 0}

    @settings(max_examples=250, **SETTINGS)
    @given(case=mutated(world["sweep_dicts"], sweep_pools))
    def check(case):
        _, data = case
        path = _write(world["sweeps"] / "mutated.toml", data)
        outcomes["loaded" if _load_sweep_and_check(path) is not None else "user error"] += 1

    check()
    assert outcomes["loaded"] > 0 and outcomes["user error"] > 0, outcomes


def test_random_bytes_and_damaged_sweep_text_give_a_one_line_error(world):
    texts = {p.stem: p.read_text(encoding="utf-8") for p in (SCENARIOS / "sweeps").glob("*.toml")}

    @settings(max_examples=80, **SETTINGS)
    @given(raw=file_bytes(texts))
    def check(raw):
        _load_sweep_and_check(_write(world["sweeps"] / "damaged.toml", raw))

    check()


SWEEP_HEAD = 'base = "../cruise.toml"\n'


@pytest.mark.parametrize("text", [
    SWEEP_HEAD + '[[axes]]\ntarget = "trim.airspeed_mps"\ngrid = {start = 50.0, stop = 60.0, num = 1000000000}\n',
    SWEEP_HEAD + '[[axes]]\ntarget = "trim.airspeed_mps"\ngrid = {start = 50.0, stop = 60.0, num = 10000000000000000000000}\n',
    SWEEP_HEAD + '[[axes]]\ntarget = "airframe.mass_kg"\nrandom = {samples = 1000000000, low = 1.0, high = 2.0}\n',
    SWEEP_HEAD + ''.join(f'[[axes]]\nname = "a{i}"\ntarget = "trim.airspeed_mps"\n'
                         f'grid = {{start = 50.0, stop = 60.0, num = 1000}}\n' for i in range(3)),
    SWEEP_HEAD + '[[axes]]\ntarget = "airframe.mass_kg"\nrandom = {distribution = "normal", mean = 1.0, std = -1.0, samples = 2}\n',
    SWEEP_HEAD + '[[axes]]\ntarget = "airframe.mass_kg"\nrandom = {low = -1e308, high = 1e308, samples = 2}\n',
    SWEEP_HEAD + '[[axes]]\ntarget = "airframe.mass_kg"\nrandom = {low = 1.0, high = 2.0, samples = 2, seed = -1}\n',
    SWEEP_HEAD + '[[axes]]\ntarget = "airframe.mass_kg"\nvalues = [1' + "0" * 400 + ']\n',
    SWEEP_HEAD + '[[axes]]\ntarget = "trim.airspeed_mps"\ngrid = {start = 1' + "0" * 400 + ', stop = 2.0, num = 2}\n',
    SWEEP_HEAD + 'stop_time_s = inf\n[[axes]]\ntarget = "trim.airspeed_mps"\nvalues = [50.0]\n',
    SWEEP_HEAD + 'stop_time_s = 1e308\n[[axes]]\ntarget = "trim.airspeed_mps"\nvalues = [50.0]\n',
    SWEEP_HEAD + 'stop_time_s = 0.005\n[[axes]]\ntarget = "trim.airspeed_mps"\nvalues = [50.0]\n',
    SWEEP_HEAD + 'name = "../../x"\n[[axes]]\ntarget = "trim.airspeed_mps"\nvalues = [50.0]\n',
    SWEEP_HEAD + 'name = ["x"]\n[[axes]]\ntarget = "trim.airspeed_mps"\nvalues = [50.0]\n',
    'base = "a\\u0000b"\n[[axes]]\ntarget = "trim.airspeed_mps"\nvalues = [50.0]\n',
    'base = "' + "x" * 300 + '"\n[[axes]]\ntarget = "trim.airspeed_mps"\nvalues = [50.0]\n',
    SWEEP_HEAD + '[[axes]]\ntarget = "fmu:engine"\nvalues = ["a\\u0000b"]\n',
    SWEEP_HEAD + '[[axes]]\ntarget = "fmu:engine"\nvalues = ["' + "x" * 300 + '"]\n',
    SWEEP_HEAD + '[[axes]]\ntarget = "trim.airspeed_mps"\nvalues = [50.0]\n"line\\nbreak" = 1\n',
])
def test_handwritten_malformed_sweeps_give_a_one_line_error(world, text):
    """Sizes that would exhaust memory, invalid distributions, huge integers, stop
    times that are not a whole number of steps, names that are not folder names,
    NUL bytes and over-long names in paths."""
    path = world["sweeps"] / "handwritten.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(UserError) as err:
        load_sweep(path)
    _check_user_error(err.value, path)


def test_malformed_sweeps_through_the_cli_exit_2_with_one_line(world, sweep_pools, capsys):
    """Only files that do not load: a valid sweep would start a Dask cluster."""
    @settings(max_examples=25, **SETTINGS)
    @given(case=mutated(world["sweep_dicts"], sweep_pools))
    def check(case):
        path = _write(world["sweeps"] / "cli.toml", case[1])
        try:
            load_sweep(path)
            return
        except UserError:
            pass
        assert _run_cli(["sweep", str(path), "--quiet", "--out", str(world["root"] / "sw")],
                        capsys) == 2

    check()


DEEP = 500   # arrays or inline tables nested this deep: beyond tomllib's recursion


def _text(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("nesting", ["array", "table"])
@pytest.mark.parametrize("kind", ["scenario", "sweep", "parameter file", "design file"])
def test_toml_nested_500_deep_is_one_line_exit_2_in_every_kind_of_file(world, capsys, tmp_path,
                                                                      kind, nesting):
    value = "[" * DEEP + "]" * DEEP if nesting == "array" else "{a = " * DEEP + "1" + "}" * DEEP
    deep = f"x = {value}\n"
    scenario = world["dir"] / "cruise.toml"
    if kind == "scenario":
        path = _text(tmp_path / "deep.toml", deep + scenario.read_text())
        argv = ["run", path, "--quiet", "--out", tmp_path / "out"]
    elif kind == "sweep":
        path = _text(world["sweeps"] / "deep.toml", deep + 'base = "../cruise.toml"\n')
        argv = ["sweep", path, "--quiet", "--out", tmp_path / "out"]
    elif kind == "parameter file":
        path = _text(tmp_path / "deep_parameters.toml", "[parameters]\n" + deep)
        uses = scenario.read_text().replace('fmu = "', f'parameter_file = "{path}"\nfmu = "', 1)
        argv = ["run", _text(tmp_path / "uses.toml", uses), "--quiet", "--out", tmp_path / "out"]
    else:  # paper reads the designs it flies before any run
        designs = tmp_path / "designs"
        designs.mkdir()
        for engine in ("complex", "simple"):
            path = _text(designs / f"autopilot_{engine}.toml", deep)
        path = designs / "autopilot_complex.toml"
        argv = ["paper", "--designs", designs, "--fmus", world["fmu_dir"], "--quiet",
                "--out", tmp_path / "out"]
    capsys.readouterr()
    status = main([str(a) for a in argv])
    err = capsys.readouterr().err
    lines = [line for line in err.strip().splitlines() if "error" in line]  # paper's progress apart
    assert status == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert str(path) in lines[0] and "nested too deeply" in lines[0], lines[0]
