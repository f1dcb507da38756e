"""The sweep file (docs/sweeps.md): a base scenario, axes and metrics; the cases it
makes; and one case applied to the base scenario.

Grid axes form a Cartesian product; random axes (seeded) are drawn jointly, one sample per
run, and crossed with the grid. ``load_sweep`` checks the file and builds the base scenario
with each axis's first value, so a bad target is a one-line error before any run.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ...cosim.records import Port, check_times, show_key
from ...cosim.scenario_file import load, read_toml
from ...cosim.system import build_system
from ...errors import UserError
from ...flight import INITIALIZERS
from ...fmu_build.folder import located

METRICS = (
    "trim_throttle",
    "trim_alpha_deg",
    "trim_elevator_deg",
    "steady_throttle",
    "final_speed_error_mps",
    "final_gamma_error_deg",
    "time_at_full_throttle_s",
    "speed_rise_time_s",
    "speed_settling_time_s",
    "speed_overshoot_percent",
    "gamma_settling_time_s",
    "altitude_change_m",
    "peak_throttle_command",
)
TRIM_TARGETS = ("trim.airspeed_mps", "trim.altitude_m", "trim.flight_path_deg")
MAX_RUNS = 100_000  # more is a typo, and would not fit in memory as a list of cases


@dataclass(frozen=True)
class Axis:
    """One sweep dimension: ``target`` is trim.*, ``fmu:<instance>``,
    ``<instance>.<parameter>`` or ``reference.<instance>.<variable>.delta|value``."""

    name: str
    target: str
    values: tuple
    labels: tuple
    random: bool = False
    key: str = "axes"  # where it is in the sweep file: axes[<index>]


@dataclass(frozen=True)
class Sweep:
    path: Path
    name: str
    base: Path
    axes: tuple
    metrics: tuple
    stop_time_s: float | None = None
    fmu_dir: Path | None = None  # --fmu-dir: every FMU by its file name from there

    def cases(self) -> list[dict]:
        """Every run as {axis name: (value, label)}, in a stable order."""
        grid = [a for a in self.axes if not a.random]
        rand = [a for a in self.axes if a.random]
        samples = len(rand[0].values) if rand else 1
        out = []
        for combo in itertools.product(*[range(len(a.values)) for a in grid]):
            for k in range(samples):
                case = {
                    a.name: (a.values[i], a.labels[i]) for a, i in zip(grid, combo, strict=True)
                }
                case.update({a.name: (a.values[k], a.labels[k]) for a in rand})
                out.append(case)
        return out


def case_id(case: dict) -> str:
    text = json.dumps({k: v[1] for k, v in sorted(case.items())}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _fail(path, key, expected, got=None) -> UserError:
    return UserError(
        f"{path}: {key}: expected {expected}" + (f", got {got!r}" if got is not None else "")
    )


def _finite(v) -> bool:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond the float range
        return False


def _number_list(path, key, values) -> tuple:
    if not isinstance(values, list) or not values or not all(_finite(v) for v in values):
        raise _fail(path, key, "a non-empty list of finite numbers", values)
    return tuple(float(v) for v in values)


def _count(path, key, n) -> int:
    if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= MAX_RUNS:
        raise _fail(path, key, f"a whole number from 1 to {MAX_RUNS}", n)
    return n


def _resolved(path, key, text: str) -> Path:
    try:
        return (path.parent / text).resolve()
    except (ValueError, OSError) as exc:  # a NUL byte
        raise _fail(path, key, f"a usable path ({exc})", text) from None


def _axis(path: Path, i: int, item) -> Axis:
    key = f"axes[{i}]"
    if not isinstance(item, dict):
        raise _fail(path, key, "a table")
    allowed = {"name", "target", "values", "labels", "grid", "random"}
    for k in item:
        if k not in allowed:
            raise _fail(
                path, f"{key}.{show_key(k)}", f"one of {', '.join(sorted(allowed))} (unknown key)"
            )
    target = item.get("target")
    if not isinstance(target, str) or not target:
        raise _fail(
            path,
            f"{key}.target",
            "a string such as trim.airspeed_mps, fmu:engine, "
            "airframe.mass_kg or reference.autopilot.airspeed_ref_mps.delta",
            target,
        )
    _check_target_form(path, f"{key}.target", target)
    name = item.get("name", target)
    if not isinstance(name, str):
        raise _fail(path, f"{key}.name", "a string", name)
    given = [k for k in ("values", "grid", "random") if k in item]
    if len(given) != 1:
        raise _fail(path, key, "exactly one of values, grid or random")
    is_random = False
    if target.startswith("fmu:"):
        vals = item.get("values")
        if (
            given != ["values"]
            or not isinstance(vals, list)
            or not vals
            or not all(isinstance(v, str) for v in vals)
        ):
            raise _fail(path, f"{key}.values", "a list of FMU file paths", vals)
        files = tuple(str(_resolved(path, f"{key}.values", v)) for v in vals)
        labels = item.get("labels", [Path(v).stem for v in vals])
        if not isinstance(labels, list) or len(labels) != len(files):
            raise _fail(path, f"{key}.labels", f"a list of {len(files)} names", labels)
        return Axis(name, target, files, tuple(str(x) for x in labels), key=key)
    if "values" in item:
        values = _number_list(path, f"{key}.values", item["values"])
    elif "grid" in item:
        g = item["grid"]
        if not isinstance(g, dict) or not {"start", "stop", "num"} <= set(g):
            raise _fail(path, f"{key}.grid", "a table {start, stop, num}", g)
        num = _count(path, f"{key}.grid.num", g["num"])
        start, stop = _number_list(path, f"{key}.grid", [g["start"], g["stop"]])
        values = tuple(float(v) for v in np.linspace(start, stop, num))
    else:
        r = item["random"]
        if not isinstance(r, dict):
            raise _fail(path, f"{key}.random", "a table {distribution, samples, seed, ...}", r)
        n, seed = _count(path, f"{key}.random.samples", r.get("samples")), r.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise _fail(path, f"{key}.random.seed", "a whole number >= 0", seed)
        rng = np.random.default_rng(seed)
        dist = r.get("distribution", "uniform")
        if dist == "uniform":
            lo, hi = _number_list(path, f"{key}.random", [r.get("low"), r.get("high")])
            if not math.isfinite(hi - lo):
                raise _fail(path, f"{key}.random", "low and high less than 1e308 apart", [lo, hi])
            values = tuple(float(v) for v in rng.uniform(lo, hi, n))
        elif dist == "normal":
            mean, std = _number_list(path, f"{key}.random", [r.get("mean"), r.get("std")])
            if std < 0:
                raise _fail(path, f"{key}.random.std", "a number >= 0", std)
            values = tuple(float(v) for v in rng.normal(mean, std, n))
        else:
            raise _fail(path, f"{key}.random.distribution", "uniform or normal", dist)
        is_random = True
    return Axis(name, target, values, tuple(repr(v) for v in values), is_random, key)


TARGET_FORMS = (
    "trim.airspeed_mps, trim.altitude_m, trim.flight_path_deg, fmu:<instance>, "
    "<instance>.<parameter> or reference.<instance>.<variable>.delta|value"
)


def _check_target_form(path, key: str, target: str) -> None:
    """The shape of an axis target (whether the instance and variable exist is checked on
    the base scenario, in load_sweep)."""
    parts = target.split(".")
    if target.startswith("fmu:"):
        ok = len(target) > 4
    elif parts[0] == "trim":
        if target not in TRIM_TARGETS:
            raise _fail(path, key, f"one of {', '.join(TRIM_TARGETS)} for a trim target", target)
        ok = True
    elif parts[0] == "reference":
        ok = len(parts) == 4 and parts[3] in ("delta", "value") and all(parts)
    else:
        ok = len(parts) == 2 and all(parts)
    if not ok:
        raise _fail(path, key, TARGET_FORMS, target)


def load_sweep(path: Path | str, fmu_dir: Path | str | None = None) -> Sweep:
    """The sweep file, checked; ``fmu_dir``: every run's FMUs (by file name) from that
    folder (``cruisefmu.fmu_build.folder.located``)."""
    path = Path(path)
    data = read_toml(path, "sweep file")
    allowed = {"name", "base", "axes", "metrics", "stop_time_s"}
    for k in data:
        if k not in allowed:
            raise _fail(path, show_key(k), f"one of {', '.join(sorted(allowed))} (unknown key)")
    base = data.get("base")
    if not isinstance(base, str):
        raise _fail(path, "base", "the path of a scenario file", base)
    axes = data.get("axes", [])
    if not isinstance(axes, list) or not axes:
        raise _fail(path, "axes", "a non-empty array of tables [[axes]]", axes)
    parsed = tuple(_axis(path, i, a) for i, a in enumerate(axes))
    names = [a.name for a in parsed]
    if len(set(names)) != len(names):
        raise _fail(path, "axes", "distinct axis names", names)
    rand = [a for a in parsed if a.random]
    if len({len(a.values) for a in rand}) > 1:
        raise _fail(path, "axes", "the same number of samples in every random axis")
    runs = math.prod(len(a.values) for a in parsed if not a.random) * (
        len(rand[0].values) if rand else 1
    )
    if runs > MAX_RUNS:
        raise _fail(path, "axes", f"at most {MAX_RUNS} runs", runs)
    metrics = data.get("metrics", list(METRICS))
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise _fail(path, "metrics", f"a list of metric names ({', '.join(METRICS)})", metrics)
    unknown = [m for m in metrics if m not in METRICS]
    if unknown:
        raise UserError(
            f"{path}: metrics: {', '.join(repr(m) for m in unknown)} "
            f"{'is not a metric' if len(unknown) == 1 else 'are not metrics'} "
            f"(expected names among {', '.join(METRICS)})"
        )
    stop = data.get("stop_time_s")
    if stop is not None and (not _finite(stop) or stop <= 0):
        raise _fail(path, "stop_time_s", "a finite number > 0", stop)
    name = data.get("name", path.stem)  # the default output folder is out/sweeps/<name>
    if (
        not isinstance(name, str)
        or not name.strip()
        or not name.isprintable()
        or any(c in name for c in "/\\")
        or name in (".", "..")
    ):
        raise _fail(path, "name", "a name usable as a folder name (no '/')", name)
    sweep = Sweep(
        path,
        name,
        _resolved(path, "base", base),
        parsed,
        tuple(metrics),
        None if stop is None else float(stop),
        None if fmu_dir is None else Path(fmu_dir).resolve(),
    )
    check_targets(sweep, base)
    return sweep


def check_targets(sweep: Sweep, base_text: str) -> None:
    """Build the base scenario, then with each axis's first value alone, then with the
    first case: an error names the sweep file and the base, or the axis and its key."""
    path = sweep.path
    try:
        scenario = located(load(sweep.base, INITIALIZERS), sweep.fmu_dir)
        build_system(scenario)
    except UserError as exc:
        raise UserError(f"{path}: base {base_text!r}: {exc}") from None
    first = sweep.cases()[0]
    for axis in sweep.axes:
        try:
            build_system(apply_case(scenario, replace(sweep, axes=(axis,)), first))
        except UserError as exc:
            text = _strip_path(str(exc), path)
            text = (
                text[len(f"axis {axis.name!r}: ") :]
                if text.startswith(f"axis {axis.name!r}: ")
                else text
            )
            raise UserError(
                f"{path}: {axis.key}.target = {axis.target!r} (axis {axis.name!r}): {text}"
            ) from None
    try:
        build_system(apply_case(scenario, sweep, first))
    except UserError as exc:
        raise UserError(
            f"{path}: the first run ({', '.join(f'{k} = {v[1]}' for k, v in first.items())}): "
            f"{_strip_path(str(exc), path)}"
        ) from None


def _strip_path(message: str, path: Path) -> str:
    prefix = f"{path}: "
    return message[len(prefix) :] if message.startswith(prefix) else message


def apply_case(sc, sweep: Sweep, case: dict):
    """The base scenario with this case's axis values applied."""
    if sweep.stop_time_s is not None:
        alg = sc.algorithm
        check_times(alg.step_s, alg.start_time_s, sweep.stop_time_s, f"{sweep.path}: stop_time_s")
        sc = replace(sc, algorithm=replace(alg, stop_time_s=sweep.stop_time_s))
    where = f"{sweep.path}: axis"
    for axis in sweep.axes:
        value = case[axis.name][0]
        t = axis.target
        inst = (
            t[4:]
            if t.startswith("fmu:")
            else t.split(".")[1]
            if t.startswith("reference.")
            else None
            if t in TRIM_TARGETS
            else t.split(".")[0]
        )
        if inst is not None and inst not in sc.instances:
            raise UserError(
                f"{where} {axis.name!r}: the base scenario {sc.path} has no instance "
                f"{inst!r} (instances: {', '.join(sc.instances)})"
            )
        if t.startswith("fmu:"):
            sc = sc.with_fmu(t[4:], Path(value))
        elif t in TRIM_TARGETS:
            if getattr(sc.initializer, "key", None) != "trim":
                raise UserError(
                    f"{where} {axis.name!r}: {t} needs a scenario with [initial] trim = true"
                )
            field_name = t.split(".")[1]
            v = math.radians(value) if field_name == "flight_path_deg" else value
            sc = sc.with_initializer(
                sc.initializer.replace(
                    **{"flight_path_rad" if field_name == "flight_path_deg" else field_name: v}
                )
            )
        elif t.startswith("reference."):
            parts = t.split(".")
            if len(parts) != 4 or parts[3] not in ("delta", "value"):
                raise UserError(
                    f"{where} {axis.name!r}: expected reference.<instance>.<variable>."
                    f"delta|value, got {t!r}"
                )
            port = Port(parts[1], parts[2])
            refs = [r for r in sc.references if r.port == port]
            if not refs:
                raise UserError(
                    f"{where} {axis.name!r}: the base scenario has no reference on {port}"
                )
            new = [
                replace(r, delta=value, value=None)
                if parts[3] == "delta"
                else replace(r, value=value, delta=None)
                if r is refs[-1]
                else r
                for r in sc.references
            ]
            sc = replace(sc, references=tuple(new))
        elif t.count(".") == 1:
            inst, param = t.split(".")
            sc = sc.with_parameter(Port(inst, param), value)
        else:
            raise UserError(f"{where} {axis.name!r}: unknown target {t!r}")
    return located(sc, sweep.fmu_dir)
