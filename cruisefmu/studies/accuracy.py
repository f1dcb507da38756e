"""Accuracy against cost of the co-simulation algorithms (docs/benchmarks.md, "Accuracy
against cost"): a closed-loop scenario (the velocity step, the combined step) run through
the master with an algorithm and its options, its error against the same closed loop as
one system (``cruisefmu.flight.monolithic.closed_loop`` at a fine step), and its wall time.

``Reference.of(scenario)`` reads what the one system needs from the scenario itself: the
trim condition of its initializer, the engine model of its engine FMU, the autopilot's
parameters and its references on the autopilot's airspeed and flight-path angle inputs,
from their values after the master's initialization (the trim's included). ``errors``
compares at every recorded sample, the reference interpolated linearly between its own
samples (its step is fine: the interpolation error is below 1e-9 of each signal here).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from cruisefmu_components.autopilot import AutopilotParams

from ..cosim.events import reference_level
from ..cosim.master import Master
from ..cosim.observers import MemoryRecorder
from ..cosim.records import Port, parse_port
from ..cosim.results import Result
from ..cosim.system import build_system
from ..flight.monolithic import closed_loop
from ..flight.plant import Aircraft
from ..flight.trim import trim
from .convergence import e3

SIGNALS = {
    "airframe.airspeed_mps": ("airspeed_mps", "V", "m/s", 1.0),
    "airframe.flight_path_rad": ("flight_path_rad", "γ", "deg", math.degrees(1.0)),
    "airframe.theta_rad": ("theta_rad", "θ", "deg", math.degrees(1.0)),
    "autopilot.elevator_cmd_rad": ("elevator_cmd_rad", "elevator cmd", "deg", math.degrees(1.0)),
    "engine.throttle_position_norm": ("throttle_position_norm", "throttle position", "", 1.0),
}
"""Compared signals: port -> (the reference's name, label, reported unit, factor to it)."""

ENGINES = {"EngineComplex": "complex", "EngineSimple": "simple"}
"""The engine model of each engine FMU (its model name)."""


@dataclass(frozen=True)
class Reference:
    """The monolithic closed loop of a scenario, ``data`` its arrays (time_s, ...)."""

    scenario: object
    data: dict
    step_s: float

    @classmethod
    def of(cls, scenario, duration_s: float, step_s: float = 0.0005) -> Reference:
        spec = scenario.initializer
        system = build_system(scenario)
        engine = ENGINES[system.fmus["engine"].description.modelName]
        point = trim(
            Aircraft.with_engine(engine), spec.airspeed_mps, spec.altitude_m, spec.flight_path_rad
        )
        refs = [Port("autopilot", v) for v in ("airspeed_ref_mps", "flight_path_ref_rad")]
        with Master(system) as master:  # the parameters and references as initialized
            master.initialize()
            initial = {p: master.get(p) for p in refs}
            autopilot = AutopilotParams(
                **{name: master.get(Port("autopilot", name)) for name in AutopilotParams.names()}
            )

        def signal(port: Port):
            events, start = system.references.get(port, ()), initial[port]

            def value(t: float) -> float:
                level = reference_level(events, t, start)
                return start if level is None else level

            return value

        speed_ref, gamma_ref = map(signal, refs)
        data = closed_loop(engine, point, autopilot, speed_ref, gamma_ref, duration_s, step_s)
        return cls(scenario, data, step_s)

    def errors(self, result) -> dict:
        """Port -> the largest |result - reference| over the samples, in the reported unit."""
        t = result.time_s
        return {
            port: float(
                np.max(np.abs(result[port] - np.interp(t, self.data["time_s"], self.data[name])))
            )
            * factor
            for port, (name, _, _, factor) in SIGNALS.items()
        }

    def scales(self) -> dict:
        """Port -> the largest |value| of the reference (the magnitude rtol is relative to),
        in the signal's own unit."""
        return {
            port: float(np.max(np.abs(self.data[name])))
            for port, (name, _, _, _) in SIGNALS.items()
        }


def run(
    scenario, method: str, options=None, step_s: float | None = None, duration_s: float = 10.0
) -> tuple:
    """(``Result``, wall time s) of the scenario through the master with ``method`` and
    ``options`` (and the communication step ``step_s`` when given), recording SIGNALS,
    from the FMU files to the samples in memory."""
    alg = scenario.algorithm
    sc = replace(
        scenario,
        record=tuple(parse_port(p, "accuracy") for p in SIGNALS),
        algorithm=replace(alg, step_s=step_s or alg.step_s, record_stride=1),
    )
    sc = sc.with_algorithm(method, options or {}, "accuracy")
    started = time.perf_counter()
    system = build_system(sc.with_stop_time(alg.start_time_s + duration_s, "accuracy"))
    recorder = MemoryRecorder()
    state = Master(system).run([recorder])
    wall = time.perf_counter() - started
    if state.status != "completed":
        raise RuntimeError(
            f"{sc.name} with {method} {options or ''}: {state.status}: {state.message}"
        )
    return Result.of_run(system, state, recorder), wall


def table_row(method: str, parameter: str, steps, errors: dict, wall_s: float | None) -> str:
    """One row of the accuracy-against-cost table (docs/benchmarks.md): the method, its
    step or tolerance, its steps, the error of each of SIGNALS and the wall time."""
    cells = [method, parameter, str(steps), *(e3(errors[p]) for p in SIGNALS)]
    cells.append("" if wall_s is None else f"{wall_s:.2f}")
    return "| " + " | ".join(cells) + " |"


def table_head() -> list:
    heads = [f"{label} ({unit})" if unit else label for _, label, unit, _ in SIGNALS.values()]
    return [
        "| method | step or tolerance | steps | " + " | ".join(heads) + " | wall (s) |",
        "|---" * (len(heads) + 4) + "|",
    ]
