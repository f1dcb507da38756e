"""Accuracy against cost of the co-simulation algorithms (docs/benchmarks.md, "Accuracy
against cost"): a closed-loop scenario (the velocity step, the combined step) run through
the master with an algorithm and its options, its error against the same closed loop as
one continuous system at a fine step (``studies/reference.py``), and its wall time.

``Reference.of(scenario)`` initializes the scenario (its trim included) and builds the one
system from those initial values, the autopilot's parameters and the scenario's reference
steps. ``errors`` compares at every recorded sample, the reference interpolated linearly
between its own samples (its step is fine: the interpolation error is below 1e-9 of each
signal here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .convergence import e3
from .reference import closed_loop_of, initial_values, timed_run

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
        system, start = initial_values(scenario)
        return cls(scenario, closed_loop_of(system, start, duration_s, step_s), step_s)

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
    return timed_run(scenario, method, options, SIGNALS, "accuracy", step_s, duration_s)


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
