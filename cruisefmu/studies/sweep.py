"""``cruisefmu sweep``: many runs of one scenario on Dask (see docs/sweeps.md).

A sweep file names a base scenario, axes and metrics. Grid axes form a
Cartesian product; random axes (seeded) are drawn jointly, one sample per
run, and crossed with the grid. Runs execute on a dask.distributed
LocalCluster of worker processes (pythonfmu FMUs hold the GIL) or on an
existing cluster given by address. Each finished run appends one row to
DIR/summary.csv at once, so a crash or Ctrl-C loses nothing finished, and a
re-run into the same DIR skips the runs already there.
"""
from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..cosim.scenario import Port, _check_times, _show, load, read_toml

METRICS = ("trim_throttle", "trim_alpha_deg", "trim_elevator_deg", "steady_throttle",
           "final_speed_error_mps", "final_gamma_error_deg", "time_at_full_throttle_s",
           "speed_rise_time_s", "speed_settling_time_s", "speed_overshoot_percent",
           "gamma_settling_time_s", "altitude_change_m", "peak_throttle_command")
TRIM_TARGETS = ("trim.airspeed_mps", "trim.altitude_m", "trim.flight_path_deg")
MAX_RUNS = 100_000   # more is a typo, and would not fit in memory as a list of cases


@dataclass(frozen=True)
class Axis:
    """One sweep dimension: ``target`` is trim.*, ``fmu:<instance>``,
    ``<instance>.<parameter>`` or ``reference.<instance>.<variable>.delta|value``."""
    name: str
    target: str
    values: tuple
    labels: tuple
    random: bool = False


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
            raise _fail(path, f"{key}.{_show(k)}", f"one of {', '.join(sorted(allowed))} (unknown key)")
    target = item.get("target")
    if not isinstance(target, str) or not target:
        raise _fail(path, f"{key}.target", "a string such as trim.airspeed_mps, fmu:engine, "
                    "airframe.mass_kg or reference.autopilot.airspeed_ref_mps.delta", target)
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
        return Axis(name, target, values, tuple(str(x) for x in labels))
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
    return Axis(name, target, values, tuple(repr(v) for v in values), is_random)


def load_sweep(path: Path | str) -> Sweep:
    path = Path(path)
    data = read_toml(path, "sweep file")
    allowed = {"name", "base", "axes", "metrics", "stop_time_s"}
    for k in data:
        if k not in allowed:
            raise _fail(path, _show(k), f"one of {', '.join(sorted(allowed))} (unknown key)")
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
    try:  # check the base scenario and every target on it, FMU variables included
        from ..cosim.system import build_system
        build_system(apply_case(load(sweep.base), sweep, sweep.cases()[0]))
    except UserError as exc:
        raise UserError(f"{path}: base {base!r}: {exc}") from None
    return sweep


# ------------------------------------------------------------------------------- one run
def apply_case(sc, sweep: Sweep, case: dict):
    """The base scenario with this case's axis values applied."""
    if sweep.stop_time_s is not None:
        alg = sc.algorithm
        _check_times(alg.step_s, alg.start_time_s, sweep.stop_time_s, f"{sweep.path}: stop_time_s")
        sc = replace(sc, algorithm=replace(alg, stop_time_s=sweep.stop_time_s))
    where = f"{sweep.path}: axis"
    for axis in sweep.axes:
        value = case[axis.name][0]
        t = axis.target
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
        from ..cosim.master import InstancePool
        _POOL = InstancePool()
    return _POOL


def run_case(sweep: Sweep, case: dict, reuse: bool = True) -> dict:
    """Run one case in this process; never raises for a failed run. With ``reuse``
    the FMU instances are reset and kept for the next run in this process."""
    from .experiments import response_metrics
    from ..cosim.master import Master, record_ports
    from ..cosim.system import build_system
    started = time.perf_counter()
    row = {"run_id": case_id(case), **{k: v[1] for k, v in case.items()}}
    try:
        sc = apply_case(load(sweep.base), sweep, case)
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
        state = master.run(lambda t, values: rows.append([t, *values]))
        metrics = {}
        if state.initialization:
            metrics.update(trim_throttle=state.initialization["throttle_norm"],
                           trim_alpha_deg=state.initialization["alpha_deg"],
                           trim_elevator_deg=state.initialization["elevator_deg"])
        if state.status == "completed" and len(rows) > 1:
            data = np.array(rows)
            r = {"time_s": data[:, 0], **{n: data[:, i + 1] for i, n in enumerate(names)}}
            try:
                m = response_metrics(r, *_steps(sc), t_step=min((x.time_s for x in sc.references),
                                                                default=sc.algorithm.start_time_s))
                metrics.update(steady_throttle=m["steady_throttle"],
                               final_speed_error_mps=m["final_speed_error_mps"],
                               final_gamma_error_deg=m["final_gamma_error_deg"],
                               time_at_full_throttle_s=m["time_at_full_throttle_s"],
                               speed_rise_time_s=m["speed"]["rise_time_s"],
                               speed_settling_time_s=m["speed"]["settling_time_s"],
                               speed_overshoot_percent=m["speed"]["overshoot_percent"],
                               gamma_settling_time_s=m["gamma"]["settling_time_s"],
                               altitude_change_m=m["altitude_change_m"],
                               peak_throttle_command=m["peak_throttle_command"])
            except KeyError as exc:
                metrics["note"] = f"metric needs variable {exc}"
            except (ValueError, IndexError) as exc:  # e.g. the run ends before its reference step
                metrics["note"] = f"response metrics not computed: {' '.join(str(exc).split())}"
        row.update({m: metrics.get(m) for m in sweep.metrics})
        row.update(status=state.status, message=state.message or metrics.get("note", ""))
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


def finished_runs(summary: Path) -> set:
    if not summary.is_file():
        return set()
    with open(summary, newline="", encoding="utf-8") as f:
        return {row["run_id"] for row in csv.DictReader(f) if row.get("status") in ("completed", "failed")}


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
            system = build_system(apply_case(load(sweep.base), sweep, case))
            pool = _pool()
            for name in system.order:
                pool.release(pool.acquire(name, system))
        except Exception:  # noqa: BLE001 - the run will say what is wrong
            pass
    return time.perf_counter() - started


def run_sweep(sweep: Sweep, out_dir: Path | str, workers: int = 2, scheduler: str | None = None,
              progress: bool = True, log=print) -> dict:
    """Run every unfinished case; returns counts. Results go to DIR/summary.csv."""
    from dask.distributed import Client, LocalCluster, as_completed
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = out_dir / "summary.csv"
    cases = sweep.cases()
    done = finished_runs(summary)
    todo = [c for c in cases if case_id(c) not in done]
    cols = columns(sweep)
    new_file = not summary.is_file() or summary.stat().st_size == 0
    counts = {"total": len(cases), "skipped": len(cases) - len(todo), "completed": 0, "failed": 0}
    started = time.perf_counter()
    if todo:
        cluster = None
        t_start = time.perf_counter()
        if scheduler:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
            client.wait_for_workers(workers)
        client.run(warm_up, sweep)  # every worker loads the FMUs once, before the clock of the runs
        counts["cluster_start_s"] = time.perf_counter() - t_start
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=len(todo), desc=sweep.name, unit="run", disable=None)
        try:
            with open(summary, "a", newline="", encoding="utf-8") as f:
                writer = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
                if new_file:
                    writer.writeheader()
                futures = client.map(_worker_run, [sweep] * len(todo), todo, pure=False)
                for future in as_completed(futures):
                    row = future.result()
                    writer.writerow(row)
                    f.flush()
                    counts["completed" if row["status"] == "completed" else "failed"] += 1
                    if bar is not None:
                        bar.update(1)
        finally:
            if bar is not None:
                bar.close()
            client.close()
            if cluster is not None:
                cluster.close()
    counts["wall_time_s"] = time.perf_counter() - started
    write_plots(sweep, out_dir)
    (out_dir / "sweep.json").write_text(json.dumps(
        {"sweep": str(sweep.path), "base": str(sweep.base), "workers": workers,
         "scheduler": scheduler, **counts}, indent=2) + "\n")
    return counts


def read_summary(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def write_plots(sweep: Sweep, out_dir: Path) -> list[Path]:
    """One figure per numeric axis: each metric against it, one curve per engine
    (per value of the FMU axis) and per combination of the other axes."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [r for r in read_summary(out_dir / "summary.csv") if r["status"] == "completed"]
    if not rows:
        return []
    fmu_axes = [a.name for a in sweep.axes if a.target.startswith("fmu:")]
    numeric = [a for a in sweep.axes if not a.target.startswith("fmu:")]
    metrics = [m for m in sweep.metrics if any(r.get(m) not in (None, "") for r in rows)]
    written = []
    for axis in numeric:
        n = len(metrics)
        cols = min(3, n)
        fig, axs = plt.subplots(math.ceil(n / cols), cols, figsize=(5 * cols, 3.2 * math.ceil(n / cols)),
                                squeeze=False)
        others = [a.name for a in numeric if a.name != axis.name and not a.random]
        groups: dict = {}
        for r in rows:
            key = (tuple(r[a] for a in fmu_axes), tuple(r[o] for o in others))
            groups.setdefault(key, []).append(r)
        engines = sorted({k[0] for k in groups})
        colors = {e: plt.cm.tab10(i % 10) for i, e in enumerate(engines)}
        for ax, metric in zip(axs.flat, metrics):
            labelled = set()
            for (engine, other), group in sorted(groups.items()):
                pts = sorted((float(g[axis.name]), float(g[metric])) for g in group
                             if g.get(metric) not in (None, ""))
                if not pts:
                    continue
                x, y = zip(*pts)
                label = " ".join(engine) or "run"
                style = "o" if axis.random else "o-"
                ax.plot(x, y, style, color=colors[engine], ms=3, lw=1, alpha=0.5 if others else 1,
                        label=None if label in labelled else label)
                labelled.add(label)
            ax.set_xlabel(axis.name)
            ax.set_ylabel(metric)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
        for ax in list(axs.flat)[n:]:
            ax.set_visible(False)
        fig.suptitle(f"{sweep.name}: metrics against {axis.name}")
        fig.tight_layout()
        path = out_dir / f"summary_{axis.name}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        written.append(path)
    return written
