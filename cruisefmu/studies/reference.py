"""The reference a closed-loop run's error is measured against, and a run to measure: the
closed loop of a scenario as one continuous system (``cruisefmu.flight.continuous``: the
airframe, the actuators, the throttle and the autopilot's compensators in one state vector,
RK4 at a fine step with every event located), started from the run's own initial values
(the trim the initializer wrote, the autopilot's parameters) with the scenario's reference
steps. One construction for the accuracy against cost of docs/benchmarks.md
(``studies/accuracy.py``) and the accuracy of model-exchange in docs/master.md
(``studies/exchange.py``).
"""

from __future__ import annotations

import time
from dataclasses import fields, replace
from types import SimpleNamespace

import numpy as np

from cruisefmu_components import airframe as af
from cruisefmu_components.autopilot import AutopilotParams
from cruisefmu_components.engines import ENGINE_MODELS, make_engine

from ..cosim.events import reference_level
from ..cosim.master import Master
from ..cosim.observers import MemoryRecorder
from ..cosim.records import parse_port
from ..cosim.results import Result
from ..cosim.system import build_system
from ..flight import continuous


def _held(events, initial: float):
    """A reference's piecewise-constant value as a function of time (the master's
    ``reference_level``), and its change times."""
    if any(e.kind != "step" for e in events):
        raise ValueError("the continuous reference takes step references only")

    def value(t: float) -> float:
        level = reference_level(events, t, initial)
        return initial if level is None else level

    return value, [e.time_s for e in events]


def closed_loop_of(
    system, start: dict, duration_s: float, step_s: float, record_every: int = 1
) -> dict:
    """The closed loop of ``system`` (a ``build_system``) as one continuous system for
    ``duration_s`` from the initial values ``start`` (``RunState.start_values``: port name ->
    value), RK4 at ``step_s``, sampled every ``record_every`` steps: ``continuous.simulate``'s
    arrays (time_s, airspeed_mps, flight_path_rad, theta_rad, ..., relative to the run's
    start time)."""
    params = {
        **system.parameters["autopilot"],
        **{k.split(".", 1)[1]: v for k, v in start.items() if k.startswith("autopilot.")},
    }
    autopilot = AutopilotParams(
        **{f.name: float(params[f.name]) for f in fields(AutopilotParams) if f.name in params}
    )
    state = af.state_from_flight(
        start["airframe.airspeed_start_mps"],
        start["airframe.alpha_start_rad"],
        start["airframe.theta_start_rad"],
        start["airframe.altitude_start_m"],
    )
    point = SimpleNamespace(
        state=lambda: np.array(state),
        elevator_rad=start["airframe.elevator_start_rad"],
        throttle_norm=start["engine.throttle_start_norm"],
    )
    model = system.fmus["engine"].description.modelName
    kind = next(k for k in ENGINE_MODELS if model == f"Engine{k.capitalize()}")
    names = {f.name for f in fields(ENGINE_MODELS[kind][1])}
    engine = make_engine(
        kind, **{k: v for k, v in system.parameters["engine"].items() if k in names}
    )
    refs = {
        p.variable: events for p, events in system.references.items() if p.instance == "autopilot"
    }
    speed, speed_at = _held(refs.get("airspeed_ref_mps", ()), params["airspeed_ref_mps"])
    gamma, gamma_at = _held(refs.get("flight_path_ref_rad", ()), params["flight_path_ref_rad"])
    t0 = system.scenario.algorithm.start_time_s
    return continuous.simulate(
        engine,
        point,
        autopilot,
        lambda t: speed(t0 + t),
        lambda t: gamma(t0 + t),
        changes=sorted(t - t0 for t in {*speed_at, *gamma_at} if t0 < t < t0 + duration_s),
        duration_s=duration_s,
        step_s=step_s,
        record_every=record_every,
    )


def initial_values(scenario) -> tuple:
    """(the system, its ``RunState.start_values``): the scenario built and initialized, not
    run."""
    system = build_system(scenario)
    with Master(system) as master:
        master.initialize()
        return system, dict(master.state.start_values)


def timed_run(
    scenario,
    method: str,
    options,
    signals,
    context: str,
    step_s: float | None = None,
    duration_s: float | None = None,
) -> tuple[Result, float]:
    """(``Result``, wall time s) of ``scenario`` through the master with ``method`` and
    ``options``, recording the ports ``signals`` at every communication point, at the
    communication step ``step_s`` and for ``duration_s`` (defaults: the scenario's), from
    the FMU files to the samples in memory; a RuntimeError naming the method when the run
    does not complete."""
    alg = scenario.algorithm
    sc = replace(
        scenario,
        record=tuple(parse_port(p, context) for p in signals),
        algorithm=replace(alg, step_s=step_s or alg.step_s, record_stride=1),
    )
    sc = sc.with_algorithm(method, options or {}, context)
    if duration_s is not None:
        sc = sc.with_stop_time(sc.algorithm.start_time_s + duration_s, context)
    started = time.perf_counter()
    system = build_system(sc)
    recorder = MemoryRecorder()
    state = Master(system).run([recorder])
    wall = time.perf_counter() - started
    if state.status != "completed":
        raise RuntimeError(
            f"{sc.name} with {method} {options or ''}: {state.status}: {state.message}"
        )
    return Result.of_run(system, state, recorder), wall
