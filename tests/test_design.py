"""Autopilot design: stable loops with margins, the same design from a model or an FMU."""
import math
import tomllib
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from components.autopilot import AutopilotParams
from cruisefmu.studies.design import (Tuning, closed_loop, design, evaluate, longitudinal_measured,
                              loop_margins, write_design)
from cruisefmu.flight.fmu_engine import FmuEngine
from cruisefmu.flight.linearize import linearize
from cruisefmu.flight.plant import Aircraft
from cruisefmu.flight.trim import trim

SHIPPED = Path(__file__).parents[1] / "scenarios" / "designs" / "autopilot_complex.toml"


def _plant(engine):
    aircraft = Aircraft.with_engine(engine) if isinstance(engine, str) else Aircraft(engine)
    point = trim(aircraft, 54.0, 2438.0)
    return point, *longitudinal_measured(linearize(aircraft, point), point)


def _shipped_params() -> AutopilotParams:
    return AutopilotParams(**tomllib.loads(SHIPPED.read_text())["parameters"])


@pytest.mark.parametrize("engine", ["simple", "complex"])
def test_shipped_design_is_stable_with_positive_margins_on_both_engines(engine):
    _, A, B = _plant(engine)
    p = _shipped_params()
    poles = np.linalg.eigvals(closed_loop(A, B, p).A)
    assert poles.real.max() < -0.01
    for loop in ("de", "dt"):
        m = loop_margins(A, B, p, loop)
        assert m.phase_margin_deg > 30.0
        assert m.gain_margin_dB > 6.0


def test_shipped_design_file_sets_every_autopilot_parameter_and_nothing_else():
    names = set(tomllib.loads(SHIPPED.read_text())["parameters"])
    assert names == {f.name for f in fields(AutopilotParams)}


def test_measured_coordinates_keep_the_open_loop_modes():
    point, A, B = _plant("complex")
    aircraft = Aircraft.with_engine("complex")
    full = linearize(aircraft, point).subset(("u_mps", "w_mps", "q_radps", "theta_rad"),
                                             ("elevator_rad", "throttle_norm"))
    assert np.allclose(np.sort_complex(np.linalg.eigvals(A)),
                       np.sort_complex(np.linalg.eigvals(full.A)), atol=1e-9)


def test_closed_loop_tracks_unit_steps_of_both_references_in_steady_state():
    point, A, B = _plant("complex")
    p = _shipped_params()
    sys = closed_loop(A, B, p)
    dc = np.asarray(sys.dcgain())  # outputs V, gamma, de, dt, alpha, theta ; inputs V_ref, g_ref
    assert dc[1, 1] == pytest.approx(1.0, abs=1e-6)    # integrator: no gamma error
    assert dc[0, 0] == pytest.approx(1.0, abs=0.05)    # lead-lag: small speed error
    assert abs(dc[1, 0]) < 1e-6                        # a speed step leaves gamma at its reference


def test_engine_fmu_gives_the_same_trim_and_linear_model_as_the_engine_model(fmu_dir):
    engine = FmuEngine(fmu_dir / "EngineComplex.fmu")
    try:
        point_fmu, A_fmu, B_fmu = _plant(engine)
    finally:
        engine.close()
    point, A, B = _plant("complex")
    assert point_fmu.throttle_norm == pytest.approx(point.throttle_norm, abs=1e-12)
    assert np.allclose(A_fmu, A, rtol=1e-6, atol=1e-8)
    assert np.allclose(B_fmu, B, rtol=1e-6, atol=1e-8)


def test_design_against_an_engine_fmu_meets_its_constraints(fmu_dir, tmp_path):
    engine = FmuEngine(fmu_dir / "EngineSimple.fmu")
    try:
        d = design(Aircraft(engine), "EngineSimple.fmu")
    finally:
        engine.close()
    assert d.optimizer["constraints_met"]
    assert max(z.real for z in d.poles) < 0
    write_design(d, tmp_path / "d.toml")
    params = tomllib.loads((tmp_path / "d.toml").read_text())["parameters"]
    assert params["throttle_trim_norm"] == pytest.approx(d.point.throttle_norm)
    assert params["gamma_num_2"] < 0   # nose-up elevator is negative


def test_tuning_gains_scale_the_compensators():
    point, A, B = _plant("complex")
    p1, _, _ = evaluate(A, B, point, Tuning(gamma_gain=-1.0, speed_gain=1.0))
    p2, _, _ = evaluate(A, B, point, Tuning(gamma_gain=-2.0, speed_gain=3.0))
    assert p2.gamma_num_0 == pytest.approx(2 * p1.gamma_num_0)
    assert p2.speed_num_1 == pytest.approx(3 * p1.speed_num_1)
    assert math.isclose(p1.gamma_den_1, p2.gamma_den_1)
