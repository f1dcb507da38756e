"""Fixed-step RK4: fourth-order convergence and the step splitting of ``advance``."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cruisefmu_components import airframe as af
from cruisefmu_components.integrator import advance, rk4_step
from cruisefmu.flight.plant import Aircraft
from cruisefmu.flight.trim import trim


def observed_order(error_h: float, error_half_h: float) -> float:
    return math.log2(error_h / error_half_h)


def test_rk4_is_fourth_order_on_harmonic_oscillator():
    """x'' = -x from (1, 0): exact solution (cos t, -sin t); halving h divides the error by 16."""
    def f(t, x):
        return np.array([x[1], -x[0]])

    t_end = 10.0
    exact = np.array([math.cos(t_end), -math.sin(t_end)])
    errors = [np.linalg.norm(advance(f, 0.0, np.array([1.0, 0.0]), t_end, h) - exact)
              for h in (0.1, 0.05, 0.025)]
    for coarse, fine in zip(errors, errors[1:]):
        assert 3.8 < observed_order(coarse, fine) < 4.2


def test_rk4_is_fourth_order_on_forced_linear_ode():
    """dx/dt = -x + sin t, x(0) = 1: x = 1.5 e^-t + (sin t - cos t)/2 (non-autonomous)."""
    def f(t, x):
        return -x + math.sin(t)

    t_end = 5.0
    exact = 1.5 * math.exp(-t_end) + 0.5 * (math.sin(t_end) - math.cos(t_end))
    errors = [abs(float(advance(f, 0.0, np.array(1.0), t_end, h)) - exact) for h in (0.2, 0.1, 0.05)]
    for coarse, fine in zip(errors, errors[1:]):
        assert 3.8 < observed_order(coarse, fine) < 4.2


def test_rk4_is_fourth_order_on_the_airframe():
    """Perturbed 6-DOF flight over 4 s against a reference with a 16x smaller step."""
    aircraft = Aircraft.with_engine("simple")
    point = trim(aircraft, 54.0, 2438.0)
    u = point.inputs()
    x0 = point.state().copy()
    x0[af.V] += 1.0
    x0[af.W] += 1.5
    x0[af.P] += 0.1
    x0[af.Q] += 0.05

    def f(t, x):
        return aircraft.update(t, x, u)

    t_end = 4.0
    reference = advance(f, 0.0, x0, t_end, 0.02 / 16)
    scale = np.array([1, 1, 1, 0.1, 0.1, 0.1, 0.01, 0.01, 0.01, 1, 1, 1])  # m/s, rad/s, rad, m
    errors = [np.max(np.abs(advance(f, 0.0, x0, t_end, h) - reference) / scale) for h in (0.02, 0.01)]
    assert 3.8 < observed_order(*errors) < 4.2


def test_rk4_step_is_exact_for_quartic_in_time():
    """One RK4 step integrates dx/dt = t^3 exactly (Simpson's rule)."""
    x = rk4_step(lambda t, x: np.array([t ** 3]), 1.0, np.array([0.0]), 0.5)
    assert x[0] == pytest.approx((1.5 ** 4 - 1.0) / 4, rel=1e-15)


@settings(max_examples=200, deadline=None)
@given(duration=st.floats(1e-6, 10.0), max_step=st.floats(0.01, 1.0))
def test_advance_splits_duration_into_equal_steps_no_longer_than_max_step(duration, max_step):
    """n = ceil(duration / max_step) equal steps that add up to the duration."""
    times = []

    def f(t, x):
        times.append(t)
        return np.ones(1)

    x = advance(f, 2.0, np.zeros(1), duration, max_step)
    steps = len(times) // 4
    assert len(times) == 4 * steps
    starts = np.array(times[::4])
    assert steps == max(1, math.ceil(duration / max_step - 1e-9))
    h = duration / steps
    assert h <= max_step * (1 + 1e-9)
    assert np.allclose(np.diff(np.append(starts, 2.0 + duration)), h, rtol=1e-9, atol=1e-12)
    assert starts[0] == 2.0
    assert x[0] == pytest.approx(duration, rel=1e-12)


def test_advance_exact_multiple_does_not_add_a_step():
    """1.0 s with max_step 0.1 is 10 steps, 0.3 s is 3 (no extra step from rounding)."""
    for duration, expected in ((1.0, 10), (0.3, 3), (0.7, 7), (1.1, 11)):
        calls = []
        advance(lambda t, x: calls.append(t) or x, 0.0, np.zeros(1), duration, 0.1)
        assert len(calls) == 4 * expected


@pytest.mark.parametrize("duration", [0.0, -1.0])
def test_advance_with_no_duration_returns_the_state(duration):
    x0 = np.array([1.0, 2.0])
    assert advance(lambda t, x: x, 0.0, x0, duration, 0.1) is x0


def test_list_rk4_equals_array_rk4_bit_for_bit_on_the_airframe():
    """The FMU's path (lists of floats) computes exactly what the tool's numpy path does."""
    from cruisefmu_components import actuators
    from cruisefmu.flight import arrays
    acts = (actuators.ELEVATOR, actuators.AILERON, actuators.RUDDER)
    params = af.AirframeParams()
    point = trim(Aircraft.with_engine("simple"), 54.0, 2438.0)
    x0 = np.concatenate([point.state(), [point.elevator_rad, 0.0, 0.0]])
    x0[af.Q] += 0.05
    commands = (point.elevator_rad - 0.02, 0.01, -0.01)
    as_array = advance(lambda t, x: arrays.derivatives_with_actuators(x, point.thrust_N, commands,
                                                                      params, acts), 0.0, x0, 1.0, 0.01)
    as_list = advance(lambda t, x: af.derivatives_list(x, point.thrust_N, commands, params, acts),
                      0.0, x0.tolist(), 1.0, 0.01)
    assert isinstance(as_list, list) and all(type(v) is float for v in as_list)
    assert as_list == as_array.tolist()
