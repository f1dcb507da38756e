"""How the co-simulation converges to the monolithic reference as the communication step
shrinks (docs/master.md): an open-loop scenario with an elevator command sequence, run
through the master at several steps and compared with ``cruisefmu.flight.monolithic``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..cosim.master import Master, record_ports
from ..cosim.observers import CallbackObserver
from ..cosim.records import Port, Reference
from ..cosim.system import build_system
from ..flight.monolithic import piecewise, simulate
from ..flight.plant import Aircraft
from ..flight.trim import trim


COMPARED = {"airspeed_mps": 1.0, "alpha_rad": math.degrees(1.0), "theta_rad": math.degrees(1.0),
            "q_radps": math.degrees(1.0), "flight_path_rad": math.degrees(1.0), "altitude_m": 1.0}
"""Signals compared, with the factor to the reported unit (m/s, deg, deg/s, m)."""


@dataclass(frozen=True)
class ConvergencePoint:
    step_s: float
    errors: dict          # signal -> max |co-sim - monolithic| over the run (reported units)
    wall_time_s: float
    relative: dict = None  # signal -> error / peak-to-peak excursion of the monolithic signal

    @property
    def error(self) -> float:
        """Largest of the errors (each in its reported unit)."""
        return max(self.errors.values())


def observed_orders(points) -> list[float]:
    """log2-type order between successive steps: log(e1/e2)/log(h1/h2)."""
    return [math.log(a.error / b.error) / math.log(a.step_s / b.step_s)
            for a, b in zip(points, points[1:])]


def convergence(scenario, engine: str, steps=(0.04, 0.02, 0.01, 0.005), reference_step_s=0.001,
                internal_step_s: float | None = None, elevator_events=((1.0, -0.035), (2.0, 0.035),
                                                                          (3.0, 0.0))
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
    point = trim(Aircraft.with_engine(engine), spec.airspeed_mps, spec.altitude_m,
                 spec.flight_path_rad)
    duration = scenario.algorithm.stop_time_s - scenario.algorithm.start_time_s
    command = piecewise(point.elevator_rad, [(t, point.elevator_rad + d) for t, d in elevator_events])
    mono = simulate(engine, point, {"elevator_cmd_rad": command}, duration, reference_step_s)
    port = Port(spec.airframe, "elevator_cmd_rad")
    refs = tuple(Reference(port, "step", scenario.algorithm.start_time_s + t, delta=d)
                 for t, d in elevator_events)
    sc = replace(scenario, references=scenario.references + refs, record=())
    sc = sc.with_setting(Port(spec.airframe, "integration_step_s"),
                         internal_step_s or reference_step_s)
    points = []
    for h in steps:
        run = replace(sc, algorithm=replace(sc.algorithm, step_s=h, record_stride=1))
        system = build_system(run)
        ports = record_ports(system)
        rows = []
        started = time.perf_counter()
        state = Master(system).run([CallbackObserver(lambda t, row: rows.append([t] + row))])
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
