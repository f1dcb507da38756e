"""cruisefmu.flight.continuous: the closed loop as one continuous system (the monolithic
reference of Model Exchange), checked against itself (fourth order in its step) and against
the sampled closed loop of cruisefmu.flight.monolithic, which tends to it at first order in
the communication step as the zero-order holds vanish."""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from cruisefmu.flight import continuous
from cruisefmu.flight.monolithic import simulate_closed_loop
from cruisefmu.flight.plant import Aircraft
from cruisefmu.flight.trim import trim

DESIGN = Path(__file__).resolve().parents[1] / "scenarios" / "designs" / "autopilot_complex.toml"


def speed_step(t: float) -> float:
    return 58.0 if t >= 1.0 - 1e-9 else 54.0


@pytest.fixture(scope="module")
def case():
    point = trim(Aircraft.with_engine("complex"), 54.0, 2438.0)
    autopilot = continuous.trimmed_autopilot(tomllib.loads(DESIGN.read_text())["parameters"], point)
    return point, autopilot


def run(case, step_s: float, duration_s: float = 6.0) -> dict:
    point, autopilot = case
    return continuous.simulate("complex", point, autopilot, speed_step, lambda t: 0.0,
                               changes=(1.0,), duration_s=duration_s, step_s=step_s,
                               record_every=int(round(0.01 / step_s)))


def test_the_continuous_closed_loop_converges_at_fourth_order_in_its_step(case):
    coarse, fine, finer = (run(case, h) for h in (5e-3, 2.5e-3, 1.25e-3))
    errors = [np.abs(a["airspeed_mps"] - b["airspeed_mps"]).max() for a, b in
              ((coarse, finer), (fine, finer))]
    assert errors[1] < 1e-9                                      # m/s, at 2.5 ms
    assert 3.0 < math.log2(errors[0] / errors[1]) < 5.0          # RK4, events located exactly
    assert fine["events"] >= 2                                   # the throttle's rate limit
    assert fine["airspeed_mps"][-1] - 54.0 > 3.5                 # the step happened


def test_the_sampled_closed_loop_tends_to_it_at_first_order_in_the_communication_step(case):
    point, autopilot = case
    reference = run(case, 2e-3)
    errors = []
    for h in (0.01, 0.005, 0.0025):
        sampled = simulate_closed_loop("complex", point, autopilot, speed_step, lambda t: 0.0,
                                       duration_s=6.0, comm_step_s=h, airframe_step_s=h,
                                       engine_step_s=h)
        errors.append(np.abs(sampled["airspeed_mps"][::int(round(0.01 / h))]
                             - reference["airspeed_mps"]).max())
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert all(0.9 < q < 1.1 for q in orders), (errors, orders)
    assert errors[-1] < 5e-3                                     # m/s at 2.5 ms
