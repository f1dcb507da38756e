"""The trim's root-finders (cruisefmu.flight.solve) and the throttle search of the trim
initializer on an engine whose thrust is not linear in throttle."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from cruisefmu_components.ports import ENGINE_REQUIRED
from cruisefmu.cosim.records import Port
from cruisefmu.flight.initializer import TrimInitializer
from cruisefmu.flight.solve import bracketed_root, newton
from cruisefmu.flight.trim import TrimError, trim_airframe
from cruisefmu_components import airframe as af


def test_newton_finds_the_intersection_of_a_circle_and_a_parabola_to_rounding():
    """x^2 + y^2 = 4, y = x^2 - 1: x^2 = (1 + sqrt(13)) / 2 (closed form)."""
    sol = newton(lambda z: np.array([z[0] ** 2 + z[1] ** 2 - 4.0, z[1] - z[0] ** 2 + 1.0]),
                 [1.0, 1.0], typical=[1.0, 1.0])
    x2 = (1.0 + math.sqrt(13.0)) / 2.0
    assert sol.converged and sol.residual < 1e-14
    assert sol.x[0] == pytest.approx(math.sqrt(x2), rel=1e-14)
    assert sol.x[1] == pytest.approx(x2 - 1.0, rel=1e-14)


def test_newton_damps_a_step_that_would_overshoot():
    """atan(x) = 0 from x0 = 3: an undamped Newton step diverges (|x| grows each step)."""
    sol = newton(lambda z: np.array([math.atan(z[0])]), [3.0], typical=[1.0])
    assert sol.converged and abs(sol.x[0]) < 1e-12


def test_newton_reports_a_system_without_root():
    """x^2 + 1 = 0: no convergence, and the message says why (no exception)."""
    sol = newton(lambda z: np.array([z[0] ** 2 + 1.0]), [0.5], typical=[1.0])
    assert not sol.converged and sol.residual >= 1.0
    assert "progress" in sol.message or "singular" in sol.message


@pytest.mark.parametrize("f, lo, hi, root", [
    (lambda x: x ** 3 - 2.0, 0.0, 2.0, 2.0 ** (1 / 3)),
    (lambda x: math.tanh(60.0 * (x - 0.3)), 0.0, 1.0, 0.3),         # steep: a step in all but name
    (lambda x: 2.0 - 5.0 * x, 0.0, 1.0, 0.4),                        # decreasing
    (lambda x: (x - 0.7) ** 5, 0.0, 1.0, 0.7),                       # flat at the root
])
def test_bracketed_root_meets_xtol(f, lo, hi, root):
    assert bracketed_root(f, lo, hi, xtol=1e-14) == pytest.approx(root, abs=5e-14)


def test_bracketed_root_needs_few_evaluations_on_a_nearly_linear_function():
    calls = []

    def f(x):
        calls.append(x)
        return 150.0 * x + 3.0 * x * x - 60.0
    x = bracketed_root(f, 0.0, 1.0, xtol=1e-14)
    assert abs(f(x)) < 1e-12 and len(calls) <= 12


def test_bracketed_root_refuses_a_bracket_without_sign_change():
    with pytest.raises(ValueError, match="do not bracket"):
        bracketed_root(lambda x: x * x + 1.0, -1.0, 1.0)


def test_trim_reports_the_angle_of_attack_when_the_speed_is_too_low():
    with pytest.raises(TrimError, match=r"speed 18 m/s is too slow at 2438 m: the angle of attack would be"):
        trim_airframe(af.AirframeParams(), 18.0, 2438.0)


# ------------------------------------------------------------ the initializer's throttle
class _Engine:
    """An engine instance whose thrust is quadratic in throttle (a propeller-like law)."""

    def __init__(self, full_thrust_N: float, idle_thrust_N: float = 0.0):
        self.info = SimpleNamespace(variables=dict.fromkeys(ENGINE_REQUIRED))
        self.full, self.idle, self.values = full_thrust_N, idle_thrust_N, {}
        self.messages = []   # what the FMU logged (the initializer reads its warnings)

    def set(self, name, value):
        self.values[name] = value

    def get(self, name):
        assert name == "thrust_N"
        d = self.values["throttle_norm"]
        return self.idle + (self.full - self.idle) * d * d


class _Airframe:
    info = SimpleNamespace(variables=dict.fromkeys(
        ["airspeed_start_mps", "alpha_start_rad", "theta_start_rad", "altitude_start_m",
         "elevator_start_rad", "elevator_cmd_rad"]))


def _master(engine):
    system = SimpleNamespace(parameters={"airframe": {}}, connected={},
                             scenario=SimpleNamespace(path="bench.toml"))
    return SimpleNamespace(system=system, instances={"airframe": _Airframe(), "engine": engine})


def test_trim_initializer_finds_the_throttle_of_a_nonlinear_engine():
    engine = _Engine(400.0)
    init = TrimInitializer(54.0, 2438.0, autopilot=None)
    values, record = init.start_values(_master(engine))
    needed = trim_airframe(af.AirframeParams(), 54.0, 2438.0).thrust_N
    throttle = values[Port("engine", "throttle_norm")]
    assert throttle == pytest.approx(math.sqrt(needed / 400.0), rel=1e-12)
    assert record["throttle_norm"] == throttle


def test_trim_initializer_names_an_engine_that_cannot_give_the_thrust():
    """Idle thrust above the need: no throttle in 0..1 trims; one line naming the engine."""
    engine = _Engine(400.0, idle_thrust_N=300.0)
    init = TrimInitializer(54.0, 2438.0, autopilot=None)
    with pytest.raises(TrimError, match=r"^bench.toml: TrimInitializer.*engine 'engine' gives 300 N at throttle 0"):
        init.start_values(_master(engine))
