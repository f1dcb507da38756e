"""Today's FMUs and engine models give the outputs they gave when the FMUs imported
numpy (main at 9cb2642, tests/data/outputs_9cb2642.json, written by
tests/helpers/reference_outputs.py from a checkout of that commit) to 1e-12 relative
(the closed loops 1e-11).

The simple engine and the airframe are the same bits. The complex engine's shipped fits
(components/data) are computed in Python floats now, as are the fits for parameters off
the shipped table and the autopilot's discretization, where 9cb2642 had numpy's (whose
last digits depend on the CPU): that moves them by rounding only (4e-14 relative for the
default complex engine)."""
from __future__ import annotations

import json
import math
from pathlib import Path


from helpers import reference_outputs

RECORD = json.loads((Path(__file__).with_name("data") / "outputs_9cb2642.json").read_text())
RELATIVE = 1e-12
# A closed loop carries the complex engine's fit rounding (2e-14 in thrust) through 1000
# steps of feedback: 3e-12 of airframe.q_radps where it crosses zero (measured against
# 1e-9 of its peak, largest_relative_difference)
CLOSED_LOOP_RELATIVE = 1e-11


def largest_relative_difference(new: list, old: list) -> float:
    """max |new - old| / |old| over the samples; a sample whose |old| is below 1e-9 of the
    signal's peak is measured against that floor (a signal through zero)."""
    assert len(new) == len(old)
    floor = 1e-9 * max((abs(v) for v in old), default=0.0)
    worst = 0.0
    for a, b in zip(new, old):
        if a != b:
            scale = max(abs(b), floor)
            worst = max(worst, abs(a - b) / scale if scale > 0.0 else math.inf)
    return worst


def _compare(new: dict, old: dict) -> dict:
    assert new.keys() == old.keys()
    worst = {}
    for run in old:
        # every variable of the record; a run now also records its references (issue 18)
        assert new[run].keys() >= old[run].keys(), run
        worst[run] = max((largest_relative_difference(new[run][v], old[run][v]), v)
                         for v in old[run])
    return worst


def test_the_engine_models_give_the_outputs_of_9cb2642_over_a_grid():
    """Thrust, power available and efficiency of each engine model (defaults, parameters
    off the shipped table, a coarse altitude grid, a power scale) at 725 points of
    airspeed 0..95 m/s and altitude -2..11 km."""
    worst = _compare(reference_outputs.engine_models(), RECORD["engines"])
    print(worst)
    assert all(w <= RELATIVE for w, _ in worst.values()), worst
    assert worst["simple"][0] == 0.0   # no Python-float change in it: the same bits


def test_the_fmus_give_the_outputs_of_9cb2642(fmu_dir):
    """Each FMU alone on changing inputs, and two closed loops (velocity step with the
    complex engine, flight-path step with the simple one) for 10 s, with the autopilot
    design the record was made with."""
    worst = _compare(reference_outputs.fmu_runs(fmu_dir, RECORD["autopilot"]), RECORD["fmus"])
    print(worst)
    for run, (w, _) in worst.items():
        assert w <= (CLOSED_LOOP_RELATIVE if " with " in run else RELATIVE), (run, worst)
    for run in ("EngineSimple", "Airframe"):
        assert worst[run][0] == 0.0, run   # no Python-float change in these: the same bits
