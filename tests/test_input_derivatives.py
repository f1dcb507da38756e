"""The FMUs' input interpolation (issue 30; components/slaves/interpolation.py): the
derivatives fmi2SetRealInputDerivatives gives are integrated inside the step as the
polynomial u + u' s + u'' s^2 / 2, for that step only; they are part of the FMU state; the
model description says canInterpolateInputs where the FMU does it. In process; the same
calls through the C runtime, fmpy and a C host: test_conformance.py
(``case_input_derivatives``). What the master gives them: test_extrapolation.py."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import pytest

from cruisefmu_components.slaves.airframe import Airframe
from cruisefmu_components.slaves.autopilot import Autopilot
from cruisefmu_components.slaves.base import CallError
from cruisefmu_components.slaves.engine_simple import EngineSimple
from cruisefmu_components.slaves.fmi_states import StateError

TAU_S = 0.1  # the throttle actuator's default time constant (components.actuators.THROTTLE)


def _vr(slave, name: str) -> int:
    return next(vr for vr, v in slave.vars.items() if v.name == name)


def _started(cls, interface: str = "coSimulation", **parameters):
    s = cls(instance_name="s", fmu_type=interface)
    if parameters:
        s.set_real([_vr(s, n) for n in parameters], [float(v) for v in parameters.values()])
    s.setup_experiment(0.0, None, None)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    return s


def _get(slave, *names) -> list:
    return slave.get_real([_vr(slave, n) for n in names])


def _derive(slave, name: str, first: float, second: float = 0.0) -> None:
    vr = _vr(slave, name)
    slave.set_real_input_derivatives([vr, vr], [1, 2], [first, second])


def test_a_quadratic_throttle_command_given_by_its_derivatives_is_integrated_as_the_closed_form():
    """The throttle actuator is linear in its command, x' = (u - x) / tau: with u = c0 + c1 s
    + c2 s^2 the step ends at the closed-form solution (RK4 at 1 ms: within 1e-12), where
    the held command is 1e-2 off."""
    s = _started(EngineSimple, integration_step_s=1e-3)
    x0 = _get(s, "throttle_position_norm")[0]
    u0, d1, d2, h = 0.55, 0.3, 0.8, 0.2
    s.set_real([_vr(s, "throttle_norm")], [u0])
    _derive(s, "throttle_norm", d1, d2)
    assert s.do_step(0.0, h)
    c1, c2 = d1, 0.5 * d2

    def particular(t):
        return u0 + c1 * t + c2 * t * t - TAU_S * (c1 + 2.0 * c2 * t) + 2.0 * TAU_S**2 * c2

    exact = particular(h) + (x0 - particular(0.0)) * math.exp(-h / TAU_S)
    position, command = _get(s, "throttle_position_norm", "throttle_norm")
    assert position == pytest.approx(exact, abs=1e-12)
    assert command == pytest.approx(u0 + d1 * h + 0.5 * d2 * h * h, abs=1e-15)  # held at its end
    held = _started(EngineSimple, integration_step_s=1e-3)
    held.set_real([_vr(held, "throttle_norm")], [u0])
    held.do_step(0.0, h)
    assert abs(_get(held, "throttle_position_norm")[0] - exact) > 1e-2


def test_one_airframe_step_with_derivatives_is_two_half_steps_of_the_same_polynomials():
    """Thrust and elevator command ramped and curved over 0.1 s: one step given the
    polynomials at its start ends where two half steps end that are each given the same
    polynomials at their own start (the same substep times), within round-off; the held
    inputs end elsewhere."""
    inputs = {"thrust_N": (30.0, 40.0, -100.0), "elevator_cmd_rad": (-0.02, 0.1, 0.5)}
    parameters = {"integration_step_s": 0.005}

    def given(slave, t):  # each input's polynomial from 0, at t: value and derivatives
        for name, (u, d1, d2) in inputs.items():
            slave.set_real([_vr(slave, name)], [u + d1 * t + 0.5 * d2 * t * t])
            _derive(slave, name, d1 + d2 * t, d2)

    one = _started(Airframe, **parameters)
    given(one, 0.0)
    assert one.do_step(0.0, 0.1)
    two = _started(Airframe, **parameters)
    for t in (0.0, 0.05):
        given(two, t)
        assert two.do_step(t, 0.05)
    held = _started(Airframe, **parameters)
    held.set_real([_vr(held, n) for n in inputs], [u for u, _, _ in inputs.values()])
    held.do_step(0.0, 0.1)
    names = ("airspeed_mps", "q_radps", "theta_rad", "elevator_rad")
    a, b, c = (_get(s, *names) for s in (one, two, held))
    assert a == pytest.approx(b, rel=1e-12, abs=1e-14)
    assert max(abs(x - y) for x, y in zip(a, c)) > 1e-4


def test_the_derivatives_apply_to_the_next_step_only():
    """After a step with derivatives the input holds its polynomial's end: a second step
    is the held step from there, bit for bit as an FMU given that value without any."""
    s = _started(EngineSimple)
    _derive(s, "throttle_norm", 0.4, 2.0)
    s.do_step(0.0, 0.1)
    command, = _get(s, "throttle_norm")
    assert command == 0.5 + (0.4 + 0.5 * 2.0 * 0.1) * 0.1
    other = _started(EngineSimple)
    other._set_fmu_state(s._get_fmu_state())
    s.do_step(0.1, 0.1)
    other.do_step(0.1, 0.1)
    assert _get(s, "throttle_norm", "throttle_position_norm") == _get(
        other, "throttle_norm", "throttle_position_norm")
    assert "input_derivatives" not in s._get_fmu_state()


def test_zero_derivatives_are_the_held_step_bit_for_bit():
    a, b = _started(EngineSimple), _started(EngineSimple)
    for s in (a, b):
        s.set_real([_vr(s, "throttle_norm")], [0.9])
    _derive(a, "throttle_norm", 0.0, 0.0)
    a.do_step(0.0, 0.05)
    b.do_step(0.0, 0.05)
    assert _get(a, "throttle_position_norm") == _get(b, "throttle_position_norm")


def test_the_fmu_state_keeps_the_derivatives_set_and_checks_them():
    s = _started(EngineSimple)
    _derive(s, "throttle_norm", 0.4, 2.0)
    state = s._get_fmu_state()
    assert state["input_derivatives"] == {"throttle_norm": [0.4, 2.0]}
    s.do_step(0.0, 0.1)
    first = _get(s, "throttle_norm", "throttle_position_norm")
    s._set_fmu_state(s._fmu_state_from_bytes(s._fmu_state_to_bytes(state)))  # serialized
    s.do_step(0.0, 0.1)
    assert _get(s, "throttle_norm", "throttle_position_norm") == first
    bad = {**state, "input_derivatives": {"thrust_N": [1.0, 0.0]}}
    with pytest.raises(CallError, match=r"^not an FMU state of EngineSimple: input_derivatives="
                                        r"\{'thrust_N': \[1.0, 0.0\]\} \(expected \{input: "):
        s._set_fmu_state(bad)


def test_a_model_exchange_instance_and_a_terminated_one_refuse_the_derivatives():
    me = _started(EngineSimple, "modelExchange")
    with pytest.raises(StateError, match=r"^fmi2SetRealInputDerivatives is not allowed in "
                                         r"state eventMode \(a Co-Simulation function"):
        _derive(me, "throttle_norm", 1.0)
    s = _started(EngineSimple)
    s.terminate()
    with pytest.raises(StateError, match=r"^fmi2SetRealInputDerivatives is not allowed in "
                                         r"state terminated \(allowed in instantiated, "
                                         r"initializationMode, stepComplete;"):
        _derive(s, "throttle_norm", 1.0)


def test_a_call_with_one_bad_triple_sets_none_of_them():
    s = _started(EngineSimple)
    vr = _vr(s, "throttle_norm")
    with pytest.raises(CallError, match=r"^derivative 2 of throttle_norm=inf is not a finite"):
        s.set_real_input_derivatives([vr, vr], [1, 2], [1.0, math.inf])
    assert "input_derivatives" not in s._get_fmu_state()


def test_the_model_descriptions_say_which_fmus_interpolate_their_inputs(fmu_dir):
    """canInterpolateInputs true for the engines and the airframe, false for the autopilot
    (an exact zero-order-hold discretization); no output derivatives; the FMI 3.0 model
    descriptions have no such attribute (FMI 3.0 has no input derivatives)."""
    for model, interpolates in (("EngineSimple", "true"), ("EngineComplex", "true"),
                                ("Airframe", "true"), ("Autopilot", "false")):
        with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as z:
            cs = ET.fromstring(z.read("modelDescription.xml")).find("CoSimulation")
        assert cs.get("canInterpolateInputs") == interpolates, model
        assert cs.get("maxOutputDerivativeOrder", "0") == "0", model
    xml = ET.tostring(Airframe(instance_name="a", fmi_version="3.0").to_xml3(), encoding="unicode")
    assert "canInterpolateInputs" not in xml and not hasattr(Autopilot, "set_real_input_derivatives")
