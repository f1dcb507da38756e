"""The model-side interface and the Model Exchange calls in process
(components/slaves/continuous.py, model_exchange.py; components/actuators.py, autopilot.py):
modes chosen at a point are the clips bit for bit, the declared dependencies cover every
sensitivity, Co-Simulation's zero-order hold is the exact solution of the continuous
compensator, the anti-windup switch, nominals that change at an event, and an FMU state
checked field by field (issue 31) in process and through the binary."""
from __future__ import annotations

import json
import math
import random
import re

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from cruisefmu_components import actuators
from cruisefmu_components import airframe as af
from cruisefmu_components.autopilot import Compensator
from cruisefmu_components.integrator import advance
from cruisefmu_components.slaves.airframe import Airframe
from cruisefmu_components.slaves.autopilot import Autopilot
from cruisefmu_components.slaves.base import CallError, InputError
from cruisefmu_components.slaves.engine_complex import EngineComplex
from cruisefmu_components.slaves.engine_simple import EngineSimple
from helpers.conformance import CALLBACKS, LOG

SLAVES = (EngineSimple, EngineComplex, Airframe, Autopilot)
ACTUATORS = (actuators.ELEVATOR, actuators.AILERON, actuators.RUDDER)


def _vr(slave, name: str) -> int:
    return next(vr for vr, v in slave.vars.items() if v.name == name)


def _set(slave, **values) -> None:
    slave.set_real([_vr(slave, n) for n in values], [float(v) for v in values.values()])


def running(cls, interface: str = "modelExchange", **start):
    """A slave of ``cls`` after its initialization (continuousTimeMode in Model Exchange)."""
    s = cls(instance_name="s", fmu_type=interface)
    s.setup_experiment(0.0, None, None)
    s.enter_initialization_mode()
    _set(s, **start)
    s.exit_initialization_mode()
    if interface == "modelExchange":
        s.new_discrete_states()
        s.enter_continuous_time_mode()
    return s


# --------------------------------------------------------------------------- modes and clips
def test_modes_chosen_at_a_point_give_the_clips_derivatives_bit_for_bit():
    rng = random.Random(28)
    for _ in range(2000):
        positions = [rng.uniform(-0.6, 0.6) for _ in ACTUATORS]
        commands = [rng.choice((rng.uniform(-1.0, 1.0), rng.uniform(-0.05, 0.05)))
                    for _ in ACTUATORS]
        modes = actuators.modes(ACTUATORS, positions, commands)
        assert actuators.rates(ACTUATORS, positions, commands, modes) == \
            actuators.rates(ACTUATORS, positions, commands)
        for (held, limited), z in zip(modes, [actuators.indicators(ACTUATORS, positions, commands,
                                                                   modes)[i:i + 4]
                                              for i in range(0, 12, 4)]):
            assert (held < 0) == (z[0] < 0) and (held > 0) == (z[1] > 0)    # the signs are modes
            assert (limited > 0) == (z[2] > 0) and (limited < 0) == (z[3] < 0)
    x = af.state_from_flight(54.0, 0.05, 0.02, 2438.0) + [0.5, -0.1, 0.0]
    for commands in ((0.6, 0.0, 0.0), (-0.02, 0.3, -0.6), (0.0, 0.0, 0.0)):
        modes = actuators.modes(ACTUATORS, x[12:], commands)
        assert af.derivatives_list(x, 120.0, commands, af.AirframeParams(), ACTUATORS, modes) == \
            af.derivatives_list(x, 120.0, commands, af.AirframeParams(), ACTUATORS)


def test_the_autopilots_commands_in_their_chosen_modes_are_the_clipped_ones():
    for airspeed in (30.0, 52.0, 54.0, 80.0):
        cs = running(Autopilot, "coSimulation", airspeed_mps=airspeed)
        me = running(Autopilot, airspeed_mps=airspeed)
        names = ["elevator_cmd_rad", "throttle_cmd_norm", "aileron_cmd_rad", "rudder_cmd_rad"]
        vrs = [_vr(cs, n) for n in names]
        assert me.get_real(vrs) == cs.get_real(vrs)


# --------------------------------------------------------------------------- structure
def _generic(cls):
    """A slave at a point where every declared dependency is active and no mode switches."""
    if cls is Airframe:
        return running(cls, airspeed_start_mps=50.0, alpha_start_rad=0.06, beta_start_rad=0.02,
                       theta_start_rad=0.04, phi_start_rad=0.1, psi_start_rad=0.3,
                       elevator_start_rad=-0.05, aileron_start_rad=0.01, rudder_start_rad=0.02,
                       thrust_N=150.0, elevator_cmd_rad=-0.04, aileron_cmd_rad=0.015,
                       rudder_cmd_rad=0.025)
    if cls is Autopilot:
        s = running(cls, airspeed_mps=53.0, alpha_rad=0.03, q_radps=0.01, theta_rad=0.04,
                    flight_path_rad=0.01, phi_rad=0.05, p_radps=0.02, r_radps=0.01, beta_rad=0.01,
                    k_elevator_airspeed=0.01, k_elevator_alpha=0.5, k_elevator_q=0.1,
                    k_elevator_theta=0.2, k_throttle_airspeed=0.01, k_throttle_alpha=0.01,
                    k_throttle_q=0.01, k_throttle_theta=0.01, k_rudder_beta=0.1)
        s.set_continuous_states([1e-3, 2e-3, 3e-3])
        return s
    return running(cls, throttle_start_norm=0.45, throttle_norm=0.5)


@pytest.mark.parametrize("cls", SLAVES, ids=lambda c: c.__name__)
def test_the_declared_dependencies_cover_every_sensitivity_of_the_derivatives_and_outputs(cls):
    s = _generic(cls)
    names = [st.name for st in s.states]
    inputs = [v.name for v in s.vars.values() if v.causality.name == "input"]
    outputs = [v.name for v in s.vars.values() if v.causality.name == "output"]
    out_vrs = [_vr(s, n) for n in outputs]
    declared = s.derivative_dependencies()
    feed = s.dependencies()
    x0, dx0, y0 = s.state_vector()[:], s.derivatives(s.modes), s.get_real(out_vrs)
    for known in names + inputs:
        if known in names:
            x = x0[:]
            i = names.index(known)
            x[i] += 1e-4 * max(1.0, abs(x[i]))
            s.set_continuous_states(x)
        else:
            value = s.__dict__[known]
            _set(s, **{known: value + 1e-4 * max(1.0, abs(value))})
        dx, y = s.derivatives(s.modes), s.get_real(out_vrs)
        for state, a, b in zip(names, dx0, dx):
            assert a == b or known in declared[state], (state, known)
        for output, a, b in zip(outputs, y0, y):
            assert a == b or known in feed[output] + s.state_dependencies.get(output, ()), \
                (output, known)
        s.set_continuous_states(x0)
        if known in inputs:
            _set(s, **{known: value})


# --------------------------------------------------------------------------- the compensator
@pytest.mark.parametrize("tf", [((-1.3862, -1.4273, -0.8773), (1.0, 10.0, 0.0)),
                                ((2.652, 13.81), (1.0, 8.0))])
def test_cosimulations_zero_order_hold_is_the_exact_solution_of_the_continuous_compensator(tf):
    """Co-Simulation advances x by Phi x + Gamma e (exact for e held over h); Model
    Exchange integrates dx/dt = A x + B e: over one step with e held they agree."""
    held, continuous = Compensator(*tf), Compensator(*tf)
    held.x = continuous.x = [0.02, -0.01][:len(held.x)]
    held.advance(0.3, 0.05)

    def f(t, x):
        continuous.x = x
        return continuous.derivative(0.3)

    x = advance(f, 0.0, list(continuous.x), 0.05, 1e-4)
    assert x == pytest.approx(held.x, rel=1e-12, abs=1e-15)


def test_anti_windup_freezes_an_integrating_compensator_only_while_it_would_wind_further():
    """Tf_gamma = 1/s: the state is the elevator offset; 0.5 rad is beyond the 0.436 rad limit.
    A positive flight-path error drives it further: frozen, dx/dt = 0 (as Co-Simulation keeps
    the state); a negative one brings it back: the windup indicator crosses zero, and at the
    event it integrates again."""
    coefficients = dict(gamma_num_2=0.0, gamma_num_1=0.0, gamma_num_0=1.0, gamma_den_2=0.0,
                        gamma_den_1=1.0, gamma_den_0=0.0)
    s = running(Autopilot, **coefficients, flight_path_ref_rad=0.1)   # continuousTimeMode
    s.set_continuous_states([0.5, 0.0, 0.0])
    s.enter_event_mode()
    s.new_discrete_states()
    assert s.modes == (1, 0, 1, 0)                        # above the limit, frozen
    s.enter_continuous_time_mode()
    assert s.get_derivatives(3)[0] == 0.0
    z = s.get_event_indicators(6)
    assert z[2] == pytest.approx(0.1)                     # C dx/dt if it integrated: winding
    _set(s, flight_path_ref_rad=-0.1)
    assert s.get_event_indicators(6)[2] == pytest.approx(-0.1)   # crossed: unwinding
    s.enter_event_mode()
    s.new_discrete_states()
    assert s.modes == (1, 0, 0, 0)
    s.enter_continuous_time_mode()
    assert s.get_derivatives(3)[0] == pytest.approx(-0.1)
    for ref, kept in ((0.1, True), (-0.1, False)):        # Co-Simulation's decision, per step
        cs = running(Autopilot, "coSimulation", **coefficients, flight_path_ref_rad=ref)
        cs._gamma.x = [0.5]
        cs.do_step(0.0, 0.01)
        assert (cs._gamma.x == [0.5]) == kept


def test_a_coefficient_changed_at_an_event_changes_the_nominals_and_the_fmu_says_so():
    s = running(Autopilot)
    before = s.get_nominals_of_continuous_states(3)
    s.enter_event_mode()
    _set(s, gamma_num_1=-5.0)
    assert s.new_discrete_states()[2] is True             # nominalsOfContinuousStatesChanged
    assert s.get_nominals_of_continuous_states(3) != before
    assert s.new_discrete_states()[2] is False


# --------------------------------------------------------------------------- FMU state (issue 31)
BAD_FIELDS = [  # (change of the JSON state, what the one message names)
    (lambda st: st["fmi"].update(time=float("nan")), "fmi.time=nan (expected a finite time in s)"),
    (lambda st: st["fmi"].update(time=float("inf")), "fmi.time=inf (expected a finite time in s)"),
    (lambda st: st["fmi"].update(time=-1.0), "fmi.time=-1.0 (before start_time=0.0 s)"),
    (lambda st: st["fmi"].update(time=[]), "fmi.time=[] (expected a finite time in s)"),
    (lambda st: st.update(running="xxx"), "running='xxx' (expected True in state "),
    (lambda st: st["fmi"].update(state="flying"), "fmi.state='flying' (expected one of "),
    (lambda st: st["fmi"].update(start_time=None), "fmi.start_time=None"),
    (lambda st: st["fmi"].update(stop_time=-5.0), "fmi.stop_time=-5.0 (expected null or a finite"),
    (lambda st: st["fmi"].update(interface="coSimulation"), "fmi.interface='coSimulation' (this "
                                                            "instance is modelExchange)"),
    (lambda st: st["fmi"].update(discarded=3), "fmi.discarded=3 (expected a text)"),
    (lambda st: st["fmi"].update(failed="boom"), "fmi.failed='boom' (a text exactly in state error)"),
    (lambda st: st.update(terminated=1.5), "terminated=1.5 (expected a text or null)"),
    (lambda st: st.update(modes=[[0, 2]]), "modes=[[0, 2]] (expected one pair of -1, 0 or 1"),
    (lambda st: st.update(internal={"throttle": "full"}), "internal={'throttle': 'full'}"),
    (lambda st: st["variables"].update(airspeed_mps=float("nan")), "airspeed_mps=nan in the state "
                                                                   "is not a finite number"),
    (lambda st: st["variables"].update(throttle_start_norm=2.0), "throttle_start_norm=2.0 is "
                                                                 "outside its range [0, 1]"),
    (lambda st: st.pop("modes"), "not an FMU state of EngineSimple (expected the keys"),
]


@pytest.mark.parametrize("change, message", BAD_FIELDS)
def test_a_bad_field_of_an_fmu_state_is_refused_with_one_message_and_changes_nothing(change,
                                                                                      message):
    s = running(EngineSimple, throttle_norm=0.7)
    s.set_time(0.5)
    state = json.loads(s._fmu_state_to_bytes(s._get_fmu_state()))
    change(state)
    data = json.dumps(state).encode()
    before = s._get_fmu_state()
    for attempt in (lambda: s._fmu_state_from_bytes(data), lambda: s._set_fmu_state(state)):
        with pytest.raises((CallError, InputError), match=re.escape(message)):
            attempt()
        assert s._get_fmu_state() == before and s.fmi_state == "continuousTimeMode"
    s._set_fmu_state(s._fmu_state_from_bytes(s._fmu_state_to_bytes(before)))   # a good one works
    assert s._get_fmu_state() == before


def test_through_the_binary_a_bad_serialized_state_is_one_error_and_the_instance_lives_on(fmu_dir,
                                                                                          tmp_path):
    from fmpy import extract
    folder = extract(str(fmu_dir / "EngineSimple.fmu"), str(tmp_path / "e"))
    md = read_model_description(str(fmu_dir / "EngineSimple.fmu"))
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier="EngineSimple",
                  instanceName="binary")
    s.instantiate(callbacks=CALLBACKS, loggingOn=True)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.1)
    state = json.loads(s.serializeFMUstate(s.getFMUstate()))
    state["fmi"]["time"] = float("nan")
    del LOG[:]
    with pytest.raises(FMICallException) as exc:
        s.deSerializeFMUstate(json.dumps(state).encode())
    assert exc.value.status == 3
    (message,) = [m for status, _, m in LOG if status == 3]
    assert message == ("binary: fmi2DeSerializeFMUstate: CallError: not an FMU state of "
                       "EngineSimple: fmi.time=nan (expected a finite time in s)")
    s.doStep(0.1, 0.1)                                      # unchanged, still stepping
    assert math.isfinite(s.getReal([_vr(EngineSimple(instance_name="x"), "thrust_N")])[0])
    s.terminate()
    s.freeInstance()
