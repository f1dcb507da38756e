"""How accurate the ``model-exchange`` algorithm is (docs/master.md, "The model-exchange
algorithm"): a closed-loop scenario (the velocity step) through the master with
model-exchange at several tolerances and with Gauss-Seidel at its communication step,
each against the closed loop as one continuous system (``cruisefmu.flight.continuous``,
RK4 at 2 ms with its events located: its own error below 1e-10 here). The reference
starts from the run's own initial values (the trim it wrote) and the autopilot's
parameters of the scenario, with the scenario's reference steps. The table and its text:
``accuracy_markdown``; benchmarks/model_exchange.py writes them into docs/master.md and
tests/test_exchange_doc.py checks their numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .reference import closed_loop_of, timed_run

ME = "model-exchange"
SIGNALS = {
    "airframe.airspeed_mps": ("V", "m/s", 1.0, "airspeed_mps"),
    "airframe.flight_path_rad": ("γ", "deg", math.degrees(1.0), "flight_path_rad"),
    "airframe.theta_rad": ("θ", "deg", math.degrees(1.0), "theta_rad"),
    "engine.throttle_position_norm": ("throttle position", "", 1.0, "throttle_position_norm"),
}
"""Compared: label, reported unit, factor to it, the reference's name."""
REFERENCE_STEP_S = 2e-3


@dataclass(frozen=True)
class Row:
    """One run: ``method`` with ``tolerance`` (model-exchange's rtol = atol) or None;
    ``errors``: signal -> largest |run - reference| at the communication points (reported
    units); ``report``: the algorithm's; ``wall_time_s``: the run's."""

    method: str
    tolerance: float | None
    errors: dict
    report: dict
    wall_time_s: float

    @property
    def label(self) -> str:
        if self.method == ME:
            return f"model-exchange, rtol = atol = {self.tolerance:g}"
        return f"{self.method}, h = {self.report.get('step_s', 0.0):g} s"


def run(scenario, method: str, options=None) -> tuple:
    """The scenario through the master with ``method`` and ``options``: the Result (every
    compared signal recorded) and the wall time (FMU files to the samples in memory)."""
    return timed_run(scenario, method, options, SIGNALS, "exchange")


def reference(result) -> dict:
    """The closed loop of ``result``'s run as one continuous system, from its initial values,
    sampled at its communication points."""
    alg = result.system.scenario.algorithm
    return closed_loop_of(
        result.system,
        result.state.start_values,
        alg.stop_time_s - alg.start_time_s,
        REFERENCE_STEP_S,
        round(alg.step_s / REFERENCE_STEP_S),
    )


def accuracy(scenario, tolerances=(1e-4, 1e-6, 1e-8, 1e-10)) -> list[Row]:
    """model-exchange at each tolerance, then the scenario's own method (Gauss-Seidel),
    against the continuous reference of the first run."""
    ref = None
    rows = []
    for method, tol in [(ME, t) for t in tolerances] + [("gauss-seidel", None)]:
        result, wall = run(scenario, method, {"rtol": tol, "atol": tol} if tol else None)
        ref = ref if ref is not None else reference(result)
        errors = {
            name: float(np.max(np.abs(result[name] - ref[key]))) * factor
            for name, (_, _, factor, key) in SIGNALS.items()
        }
        report = {**result.algorithm_report, "step_s": scenario.algorithm.step_s}
        rows.append(Row(method, tol, errors, report, wall))
    return rows


def _e(value: float) -> str:
    return f"{value:.2e}".replace("e-0", "e-").replace("e+00", "")


def accuracy_markdown(rows: list[Row], duration_s: float, walls=None) -> str:
    """The table of docs/master.md with the ratios it shows; ``walls``: {label: wall time s}
    (a column when given: they are the machine's)."""
    heads = [f"{label} ({unit})" if unit else label for label, unit, _, _ in SIGNALS.values()]
    lines = [
        "| run | "
        + " | ".join(heads)
        + " | right-hand sides | solver steps |"
        + (" wall (s) |" if walls else ""),
        "|---" * (len(heads) + 3 + bool(walls)) + "|",
    ]
    for r in rows:
        me = r.method == ME
        cells = [
            r.label,
            *(_e(r.errors[n]) for n in SIGNALS),
            str(r.report["rhs_evaluations"]) if me else "-",
            str(r.report["solver_steps"]) if me else "-",
        ]
        if walls:
            cells.append(f"{walls[r.label]:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    gs = rows[-1]
    default = next(r for r in rows if r.method == ME and r.tolerance == 1e-6)
    ratios = ", ".join(
        f"{gs.errors[n] / default.errors[n]:.0f} x in {label}"
        for n, (label, _, _, _) in SIGNALS.items()
    )
    tight = next(r for r in rows if r.method == ME and r.tolerance == 1e-8)
    return (
        "\n".join(
            [
                f"Against the continuous closed loop (`cruisefmu.flight.continuous`, RK4 at "
                f"{REFERENCE_STEP_S * 1e3:g} ms with its events located) over {duration_s:g} s, "
                "at the communication points:",
                "",
                *lines,
                "",
                "At the default tolerances (rtol = atol = 1e-6) model-exchange is more accurate "
                f"than {gs.label} by {ratios}; at 1e-8 its errors are "
                f"{_e(tight.errors['airframe.airspeed_mps'])} m/s in V and "
                f"{_e(tight.errors['airframe.flight_path_rad'])} deg in γ. Its error falls "
                "with the tolerance, Gauss-Seidel's only with the step (first order, above).",
            ]
        )
        + "\n"
    )
