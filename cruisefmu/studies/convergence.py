"""How the co-simulation converges as the communication step shrinks (docs/master.md): an
open-loop scenario with an elevator command sequence, run through the master at several
steps and compared with ``cruisefmu.flight.monolithic`` (``convergence``); and a closed
loop against the same co-simulation at a fine step (``closed_loop``, the table that
benchmarks/accuracy.py writes into docs/master.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..cosim.master import Master, record_ports
from ..cosim.observers import CallbackObserver, MemoryRecorder
from ..cosim.records import Port, Reference, parse_port
from ..cosim.results import Result
from ..cosim.system import build_system
from ..flight.monolithic import piecewise, simulate
from ..flight.plant import Aircraft
from ..flight.trim import trim

COMPARED = {
    "airspeed_mps": 1.0,
    "alpha_rad": math.degrees(1.0),
    "theta_rad": math.degrees(1.0),
    "q_radps": math.degrees(1.0),
    "flight_path_rad": math.degrees(1.0),
    "altitude_m": 1.0,
}
"""Signals compared, with the factor to the reported unit (m/s, deg, deg/s, m)."""


@dataclass(frozen=True)
class ConvergencePoint:
    step_s: float
    errors: dict  # signal -> max |co-sim - monolithic| over the run (reported units)
    wall_time_s: float
    relative: dict | None = (
        None  # signal -> error / peak-to-peak excursion of the monolithic signal
    )

    @property
    def error(self) -> float:
        """Largest of the errors (each in its reported unit)."""
        return max(self.errors.values())


def observed_orders(points) -> list[float]:
    """log2-type order between successive steps: log(e1/e2)/log(h1/h2)."""
    return [
        math.log(a.error / b.error) / math.log(a.step_s / b.step_s)
        for a, b in zip(points, points[1:], strict=False)
    ]


def convergence(
    scenario,
    engine: str,
    steps=(0.04, 0.02, 0.01, 0.005),
    reference_step_s=0.001,
    internal_step_s: float | None = None,
    elevator_events=((1.0, -0.035), (2.0, 0.035), (3.0, 0.0)),
) -> tuple[list, dict]:
    """Co-simulate an open-loop scenario (airframe + engine, controls at the trim) at
    each communication step with an elevator command sequence on
    airframe.elevator_cmd_rad (deltas from the trim, rad, at the given times) and
    compare with ``simulate`` at ``reference_step_s``. ``internal_step_s`` sets the
    airframe FMU's integration_step_s (the reference step by default, so only the
    coupling differs). Returns (points, monolithic result)."""

    spec = scenario.initializer
    if getattr(spec, "key", None) != "trim":
        raise ValueError(f"{scenario.path}: the convergence study needs a trimmed scenario")
    point = trim(
        Aircraft.with_engine(engine), spec.airspeed_mps, spec.altitude_m, spec.flight_path_rad
    )
    duration = scenario.algorithm.stop_time_s - scenario.algorithm.start_time_s
    command = piecewise(
        point.elevator_rad, [(t, point.elevator_rad + d) for t, d in elevator_events]
    )
    mono = simulate(engine, point, {"elevator_cmd_rad": command}, duration, reference_step_s)
    port = Port(spec.airframe, "elevator_cmd_rad")
    refs = tuple(
        Reference(port, "step", scenario.algorithm.start_time_s + t, delta=d)
        for t, d in elevator_events
    )
    sc = replace(scenario, references=scenario.references + refs, record=())
    sc = sc.with_setting(
        Port(spec.airframe, "integration_step_s"), internal_step_s or reference_step_s
    )
    points = []
    for h in steps:
        run = replace(sc, algorithm=replace(sc.algorithm, step_s=h, record_stride=1))
        system = build_system(run)
        ports = record_ports(system)
        rows: list[list[float]] = []

        def keep(t, row, rows=rows):
            rows.append([t] + row)

        started = time.perf_counter()
        state = Master(system).run([CallbackObserver(keep)])
        if state.status != "completed":
            raise RuntimeError(f"co-simulation at step {h:g} s {state.status}: {state.message}")
        wall = time.perf_counter() - started
        data = np.array(rows)
        t = data[:, 0]
        idx = np.rint((t - scenario.algorithm.start_time_s) / reference_step_s).astype(int)
        errors, relative = {}, {}
        for name, factor in COMPARED.items():
            col = 1 + ports.index(Port(spec.airframe, name))
            diff = float(np.max(np.abs(data[:, col] - mono[name][idx])))
            errors[name] = diff * factor
            relative[name] = diff / max(float(np.ptp(mono[name])), 1e-300)
        points.append(ConvergencePoint(h, errors, wall, relative))
    return points, mono


CLOSED_LOOP = {
    "airframe.airspeed_mps": ("V", "m/s", 1.0),
    "airframe.flight_path_rad": ("γ", "deg", math.degrees(1.0)),
    "airframe.theta_rad": ("θ", "deg", math.degrees(1.0)),
    "autopilot.elevator_cmd_rad": ("elevator cmd", "deg", math.degrees(1.0)),
    "engine.throttle_position_norm": ("throttle position", "", 1.0),
}
"""Signals of the closed-loop comparison: column label, reported unit, factor to it."""


def closed_loop(
    scenario,
    steps=(0.04, 0.02, 0.01, 0.005, 0.0025),
    reference_step_s=0.0005,
    duration_s=10.0,
    method: str | None = None,
) -> tuple[list, object]:
    """A closed-loop scenario (the velocity step) through the master at each
    communication step and at ``reference_step_s`` for ``duration_s``; the error of a step
    is the largest difference from the reference run at its communication points (each
    step a multiple of the reference step). Returns (points, reference ``Result``)."""
    alg = scenario.algorithm
    record = tuple(parse_port(name, "closed_loop") for name in CLOSED_LOOP)

    def run(h: float):
        sc = replace(
            scenario,
            record=record,
            algorithm=replace(alg, step_s=h, record_stride=1, method=method or alg.method),
        )
        started = time.perf_counter()
        system = build_system(sc.with_stop_time(alg.start_time_s + duration_s, "closed_loop"))
        recorder = MemoryRecorder()
        state = Master(system).run([recorder])
        if state.status != "completed":
            raise RuntimeError(f"closed loop at step {h:g} s {state.status}: {state.message}")
        return Result.of_run(system, state, recorder), time.perf_counter() - started

    reference, _ = run(reference_step_s)
    points = []
    for h in steps:
        every = round(h / reference_step_s)
        if abs(every * reference_step_s - h) > 1e-9 * h:
            raise ValueError(
                f"step {h:g} s is not a multiple of the reference step {reference_step_s:g} s"
            )
        result, wall = run(h)
        errors, relative = {}, {}
        for name, (_, _, factor) in CLOSED_LOOP.items():
            diff = float(np.max(np.abs(result[name] - reference[name][::every])))
            errors[name] = diff * factor
            relative[name] = diff / max(float(np.ptp(reference[name])), 1e-300)
        points.append(ConvergencePoint(h, errors, wall, relative))
    return points, reference


def e3(value: float) -> str:
    """Three significant digits, as the tables of the docs write them (4.98e-2)."""
    return f"{value:.2e}".replace("e-0", "e-").replace("e+00", "")


def closed_loop_markdown(points, reference_step_s: float, duration_s: float, walls=None) -> str:
    """The table of docs/master.md ("Communication step of the shipped scenarios") with
    what follows from it: the observed orders, the throttle error against the rate of the
    throttle actuator, and the errors at 0.01 s against each signal's excursion. ``walls``:
    {step: wall time in s} (a column when given)."""
    heads = [f"{label} ({unit})" if unit else label for label, unit, _ in CLOSED_LOOP.values()]
    lines = [
        "| h (s) | " + " | ".join(heads) + (" | wall (s) |" if walls else " |"),
        "|---" * (len(heads) + 1 + bool(walls)) + "|",
    ]
    for p in points:
        cells = [f"{p.step_s:g}", *(e3(p.errors[n]) for n in CLOSED_LOOP)]
        if walls:
            cells.append(f"{walls[p.step_s]:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    orders = {
        n: [
            math.log(a.errors[n] / b.errors[n]) / math.log(a.step_s / b.step_s)
            for a, b in zip(points, points[1:], strict=False)
        ]
        for n in CLOSED_LOOP
    }
    low = min(min(o) for o in orders.values())
    high = max(max(o) for o in orders.values())
    throttle = "engine.throttle_position_norm"
    rates = [p.errors[throttle] / (p.step_s - reference_step_s) for p in points]
    text = [
        f"Against a run at h = {reference_step_s:g} s over {duration_s:g} s, at the "
        "communication points of each step:",
        "",
        *lines,
        "",
        f"First order: log(e(h)/e(h/2))/log 2 is {low:.2f}..{high:.2f} over the signals "
        f"and steps. The throttle error is {min(rates):.2f}..{max(rates):.2f} /s times "
        f"(h − {reference_step_s:g} s): the throttle actuator's rate limit times the "
        "difference of the two steps, a time shift of the throttle command by one step "
        "while the actuator slews.",
    ]
    at = next((p for p in points if abs(p.step_s - 0.01) < 1e-12), None)
    if at is not None:
        share = ", ".join(
            f"{at.relative[n] * 100:.2g} % in {label}" for n, (label, _, _) in CLOSED_LOOP.items()
        )
        text.append(
            f"At 0.01 s the errors are, of each signal's excursion in the reference run: {share}."
        )
    return "\n".join(text) + "\n"
