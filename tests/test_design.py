"""Autopilot design: stable loops with margins, the same design from a model or an FMU."""
import math
import tomllib
from dataclasses import fields

import numpy as np
import pytest

from cruisefmu_components.autopilot import AutopilotParams
from cruisefmu.errors import UserError
from cruisefmu.flight.fmu_engine import FmuEngine
from cruisefmu.flight.linearize import linearize
from cruisefmu.flight.plant import Aircraft
from cruisefmu.flight.trim import trim
from cruisefmu.studies.design.design_file import (SHIPPED_DESIGNS, compare_designs,
                                                  comparison_text, file_name, read_design_record,
                                                  write_design)
from cruisefmu.studies.design.loop import LoopAnalysis, closed_loop
from cruisefmu.studies.design.optimizer import (Criteria, constraint_values, design, evaluate,
                                                measure)
from cruisefmu.studies.design.tuning import Tuning, longitudinal_measured, trim_gradient
from cruisefmu.studies.paper_data import (CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M, DESIGNS,
                                          FULL_THROTTLE_NORM)

SHIPPED = SHIPPED_DESIGNS / file_name("complex")
SHIPPED_FILES = {e: SHIPPED_DESIGNS / file_name(e) for e in DESIGNS}


def _plant(engine):
    aircraft = Aircraft.with_engine(engine) if isinstance(engine, str) else Aircraft(engine)
    point = trim(aircraft, CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M)
    return point, *longitudinal_measured(linearize(aircraft, point), point)


def _shipped_params() -> AutopilotParams:
    return AutopilotParams(**tomllib.loads(SHIPPED.read_text())["parameters"])


@pytest.mark.parametrize("engine", ["simple", "complex"])
def test_shipped_design_is_stable_with_positive_margins_on_both_engines(engine):
    point, A, B = _plant(engine)
    p = _shipped_params()
    poles = np.linalg.eigvals(closed_loop(A, B, p).A)
    assert poles.real.max() < -0.01
    for loop in ("de", "dt"):
        m = LoopAnalysis(A, B, p, point).margins(loop)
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


@pytest.mark.slow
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


# ------------------------------------------------------------------ the shipped designs
@pytest.mark.parametrize("engine", SHIPPED_FILES)
def test_shipped_design_follows_from_its_tuning_and_meets_its_constraints(engine):
    """The file is what the code makes of its tuning: parameters, margins, steps."""
    point, A, B = _plant(engine)
    rec = read_design_record(SHIPPED_FILES[engine])
    p, _, poles = evaluate(A, B, point, Tuning(**rec["tuning"]))
    # LAPACK's Riccati solution differs in the last digits between CPUs (OpenBLAS picks its
    # kernels per CPU): k_throttle_airspeed 1.7e-9 apart between an Intel Xeon and an AMD
    # EPYC; 1e-7 is far above that and far below any change of the design
    for name, value in rec["parameters"].items():
        assert getattr(p, name) == pytest.approx(value, rel=1e-7, abs=1e-12), name
    loop = LoopAnalysis(A, B, p, point)
    g, v = loop.steps()
    assert g.settling_time_s == pytest.approx(rec["gamma_step"]["settling_time_s"], abs=1e-9)
    assert v.overshoot == pytest.approx(rec["speed_step"]["overshoot"], abs=1e-9)
    mg = loop.margins("de")
    assert mg.phase_margin_deg == pytest.approx(rec["gamma_loop_margins"]["phase_margin_deg"], rel=1e-6)
    assert mg.gain_margin_dB == pytest.approx(rec["gamma_loop_margins"]["gain_margin_dB"], rel=1e-6)
    criteria = Criteria(**rec["criteria"])
    assert criteria == Criteria.for_engine(engine)
    measured = measure(A, B, point, Tuning(**rec["tuning"]), criteria)
    assert measured.decay_rate_per_s == pytest.approx(-max(poles.real), rel=1e-9)
    assert (measured.gamma, measured.speed, measured.gamma_margins) == (g, v, mg)
    values = constraint_values(measured, criteria)
    assert min(values.values()) >= -1e-6, {k: x for k, x in values.items() if x < -1e-6}
    assert rec["optimizer"]["constraints_met"]
    assert mg.phase_margin_deg >= 60.0 and mg.gain_margin_dB >= 20.0


def test_shipped_complex_design_flies_the_velocity_step_within_the_papers_bands():
    """The nonlinear closed loop (in process, the co-simulation's structure): gamma within
    0.3 deg, altitude within 1 m, the complex engine at full throttle for more than 4 s."""
    from cruisefmu.flight.monolithic import simulate_closed_loop
    point = trim(Aircraft.with_engine("complex"), CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M)
    p = _shipped_params()
    from dataclasses import replace
    p = replace(p, alpha_trim_rad=point.alpha_rad, theta_trim_rad=point.theta_rad,
                elevator_trim_rad=point.elevator_rad, throttle_trim_norm=point.throttle_norm)
    r = simulate_closed_loop("complex", point, p, lambda t: 58.0 if t >= 1.0 - 1e-9 else 54.0,
                             lambda t: 0.0, duration_s=30.0)
    gamma = np.degrees(r["flight_path_rad"])
    height = r["altitude_m"] - r["altitude_m"][0]
    assert np.abs(gamma).max() < 0.3
    assert np.abs(height).max() < 1.0
    assert 0.01 * np.count_nonzero(r["throttle_position_norm"] >= FULL_THROTTLE_NORM) > 4.0
    assert abs(r["airspeed_mps"][-1] - 58.0) < 0.2


def test_trim_gradient_is_the_difference_of_two_trims():
    """d(alpha, elevator, throttle)/dV of the linear model against two nonlinear trims."""
    point, A, B = _plant("complex")
    aircraft = Aircraft.with_engine("complex")
    lo, hi = (trim(aircraft, v, CRUISE_ALTITUDE_M) for v in (53.5, 54.5))
    fd = [hi.alpha_rad - lo.alpha_rad, hi.elevator_rad - lo.elevator_rad,
          hi.throttle_norm - lo.throttle_norm]
    assert trim_gradient(A, B) == pytest.approx(fd, rel=2e-3)


@pytest.mark.slow
@pytest.mark.parametrize("engine", SHIPPED_FILES)
def test_shipped_design_is_regenerated_to_the_optimizers_resolution(engine, tmp_path):
    """The optimizer run again gives the shipped design: bit for bit on the CPU that made it
    (an Intel Xeon). Elsewhere LAPACK's last digits steer COBYLA (its final trust region 1e-4
    in the logs of the tuning) to a neighbour: on an AMD EPYC the simple engine's tuning
    moves by up to 1.5 % (gamma_b1) and its flight-path phase margin by 0.014 deg, within the
    resolution that ``compare_designs`` allows (the tests below check its thresholds)."""
    d = design(Aircraft.with_engine(engine), engine, log=None)
    write_design(d, tmp_path / "d.toml")
    c = compare_designs(read_design_record(tmp_path / "d.toml"),
                        read_design_record(SHIPPED_FILES[engine]))
    assert c["same"], c["outside"]


def _moved(record: dict, table: str, name: str, by: float, relative: bool = True) -> dict:
    """The design record with one value moved, and its parameters no longer bit for bit."""
    moved = {**record, table: dict(record[table]), "parameters": dict(record["parameters"])}
    moved[table][name] = record[table][name] * (1 + by) if relative else record[table][name] + by
    moved["parameters"]["k_elevator_alpha"] *= 1 + 1e-9
    return moved


@pytest.mark.parametrize("table, name, by, relative, same", [
    ("tuning", "gamma_gain", 2e-2, True, True),
    ("tuning", "gamma_gain", 4e-2, True, False),
    ("gamma_loop_margins", "gain_margin_dB", 0.02, False, True),
    ("speed_loop_margins", "phase_margin_deg", 0.04, False, False),
    ("gamma_step", "settling_time_s", 5e-3, True, True),
    ("gamma_step", "overshoot", 2e-2, True, False),
])
def test_a_design_is_the_same_within_the_optimizers_resolution_only(table, name, by, relative,
                                                                    same):
    shipped = read_design_record(SHIPPED_FILES["complex"])
    c = compare_designs(_moved(shipped, table, name, by, relative), shipped)
    assert c["same"] is same and not c["identical"]
    assert (f"{table}.{name}" in " ".join(c["outside"])) is not same
    assert comparison_text(c).startswith("matches to the optimizer's resolution" if same
                                         else "DIFFERS")


def test_a_design_compared_with_itself_is_identical():
    shipped = read_design_record(SHIPPED_FILES["simple"])
    c = compare_designs(shipped, shipped)
    assert c["identical"] and c["same"] and c["largest_tuning_change"][1] == 0.0
    assert comparison_text(c) == "matches bit for bit"


def test_a_file_that_is_not_a_design_is_one_line_naming_it(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text("[parameters]\nk = 1.0\n")
    with pytest.raises(UserError, match=r"d.toml: not a design file .*no 'design' key"):
        read_design_record(path)
