"""``cruisefmu sweep``: many runs of one scenario on Dask (see docs/sweeps.md).

A sweep file names a base scenario, axes and metrics. Grid axes form a
Cartesian product; random axes (seeded) are drawn jointly, one sample per
run, and crossed with the grid. Runs execute on a dask.distributed
LocalCluster of worker processes (pythonfmu FMUs hold the GIL) or on an
existing cluster given by address. Each finished run appends one row to
DIR/summary.csv at once, so a crash or Ctrl-C loses nothing finished, and a
re-run into the same DIR skips the runs already there (``retry_failed``: except
the failed ones). A run's status is ``completed``, ``failed`` or ``terminated``
(an FMU ended the simulation, e.g. the airframe's ground contact).
"""
from __future__ import annotations

import csv
import hashlib
import itertools
import json
import logging
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..output_paths import writable_folder
from ..cosim.records import Port, check_times, show_key
from ..cosim.scenario_file import load, read_toml
from ..flight import INITIALIZERS

METRICS = ("trim_throttle", "trim_alpha_deg", "trim_elevator_deg", "steady_throttle",
           "final_speed_error_mps", "final_gamma_error_deg", "time_at_full_throttle_s",
           "speed_rise_time_s", "speed_settling_time_s", "speed_overshoot_percent",
           "gamma_settling_time_s", "altitude_change_m", "peak_throttle_command")
TRIM_TARGETS = ("trim.airspeed_mps", "trim.altitude_m", "trim.flight_path_deg")
MAX_RUNS = 100_000   # more is a typo, and would not fit in memory as a list of cases
FINISHED = ("completed", "failed", "terminated")   # statuses a resume does not run again
DEFAULT_CONNECT_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class Axis:
    """One sweep dimension: ``target`` is trim.*, ``fmu:<instance>``,
    ``<instance>.<parameter>`` or ``reference.<instance>.<variable>.delta|value``."""
    name: str
    target: str
    values: tuple
    labels: tuple
    random: bool = False
    key: str = "axes"     # where it is in the sweep file: axes[<index>]


@dataclass(frozen=True)
class Sweep:
    path: Path
    name: str
    base: Path
    axes: tuple
    metrics: tuple
    stop_time_s: float | None = None

    def cases(self) -> list[dict]:
        """Every run as {axis name: (value, label)}, in a stable order."""
        grid = [a for a in self.axes if not a.random]
        rand = [a for a in self.axes if a.random]
        samples = len(rand[0].values) if rand else 1
        out = []
        for combo in itertools.product(*[range(len(a.values)) for a in grid]):
            for k in range(samples):
                case = {a.name: (a.values[i], a.labels[i]) for a, i in zip(grid, combo)}
                case.update({a.name: (a.values[k], a.labels[k]) for a in rand})
                out.append(case)
        return out


def case_id(case: dict) -> str:
    text = json.dumps({k: v[1] for k, v in sorted(case.items())}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _fail(path, key, expected, got=None) -> UserError:
    return UserError(f"{path}: {key}: expected {expected}" + (f", got {got!r}" if got is not None else ""))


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
            raise _fail(path, f"{key}.{show_key(k)}", f"one of {', '.join(sorted(allowed))} (unknown key)")
    target = item.get("target")
    if not isinstance(target, str) or not target:
        raise _fail(path, f"{key}.target", "a string such as trim.airspeed_mps, fmu:engine, "
                    "airframe.mass_kg or reference.autopilot.airspeed_ref_mps.delta", target)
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
        if given != ["values"] or not isinstance(vals, list) or not vals or \
                not all(isinstance(v, str) for v in vals):
            raise _fail(path, f"{key}.values", "a list of FMU file paths", vals)
        values = tuple(str(_resolved(path, f"{key}.values", v)) for v in vals)
        labels = item.get("labels", [Path(v).stem for v in vals])
        if not isinstance(labels, list) or len(labels) != len(values):
            raise _fail(path, f"{key}.labels", f"a list of {len(values)} names", labels)
        return Axis(name, target, values, tuple(str(x) for x in labels), key=key)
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


TARGET_FORMS = ("trim.airspeed_mps, trim.altitude_m, trim.flight_path_deg, fmu:<instance>, "
                "<instance>.<parameter> or reference.<instance>.<variable>.delta|value")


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


def load_sweep(path: Path | str) -> Sweep:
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
    runs = math.prod(len(a.values) for a in parsed if not a.random) * (len(rand[0].values) if rand else 1)
    if runs > MAX_RUNS:
        raise _fail(path, "axes", f"at most {MAX_RUNS} runs", runs)
    metrics = data.get("metrics", list(METRICS))
    if not isinstance(metrics, list) or any(m not in METRICS for m in metrics):
        raise _fail(path, "metrics", f"a list of metric names ({', '.join(METRICS)})", metrics)
    stop = data.get("stop_time_s")
    if stop is not None and (not _finite(stop) or stop <= 0):
        raise _fail(path, "stop_time_s", "a finite number > 0", stop)
    name = data.get("name", path.stem)   # the default output folder is out/sweeps/<name>
    if (not isinstance(name, str) or not name.strip() or not name.isprintable()
            or any(c in name for c in "/\\") or name in (".", "..")):
        raise _fail(path, "name", "a name usable as a folder name (no '/')", name)
    sweep = Sweep(path, name, _resolved(path, "base", base), parsed,
                  tuple(metrics), None if stop is None else float(stop))
    check_targets(sweep, base)
    return sweep


def check_targets(sweep: Sweep, base_text: str) -> None:
    """Build the base scenario, then with each axis's first value alone, then with the
    first case: an error names the sweep file and the base, or the axis and its key."""
    from ..cosim.system import build_system
    path = sweep.path
    try:
        scenario = load(sweep.base, INITIALIZERS)
        build_system(scenario)
    except UserError as exc:
        raise UserError(f"{path}: base {base_text!r}: {exc}") from None
    first = sweep.cases()[0]
    for axis in sweep.axes:
        try:
            build_system(apply_case(scenario, replace(sweep, axes=(axis,)), first))
        except UserError as exc:
            text = _strip_path(str(exc), path)
            text = text[len(f"axis {axis.name!r}: "):] if text.startswith(f"axis {axis.name!r}: ") else text
            raise UserError(f"{path}: {axis.key}.target = {axis.target!r} (axis {axis.name!r}): "
                            f"{text}") from None
    try:
        build_system(apply_case(scenario, sweep, first))
    except UserError as exc:
        raise UserError(f"{path}: the first run ({', '.join(f'{k} = {v[1]}' for k, v in first.items())}): "
                        f"{_strip_path(str(exc), path)}") from None


def _strip_path(message: str, path: Path) -> str:
    prefix = f"{path}: "
    return message[len(prefix):] if message.startswith(prefix) else message


# ------------------------------------------------------------------------------- one run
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
        inst = t[4:] if t.startswith("fmu:") else t.split(".")[1] if t.startswith("reference.") \
            else None if t in TRIM_TARGETS else t.split(".")[0]
        if inst is not None and inst not in sc.instances:
            raise UserError(f"{where} {axis.name!r}: the base scenario {sc.path} has no instance "
                            f"{inst!r} (instances: {', '.join(sc.instances)})")
        if t.startswith("fmu:"):
            sc = sc.with_fmu(t[4:], Path(value))
        elif t in TRIM_TARGETS:
            if getattr(sc.initializer, "key", None) != "trim":
                raise UserError(f"{where} {axis.name!r}: {t} needs a scenario with [initial] trim = true")
            field_name = t.split(".")[1]
            v = math.radians(value) if field_name == "flight_path_deg" else value
            sc = sc.with_initializer(sc.initializer.replace(**{"flight_path_rad" if field_name ==
                                                      "flight_path_deg" else field_name: v}))
        elif t.startswith("reference."):
            parts = t.split(".")
            if len(parts) != 4 or parts[3] not in ("delta", "value"):
                raise UserError(f"{where} {axis.name!r}: expected reference.<instance>.<variable>."
                                f"delta|value, got {t!r}")
            port = Port(parts[1], parts[2])
            refs = [r for r in sc.references if r.port == port]
            if not refs:
                raise UserError(f"{where} {axis.name!r}: the base scenario has no reference on {port}")
            new = [replace(r, delta=value, value=None) if parts[3] == "delta" else
                   replace(r, value=value, delta=None) if r is refs[-1] else r for r in sc.references]
            sc = replace(sc, references=tuple(new))
        elif t.count(".") == 1:
            inst, param = t.split(".")
            sc = sc.with_parameter(Port(inst, param), value)
        else:
            raise UserError(f"{where} {axis.name!r}: unknown target {t!r}")
    return sc


TRIM_METRICS = METRICS[:3]
RESPONSE_METRICS = METRICS[3:]
RESPONSES = {"speed": "airspeed", "gamma": "flight-path angle"}


def _response_row(m: dict) -> dict:
    return {"steady_throttle": m["steady_throttle"],
            "final_speed_error_mps": m["final_speed_error_mps"],
            "final_gamma_error_deg": m["final_gamma_error_deg"],
            "time_at_full_throttle_s": m["time_at_full_throttle_s"],
            "speed_rise_time_s": m["speed"]["rise_time_s"],
            "speed_settling_time_s": m["speed"]["settling_time_s"],
            "speed_overshoot_percent": m["speed"]["overshoot_percent"],
            "gamma_settling_time_s": m["gamma"]["settling_time_s"],
            "altitude_change_m": m["altitude_change_m"],
            "peak_throttle_command": m["peak_throttle_command"]}


def _why_not_computed(m: dict, end_s: float) -> dict:
    """metric -> why it is None, for the step-response metrics of a completed run."""
    why = {}
    for key, what in RESPONSES.items():
        r = m[key]
        names = [f"{key}_rise_time_s", f"{key}_settling_time_s", f"{key}_overshoot_percent"]
        if r["rise_time_s"] is None and r["settling_time_s"] is None and r["overshoot_percent"] is None:
            why.update(dict.fromkeys(names, f"no {what} step in this run"))
            continue
        if r["rise_time_s"] is None:
            why[names[0]] = f"the {what} never reached 90 percent of its step by t={end_s:g} s"
        if r["settling_time_s"] is None:
            why[names[1]] = (f"the {what} had not settled within 2 percent of its step by the end "
                             f"of the run (t={end_s:g} s)")
    return why


def _explain(empty: list, why: dict) -> str:
    """'a, b: reason; c: other reason' for the empty metric cells of a completed run."""
    by_reason: dict = {}
    for metric in empty:
        by_reason.setdefault(why.get(metric, "not computed for this run"), []).append(metric)
    return "; ".join(f"{', '.join(ms)}: {reason}" for reason, ms in by_reason.items())


def _steps(sc) -> tuple[float, float]:
    """Commanded (speed step m/s, gamma step deg) of a scenario's references."""
    speed = gamma = 0.0
    for r in sc.references:
        if r.port.variable == "airspeed_ref_mps":
            speed = r.delta if r.delta is not None else r.value - (sc.initializer.airspeed_mps if sc.initializer else 0)
        if r.port.variable == "flight_path_ref_rad":
            g = r.delta if r.delta is not None else r.value - (sc.initializer.flight_path_rad if sc.initializer else 0)
            gamma = math.degrees(g)
    return speed, gamma


_POOL = None  # this process's InstancePool: a worker loads each FMU once


def _pool():
    global _POOL
    if _POOL is None:
        from ..cosim.instance import InstancePool
        _POOL = InstancePool()
    return _POOL


def run_case(sweep: Sweep, case: dict, reuse: bool = True) -> dict:
    """Run one case in this process; never raises for a failed run. With ``reuse``
    the FMU instances are reset and kept for the next run in this process."""
    from .experiments import response_metrics
    from ..cosim.master import Master, record_ports
    from ..cosim.observers import CallbackObserver
    from ..cosim.system import build_system
    started = time.perf_counter()
    row = {"run_id": case_id(case), **{k: v[1] for k, v in case.items()}}
    try:
        sc = apply_case(load(sweep.base, INITIALIZERS), sweep, case)
        # record only what the metrics read (when the scenario has those instances)
        from .experiments import GAMMA, H, THROTTLE, THROTTLE_CMD, V
        wanted = tuple(Port(*n.split(".")) for n in (V, GAMMA, H, THROTTLE, THROTTLE_CMD)
                       if n.split(".")[0] in sc.instances)
        if not sc.record and wanted:
            sc = replace(sc, record=wanted)
        system = build_system(sc)
        ports = record_ports(system)
        names = [str(p) for p in ports]
        rows = []
        master = Master(system, _pool() if reuse else None)
        state = master.run([CallbackObserver(lambda t, values: rows.append([t, *values]))])
        metrics, why = {}, {}
        if state.initialization:
            metrics.update(trim_throttle=state.initialization["throttle_norm"],
                           trim_alpha_deg=state.initialization["alpha_deg"],
                           trim_elevator_deg=state.initialization["elevator_deg"])
        elif getattr(sc.initializer, "key", None) != "trim":
            why.update(dict.fromkeys(TRIM_METRICS, "the base scenario has no trim"))
        if state.status == "completed" and len(rows) > 1:
            data = np.array(rows)
            r = {"time_s": data[:, 0], **{n: data[:, i + 1] for i, n in enumerate(names)}}
            try:
                m = response_metrics(r, *_steps(sc), t_step=min((x.time_s for x in sc.references),
                                                                default=sc.algorithm.start_time_s))
                metrics.update(_response_row(m))
                why.update(_why_not_computed(m, float(r["time_s"][-1])))
            except KeyError as exc:
                why.update(dict.fromkeys(RESPONSE_METRICS, f"the run does not record {exc}"))
            except (ValueError, IndexError) as exc:  # e.g. the run ends before its reference step
                why.update(dict.fromkeys(RESPONSE_METRICS, "not computed: "
                                         + " ".join(str(exc).split())))
        elif state.status == "completed":
            why.update(dict.fromkeys(RESPONSE_METRICS, "the run recorded fewer than two samples"))
        row.update({m: metrics.get(m) for m in sweep.metrics})
        if state.status == "completed":
            message = _explain([m for m in sweep.metrics if row[m] is None], why)
        else:  # the run's own message says why its metrics are missing
            message = state.message or f"the run ended with status {state.status}"
        row.update(status=state.status, message=message)
    except UserError as exc:
        row.update({m: None for m in sweep.metrics})
        row.update(status="failed", message=str(exc))
    except Exception as exc:  # a worker must report, not die
        row.update({m: None for m in sweep.metrics})
        row.update(status="failed", message=f"{type(exc).__name__}: {' '.join(str(exc).split())}")
    row["wall_time_s"] = time.perf_counter() - started
    return row


# ------------------------------------------------------------------------------- the sweep
def columns(sweep: Sweep) -> list[str]:
    return ["run_id", *[a.name for a in sweep.axes], *sweep.metrics, "status", "message", "wall_time_s"]


def latest_rows(summary: Path) -> dict:
    """run id -> the last row of it in summary.csv (a retried run appends a new row; the
    summary is compacted to one row per run when the sweep ends)."""
    if not summary.is_file():
        return {}
    try:
        with open(summary, newline="", encoding="utf-8") as f:
            return {row["run_id"]: row for row in csv.DictReader(f) if row.get("run_id")}
    except (OSError, UnicodeDecodeError, csv.Error, KeyError) as exc:
        raise UserError(f"{summary}: cannot read the summary of the earlier runs ({exc}); "
                        "move it away or choose another --out") from None


def finished_runs(summary: Path, retry_failed: bool = False) -> set:
    """Ids of the runs a resume skips: completed, failed and terminated ones (the failed
    ones too unless ``retry_failed``)."""
    skip = [st for st in FINISHED if not (retry_failed and st == "failed")]
    return {rid for rid, row in latest_rows(summary).items() if row.get("status") in skip}


def status_counts(rows) -> dict:
    counts = dict.fromkeys(FINISHED, 0)
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return counts


def _compact(summary: Path, cols: list, cases: list) -> list[dict]:
    """Rewrite summary.csv with one row per run (its last), in the sweep's order, rows of
    runs no longer in the sweep after them; atomic (a crash keeps the old file)."""
    rows = latest_rows(summary)
    order = [case_id(c) for c in cases]
    kept = [rows[i] for i in order if i in rows] + [r for i, r in rows.items() if i not in set(order)]
    tmp = summary.with_suffix(".csv.part")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(kept)
    tmp.replace(summary)
    return [r for r in kept if r["run_id"] in set(order)]


def prepare_output(out_dir: Path, option: str = "--out") -> Path:
    """Create the output folder and check that summary.csv can be written there: a one-line
    UserError naming the path and the cause otherwise (before any run starts)."""
    summary = writable_folder(out_dir, option) / "summary.csv"
    if summary.is_dir():
        raise UserError(f"{option} {out_dir}: {summary} is a folder, expected the summary file")
    try:
        with open(summary, "a", encoding="utf-8"):
            pass
    except OSError as exc:
        raise UserError(f"{option} {out_dir}: cannot write {summary}: {exc.strerror or exc}") from None
    return summary


def _worker_run(sweep: Sweep, case: dict) -> dict:
    return run_case(sweep, case)


def warm_up(sweep: Sweep) -> float:
    """Load what the runs need into this process before the first run: the modules, and one
    instance of every FMU file the sweep uses, kept (reset) in the process's instance pool.
    Run on every worker when the cluster is up; returns the seconds it took. A problem is
    left for the runs to report."""
    started = time.perf_counter()
    from . import experiments  # noqa: F401  (the metrics)
    from ..cosim.system import build_system
    fmu_axes = [a for a in sweep.axes if a.target.startswith("fmu:")]
    seen = set()
    for case in sweep.cases():
        key = tuple(case[a.name][0] for a in fmu_axes)
        if key in seen:
            continue
        seen.add(key)
        try:
            system = build_system(apply_case(load(sweep.base, INITIALIZERS), sweep, case))
            pool = _pool()
            for name in system.order:
                pool.release(pool.acquire(name, system))
        except Exception:  # noqa: BLE001 - the run will say what is wrong
            pass
    return time.perf_counter() - started


def _connect(scheduler: str, timeout_s: float):
    """A Client of the cluster at ``scheduler`` with at least one worker, or a one-line
    UserError after ``timeout_s`` (no scheduler answering, or one without workers)."""
    from dask.distributed import Client
    try:
        client = Client(scheduler, timeout=timeout_s)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        cause = " ".join(str(exc).split()) or type(exc).__name__
        raise UserError(f"--scheduler {scheduler}: no Dask scheduler answered within "
                        f"{timeout_s:g} s (--connect-timeout): {cause}") from None
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except (OSError, TimeoutError):
        client.close()
        raise UserError(f"--scheduler {scheduler}: the scheduler has no workers after "
                        f"{timeout_s:g} s (start some with `dask worker {scheduler}`)") from None
    return client


def run_sweep(sweep: Sweep, out_dir: Path | str, workers: int = 2, scheduler: str | None = None,
              progress: bool = True, log=print, retry_failed: bool = False,
              connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S) -> dict:
    """Run every unfinished case (and the failed ones again with ``retry_failed``); returns
    counts: ``total``, ``skipped``, ``ran`` in this call, and over the whole summary (runs
    of earlier calls included) ``completed``, ``failed``, ``terminated``."""
    from dask.distributed import LocalCluster, as_completed
    out_dir = Path(out_dir)
    summary = prepare_output(out_dir)
    cases = sweep.cases()
    done = finished_runs(summary, retry_failed)
    todo = [c for c in cases if case_id(c) not in done]
    cols = columns(sweep)
    counts = {"total": len(cases), "skipped": len(cases) - len(todo), "ran": 0,
              "retried": len(set(map(case_id, todo)) & set(latest_rows(summary)))}
    started = time.perf_counter()
    if todo:
        cluster = None
        t_start = time.perf_counter()
        if scheduler:
            client = _connect(scheduler, connect_timeout_s)
        else:
            from dask.distributed import Client
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address="127.0.0.1:0")  # HTTP server on a free local port
            client = Client(cluster)
            client.wait_for_workers(workers)
        bar = None
        try:
            client.run(warm_up, sweep)  # every worker loads the FMUs once, before the runs
            counts["cluster_start_s"] = time.perf_counter() - t_start
            counts["workers"] = len(client.scheduler_info().get("workers", {}))
            if progress:
                from tqdm import tqdm
                bar = tqdm(total=len(todo), desc=sweep.name, unit="run", disable=None)
            new_file = summary.stat().st_size == 0
            with open(summary, "a", newline="", encoding="utf-8") as f:
                writer = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
                if new_file:
                    writer.writeheader()
                futures = client.map(_worker_run, [sweep] * len(todo), todo, pure=False)
                for future in as_completed(futures):
                    writer.writerow(future.result())
                    f.flush()
                    counts["ran"] += 1
                    if bar is not None:
                        bar.update(1)
        finally:
            if bar is not None:
                bar.close()
            client.close()
            if cluster is not None:
                # a worker that hosted pythonfmu FMUs can take more than the nanny's 4 s to
                # exit (the interpreter's finalization); the nanny then kills it, as intended,
                # with a warning that would read as a failure of the sweep
                nanny = logging.getLogger("distributed.nanny")
                level = nanny.level
                nanny.setLevel(logging.ERROR)
                try:
                    cluster.close()
                finally:
                    nanny.setLevel(level)
    counts["wall_time_s"] = time.perf_counter() - started
    rows = _compact(summary, cols, cases)
    counts.update(status_counts(rows))
    write_plots(sweep, out_dir)
    (out_dir / "sweep.json").write_text(json.dumps(
        {"sweep": str(sweep.path), "base": str(sweep.base), "workers": workers,
         "scheduler": scheduler, **counts}, indent=2) + "\n")
    return counts


def read_summary(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


UNITS = (("_percent", "percent"), ("_mps", "m/s"), ("_deg", "deg"), ("_rad", "rad"),
         ("_kg", "kg"), ("_norm", "0..1"), ("_N", "N"), ("_s", "s"), ("_m", "m"))


def axis_label(name: str, fallback: str = "") -> str:
    """'speed_settling_time_s' -> 'speed settling time [s]'; a throttle without a suffix is a
    fraction of full throttle; a name without a unit takes the unit of ``fallback`` (the
    axis target)."""
    for suffix, unit in UNITS:
        if name.endswith(suffix):
            return f"{name[:-len(suffix)].replace('_', ' ')} [{unit}]"
    if "throttle" in name:
        return f"{name.replace('_', ' ')} [fraction of full throttle]"
    for suffix, unit in UNITS:
        if fallback.endswith(suffix):
            return f"{name.replace('_', ' ')} [{unit}]"
    return name.replace("_", " ")


FAILURE_MARKS = {"failed": ("x", "red", "failed run"),
                 "terminated": ("v", "darkorange", "terminated run (e.g. ground contact)"),
                 "empty": ("|", "grey", "metric not computed (see message)")}
LINESTYLES = ("-", "--", ":", "-.")
MARKERS = ("o", "s", "^", "D", "v", "P")


def write_plots(sweep: Sweep, out_dir: Path) -> list[Path]:
    """One figure per axis with more than one value: every metric against it. The other
    axes with more than one value are series: the FMU axes as line style and marker, the
    other grid axes as colour, named in one legend shared by the panels. Runs that failed
    or were terminated, and completed runs without the metric, are marked along the
    bottom of each panel. No figure for a single-valued axis."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.transforms import blended_transform_factory
    rows = list(latest_rows(out_dir / "summary.csv").values())
    varied = [a for a in sweep.axes if len(set(a.labels)) > 1]
    metrics = [m for m in sweep.metrics if any(r.get(m) not in (None, "") for r in rows)]
    if not rows or not metrics:
        return []
    written = []
    for axis in (a for a in varied if not a.target.startswith("fmu:")):
        styled = [a for a in varied if a.target.startswith("fmu:")]
        coloured = [a for a in varied if a is not axis and not a.random and a not in styled]
        style_keys = sorted({tuple(r[a.name] for a in styled) for r in rows})
        colour_keys = sorted({tuple(r[a.name] for a in coloured) for r in rows},
                             key=lambda k: [float(v) for v in k])
        cmap = plt.cm.viridis if len(colour_keys) > 1 else None
        colour = {k: (cmap(i / max(1, len(colour_keys) - 1) * 0.9) if cmap else "tab:blue")
                  for i, k in enumerate(colour_keys)}
        style = {k: (LINESTYLES[i % len(LINESTYLES)], MARKERS[i % len(MARKERS)])
                 for i, k in enumerate(style_keys)}
        n = len(metrics)
        cols = min(3, n)
        fig, axs = plt.subplots(math.ceil(n / cols), cols, squeeze=False,
                                figsize=(4.6 * cols + 2.6, 3.1 * math.ceil(n / cols)))
        marks_used = set()
        for ax, metric in zip(axs.flat, metrics):
            bottom = blended_transform_factory(ax.transData, ax.transAxes)
            groups: dict = {}
            for r in rows:
                groups.setdefault((tuple(r[a.name] for a in styled),
                                   tuple(r[a.name] for a in coloured)), []).append(r)
            for (skey, ckey), group in sorted(groups.items()):
                pts = sorted((float(g[axis.name]), float(g[metric])) for g in group
                             if g["status"] == "completed" and g.get(metric) not in (None, ""))
                line, marker = style[skey]
                if pts:
                    x, y = zip(*pts)
                    ax.plot(x, y, marker=marker, ls="none" if axis.random else line,
                            color=colour[ckey], ms=3.5, lw=1.2)
                for g in group:
                    kind = g["status"] if g["status"] != "completed" else \
                        "empty" if g.get(metric) in (None, "") else None
                    if kind is not None:
                        m, c, _ = FAILURE_MARKS.get(kind, FAILURE_MARKS["failed"])
                        ax.plot([float(g[axis.name])], [0.03], marker=m, color=c, ls="none",
                                ms=7, transform=bottom, clip_on=False)
                        marks_used.add(kind if kind in FAILURE_MARKS else "failed")
            ax.set_xlabel(axis_label(axis.name, axis.target))
            ax.set_ylabel(axis_label(metric))
            ax.grid(True, alpha=0.3)
        for ax in list(axs.flat)[n:]:
            ax.set_visible(False)
        handles = []
        if len(style_keys) > 1:
            title = ", ".join(a.name for a in styled)
            handles.append(Line2D([], [], ls="none", label=f"{title}:"))
            handles += [Line2D([], [], color="black", ls=style[k][0], marker=style[k][1], ms=4,
                               label=" ".join(k)) for k in style_keys]
        if len(colour_keys) > 1:
            title = ", ".join(axis_label(a.name, a.target) for a in coloured)
            handles.append(Line2D([], [], ls="none", label=f"{title}:"))
            handles += [Line2D([], [], color=colour[k], lw=2, label=", ".join(f"{float(v):g}" for v in k))
                        for k in colour_keys]
        handles += [Line2D([], [], ls="none", marker=FAILURE_MARKS[k][0], color=FAILURE_MARKS[k][1],
                           ms=7, label=FAILURE_MARKS[k][2]) for k in FAILURE_MARKS if k in marks_used]
        fig.suptitle(f"{sweep.name}: metrics against {axis_label(axis.name, axis.target)}")
        fig.tight_layout(rect=(0, 0, 1 - 2.4 / fig.get_figwidth(), 1))
        if handles:
            fig.legend(handles=handles, loc="upper right", fontsize=8, frameon=False)
        path = out_dir / f"summary_{axis.name}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        written.append(path)
    return written
