"""One run of a sweep in this process (``run_case``; ``run_cases`` for the several cases
of a batched task): the case applied to the base scenario, the run, and its summary row
(metrics, status, message), never raising for a failed run. A worker keeps its FMU
instances between runs (``warm_up``, an InstancePool per process, ``close_pool`` at the
end of the sweep). ``empty_row``: the row of a run without metrics (one that killed its
process, a task that failed on the cluster).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from ...cosim.instance import InstancePool
from ...cosim.master import Master, record_ports
from ...cosim.observers import CallbackObserver
from ...cosim.records import Port
from ...cosim.scenario_file import load
from ...cosim.system import build_system
from ...errors import UserError
from ...flight import INITIALIZERS
from ..experiments import GAMMA, THROTTLE, THROTTLE_CMD, H, V, response_metrics
from .spec import METRICS, Sweep, apply_case, case_id

TRIM_METRICS = METRICS[:3]
RESPONSE_METRICS = METRICS[3:]
RESPONSES = {"speed": "airspeed", "gamma": "flight-path angle"}


def _response_row(m: dict) -> dict:
    return {
        "steady_throttle": m["steady_throttle"],
        "final_speed_error_mps": m["final_speed_error_mps"],
        "final_gamma_error_deg": m["final_gamma_error_deg"],
        "time_at_full_throttle_s": m["time_at_full_throttle_s"],
        "speed_rise_time_s": m["speed"]["rise_time_s"],
        "speed_settling_time_s": m["speed"]["settling_time_s"],
        "speed_overshoot_percent": m["speed"]["overshoot_percent"],
        "gamma_settling_time_s": m["gamma"]["settling_time_s"],
        "altitude_change_m": m["altitude_change_m"],
        "peak_throttle_command": m["peak_throttle_command"],
    }


def _why_not_computed(m: dict, end_s: float) -> dict:
    """metric -> why it is None, for the step-response metrics of a completed run."""
    why = {}
    for key, what in RESPONSES.items():
        r = m[key]
        names = [f"{key}_rise_time_s", f"{key}_settling_time_s", f"{key}_overshoot_percent"]
        if (
            r["rise_time_s"] is None
            and r["settling_time_s"] is None
            and r["overshoot_percent"] is None
        ):
            why.update(dict.fromkeys(names, f"no {what} step in this run"))
            continue
        if r["rise_time_s"] is None:
            why[names[0]] = f"the {what} never reached 90 percent of its step by t={end_s:g} s"
        if r["settling_time_s"] is None:
            why[names[1]] = (
                f"the {what} had not settled within 2 percent of its step by the end "
                f"of the run (t={end_s:g} s)"
            )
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
            speed = (
                r.delta
                if r.delta is not None
                else r.value - (sc.initializer.airspeed_mps if sc.initializer else 0)
            )
        if r.port.variable == "flight_path_ref_rad":
            g = (
                r.delta
                if r.delta is not None
                else r.value - (sc.initializer.flight_path_rad if sc.initializer else 0)
            )
            gamma = math.degrees(g)
    return speed, gamma


_POOL = None  # this process's InstancePool: a worker loads each FMU once


def _pool() -> InstancePool:
    global _POOL
    if _POOL is None:
        _POOL = InstancePool()
    return _POOL


def close_pool() -> None:
    """Free this process's kept instances (their unpacked FMUs go with them)."""
    global _POOL
    pool, _POOL = _POOL, None
    if pool is not None:
        pool.close()


def _first_row(case: dict) -> dict:
    return {"run_id": case_id(case), **{k: v[1] for k, v in case.items()}}


def empty_row(
    sweep: Sweep, case: dict, status: str, message: str, wall_time_s: float = 0.0
) -> dict:
    """The summary row of a case without metrics: ``crashed`` (the run killed the process
    it ran in) or ``failed`` (e.g. its task failed on the cluster), with why."""
    return {
        **_first_row(case),
        **{m: None for m in sweep.metrics},
        "status": status,
        "message": message,
        "wall_time_s": wall_time_s,
    }


def run_case(sweep: Sweep, case: dict, reuse: bool = True) -> dict:
    """Run one case in this process; never raises for a failed run. With ``reuse``
    the FMU instances are reset and kept for the next run in this process."""
    started = time.perf_counter()
    row = _first_row(case)
    try:
        sc = apply_case(load(sweep.base, INITIALIZERS), sweep, case)
        # record only what the metrics read (when the scenario has those instances)
        wanted = tuple(
            Port(*n.split("."))
            for n in (V, GAMMA, H, THROTTLE, THROTTLE_CMD)
            if n.split(".")[0] in sc.instances
        )
        if not sc.record and wanted:
            sc = replace(sc, record=wanted)
        system = build_system(sc)
        ports = record_ports(system)
        names = [str(p) for p in ports]
        rows = []
        master = Master(system, _pool() if reuse else None)
        state = master.run([CallbackObserver(lambda t, values: rows.append([t, *values]))])
        metrics: dict[str, Any] = {}
        why: dict[str, str] = {}
        if state.initialization:
            metrics.update(
                trim_throttle=state.initialization["throttle_norm"],
                trim_alpha_deg=state.initialization["alpha_deg"],
                trim_elevator_deg=state.initialization["elevator_deg"],
            )
        elif getattr(sc.initializer, "key", None) != "trim":
            why.update(dict.fromkeys(TRIM_METRICS, "the base scenario has no trim"))
        if state.status == "completed" and len(rows) > 1:
            data = np.array(rows)
            r = {"time_s": data[:, 0], **{n: data[:, i + 1] for i, n in enumerate(names)}}
            try:
                m = response_metrics(
                    r,
                    *_steps(sc),
                    t_step=min(
                        (x.time_s for x in sc.references), default=sc.algorithm.start_time_s
                    ),
                )
                metrics.update(_response_row(m))
                why.update(_why_not_computed(m, float(r["time_s"][-1])))
            except KeyError as exc:
                why.update(dict.fromkeys(RESPONSE_METRICS, f"the run does not record {exc}"))
            except (ValueError, IndexError) as exc:  # e.g. the run ends before its reference step
                why.update(
                    dict.fromkeys(RESPONSE_METRICS, "not computed: " + " ".join(str(exc).split()))
                )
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


def run_cases(sweep: Sweep, cases: list) -> list[dict]:
    """Several cases in this process, one after the other: their rows, in order (one Dask
    task of a batched sweep, ``batching.cases_per_task``)."""
    return [run_case(sweep, case) for case in cases]


def warm_up(sweep: Sweep) -> float:
    """Load what the runs need into this process before the first run: the modules, and one
    instance of every FMU file the sweep uses, kept (reset) in the process's instance pool.
    Run on every worker when the cluster is up; returns the seconds it took. A problem is
    left for the runs to report."""
    started = time.perf_counter()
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
        except Exception:
            pass
    return time.perf_counter() - started
