"""The autopilot's output limits and anti-windup (components.autopilot)."""
import math
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cruisefmu_components import actuators
from cruisefmu_components.autopilot import (AutopilotParams, Compensator, Measurements,
                                  advance_compensators, commands, unlimited_commands)

P = AutopilotParams(airspeed_trim_mps=54.0, alpha_trim_rad=0.0145, theta_trim_rad=0.0145,
                    elevator_trim_rad=-0.0564, throttle_trim_norm=0.497,
                    k_elevator_airspeed=0.01, k_elevator_alpha=1.3, k_elevator_q=-0.15,
                    k_elevator_theta=-1.6, k_throttle_airspeed=0.003)


def _m(airspeed=54.0, gamma=0.0):
    return Measurements(airspeed, 0.0145, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0145 + gamma, gamma)


def test_default_limits_are_the_actuators_ranges():
    p = AutopilotParams()
    assert (p.throttle_cmd_min_norm, p.throttle_cmd_max_norm) == (0.0, 1.0)
    assert (p.elevator_cmd_min_rad, p.elevator_cmd_max_rad) == (
        actuators.ELEVATOR.position_min, actuators.ELEVATOR.position_max)


@settings(max_examples=200, deadline=None)
@given(v=st.floats(20.0, 90.0), v_ref=st.floats(20.0, 90.0), g_ref=st.floats(-0.5, 0.5),
       ve=st.floats(-5.0, 5.0), vt=st.floats(-50.0, 50.0))
def test_commands_stay_within_the_limits_and_equal_the_law_inside_them(v, v_ref, g_ref, ve, vt):
    m = _m(v)
    e, t, _, _ = commands(P, m, v_ref, g_ref, ve, vt)
    raw_e, raw_t = unlimited_commands(P, m, v_ref, g_ref, ve, vt)
    assert 0.0 <= t <= 1.0
    assert P.elevator_cmd_min_rad <= e <= P.elevator_cmd_max_rad
    assert t == min(max(raw_t, 0.0), 1.0) and e == min(max(raw_e, P.elevator_cmd_min_rad),
                                                        P.elevator_cmd_max_rad)


def test_only_a_compensator_with_a_pole_at_zero_counts_as_integrating():
    assert Compensator(*P.gamma_tf).integrating          # s (s + 10)
    assert not Compensator(*P.speed_tf).integrating      # s + 8


def _run(p, n, gamma_error):
    gamma, speed = Compensator(*p.gamma_tf), Compensator(*p.speed_tf)
    m = _m(gamma=0.0)
    for _ in range(n):
        advance_compensators(p, m, 54.0, gamma_error, gamma, speed, 0.01)
    return gamma, speed, m


def test_integrator_holds_while_its_command_is_clipped_and_the_error_pushes_further():
    """A 10 deg flight-path error drives the elevator to its limit. Without the limit the
    integrator winds the unlimited command far beyond it; with it the command settles on
    the limit (the state only moves where it brings the command back towards the range)."""
    error = math.radians(10)
    wide = replace(P, elevator_cmd_min_rad=-10.0, elevator_cmd_max_rad=10.0)

    def raw(p, n):
        gamma, _, m = _run(p, n, error)
        return unlimited_commands(P, m, 54.0, error, gamma.output(error), 0.0)[0], gamma

    lo = P.elevator_cmd_min_rad
    assert raw(wide, 1000)[0] < lo - 0.1                      # unlimited: winds up
    for n in (300, 1000):
        value, _ = raw(P, n)
        assert lo - 1e-4 < value < lo + 1e-3, n                  # limited: held at the limit
    # once the error reverses, the command leaves the limit at once
    _, g_lim = raw(P, 1000)
    m = _m()
    assert unlimited_commands(P, m, 54.0, -error, g_lim.output(-error), 0.0)[0] > lo + 0.1
    _, g_wound = raw(wide, 1000)
    assert unlimited_commands(P, m, 54.0, -error, g_wound.output(-error), 0.0)[0] < \
        unlimited_commands(P, m, 54.0, -error, g_lim.output(-error), 0.0)[0]


def test_compensators_advance_as_before_inside_the_limits():
    error = math.radians(0.01)
    gamma, speed, _ = _run(P, 50, error)
    free_g, free_s = Compensator(*P.gamma_tf), Compensator(*P.speed_tf)
    for _ in range(50):
        free_g.advance(error, 0.01)
        free_s.advance(0.0, 0.01)
    assert gamma.x == pytest.approx(free_g.x, rel=1e-15, abs=0)
    assert speed.x == free_s.x
