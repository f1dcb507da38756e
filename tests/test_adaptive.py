"""The error-controlled variable step (``method = "adaptive"``, issue 30): within its
tolerance of the monolithic closed loop, rejected steps that leave no trace, reference steps
and an FMU's end of the run hit exactly, samples on the grid or at the step times, its error
in run.json, and FMUs that cannot roll back refused before anything loads."""
from __future__ import annotations

import json
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cruisefmu.api import load_scenario, open_system, simulate
from cruisefmu.cli import main
from cruisefmu.cosim.algorithms import ALGORITHMS
from cruisefmu.cosim.system import build_system
from cruisefmu.errors import UserError
from cruisefmu.studies.accuracy import SIGNALS, Reference, run

from helpers import algorithms as test_algorithms
from helpers.scenario_files import copy_scenario

RTOL = 1e-4
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def velocity_step(fmu_dir):
    """The shipped scenario with its shipped design (a closed loop worth comparing)."""
    return load_scenario(ROOT / "scenarios" / "velocity_step.toml", fmu_dir=fmu_dir)


def test_at_rtol_1e_4_the_velocity_step_is_within_ten_times_its_tolerance(velocity_step):
    """Against the closed loop as one system (RK4 at 0.001 s, 10 s): every compared signal
    within 10 x (atol + rtol x scale), the scale of a signal its largest magnitude, the
    tolerance the run was given (docs/master.md, "The adaptive step")."""
    reference = Reference.of(velocity_step, 10.0, 0.001)
    result, _ = run(velocity_step, "adaptive", {"rtol": RTOL})
    report = result.algorithm_report
    assert report["largest_local_error"] <= 1.0 and report["atol"] == 1e-6
    errors, scales = reference.errors(result), reference.scales()
    for port, (_, label, _, factor) in SIGNALS.items():
        bound = 10.0 * (report["atol"] + RTOL * scales[port]) * factor
        assert errors[port] <= bound, (label, errors[port], bound)
    assert report["largest_step_s"] > 0.05 > report["smallest_step_s"]   # steps of its own


def test_rejected_steps_leave_no_trace(velocity_step, monkeypatch):
    """The same run with every step rolled back through the FMU states once and taken
    again gives the same samples, bit for bit."""
    monkeypatch.setitem(ALGORITHMS, "rolls-back-every-step", "helpers.algorithms:RollsBackEveryStep")
    test_algorithms.RollsBackEveryStep.forced = 0
    plain, _ = run(velocity_step, "adaptive", {"rtol": RTOL}, duration_s=3.0)
    again, _ = run(velocity_step, "rolls-back-every-step", {"rtol": RTOL}, duration_s=3.0)
    assert test_algorithms.RollsBackEveryStep.forced >= again.algorithm_report["steps"] > 50
    for name in plain.names:
        assert np.array_equal(plain[name], again[name]), name
    assert plain.algorithm_report == again.algorithm_report


def test_the_steps_stop_at_the_reference_step_and_samples_can_be_the_step_times(velocity_step):
    result = simulate(velocity_step.with_algorithm("adaptive", {"rtol": RTOL, "samples": "steps"}),
                      stop_time=2.0, record=["airframe.airspeed_mps", "autopilot.airspeed_ref_mps"])
    t = result.time_s
    assert len(t) == result.algorithm_report["steps"] + 1 and np.all(np.diff(t) > 0)
    assert np.min(np.abs(t - 1.0)) < 1e-12 and t[-1] == pytest.approx(2.0, abs=1e-12)
    assert not np.allclose(np.diff(t), np.diff(t)[0])            # steps of its own size
    ref = result["autopilot.airspeed_ref_mps"]
    assert np.all(ref[t <= 1.0 + 1e-12] == 54.0) and np.all(ref[t > 1.0 + 1e-12] == 58.0)
    grid = simulate(velocity_step.with_algorithm("adaptive", {"rtol": RTOL}), stop_time=2.0,
                    record=["airframe.airspeed_mps"])
    assert np.allclose(np.diff(grid.time_s), 0.01)                 # the recorder's grid
    # the same steps, sampled between them: the grid's linear interpolation at the step
    # times is within (0.01 s)^2 / 8 x |dV2/dt2| (below 5 m/s2) of the step samples
    assert np.interp(t, grid.time_s, grid["airframe.airspeed_mps"]) == pytest.approx(
        result["airframe.airspeed_mps"], abs=1e-4)


def test_stepping_by_hand_keeps_the_fmus_on_the_grid(velocity_step):
    with open_system(velocity_step, algorithm="adaptive", stop_time=1.0) as m:
        m.simulate_until(0.5)
        assert m.algorithm.fmu_time == pytest.approx(0.5, abs=1e-12)
        m.step()
        assert m.algorithm.fmu_time == pytest.approx(0.51, abs=1e-12)
        assert m.get("airframe.airspeed_mps") == m.algorithm.values()[
            next(p for p in m.algorithm.plan.outputs if str(p) == "airframe.airspeed_mps")]


def test_the_run_ends_where_an_fmu_ends_it(fmu_dir, tmp_path):
    """The dive into the ground: the step in which the airframe touches down is rolled back
    and the way to it halved, so the run ends within step_min_s of the contact."""
    sc = load_scenario(copy_scenario("dive", tmp_path, fmu_dir))
    result = simulate(sc.with_algorithm("adaptive", {"rtol": RTOL}))
    assert result.status == "terminated"
    contact = float(re.search(r"ground contact at t=([\d.]+) s", result.message).group(1))
    assert result.state.time_s == pytest.approx(contact, abs=2e-5)  # the message's 6 digits
    assert result.time_s[-1] == result.state.time_s and result["airframe.altitude_m"][-1] < 1e-3


def test_cruisefmu_run_with_rtol_reports_its_steps_and_error_in_run_json(velocity_step, fmu_dir,
                                                                         tmp_path, capsys):
    path = copy_scenario("velocity_step", tmp_path, fmu_dir, design=False)
    (tmp_path / "designs").mkdir()
    shutil.copy(ROOT / "scenarios" / "designs" / "autopilot_complex.toml", tmp_path / "designs")
    out = tmp_path / "out"
    status = main(["run", str(path), "--algorithm", "adaptive", "--rtol", "1e-4",
                   "--stop-time", "3", "--quiet", "--no-plots", "--out", str(out)])
    stdout = capsys.readouterr().out
    assert status == 0
    record = json.loads((out / "run.json").read_text())
    assert record["algorithm"]["options"]["rtol"] == 1e-4
    report = record["algorithm_report"]
    assert report["steps"] > 0 and report["rejected"] >= 0 and report["iterated"] == 0
    assert 0.0 < report["largest_local_error"] <= 1.0
    assert set(report["largest_mismatch"]) == {str(p) for p in build_system(velocity_step).connected}
    assert report["largest_mismatch"]["airframe.thrust_N"] > 0.0
    assert report["largest_mismatch"]["engine.airspeed_mps"] == 0.0   # stepped before it
    assert report["smallest_step_s"] <= report["largest_step_s"] <= 1.0
    assert f"adaptive: {report['steps']} steps of its own, {report['rejected']} rejected" in stdout


def _without_fmu_state(source, dest):
    """A copy of an FMU whose model description says it cannot get and set its state."""
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(dest, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'canGetAndSetFMUstate="true"', b'canGetAndSetFMUstate="false"')
            zout.writestr(item, data)
    return dest


def test_fmus_that_cannot_roll_back_are_refused_naming_them(velocity_step, fmu_dir, tmp_path):
    engine = _without_fmu_state(fmu_dir / "EngineComplex.fmu", tmp_path / "NoState.fmu")
    sc = velocity_step.with_fmu("engine", engine, "--swap")
    with pytest.raises(UserError, match=r"algorithm 'adaptive': engine \(NoState.fmu\) cannot get "
                                        r"and set its FMU state \(canGetAndSetFMUstate\), which a "
                                        r"rejected step is rolled back through; run them with "
                                        r"method = 'gauss-seidel'"):
        build_system(sc.with_algorithm("adaptive"))
    build_system(sc.with_algorithm("gauss-seidel", {"extrapolation": "linear"}))   # no rollback
    with pytest.raises(UserError, match=r"algorithm.step_min_s = 0.5 is above "
                                        r"algorithm.step_max_s = 0.1"):
        build_system(velocity_step.with_algorithm("adaptive", {"step_min_s": 0.5, "step_max_s": 0.1}))


def test_the_signals_say_when_they_next_write_which_bounds_the_steps():
    """A step reference: its time; a ramp: every communication point while it lasts; a
    function of time: every point; after the last event: never."""
    from cruisefmu.cosim.events import FunctionSignal, ReferenceSignal, SignalDriver
    from cruisefmu.cosim.records import Port, Reference
    port = Port("autopilot", "airspeed_ref_mps")
    refs = ReferenceSignal(port, (Reference(port, "step", 1.0, value=58.0),
                                  Reference(port, "ramp", 2.0, 0.5, value=60.0)))
    assert refs.next_change(0.0, 0.01) == 1.0 and refs.next_change(1.0, 0.01) == 2.0
    assert refs.next_change(2.2, 0.01) == pytest.approx(2.21)
    assert refs.next_change(2.5, 0.01) == float("inf")
    wave = FunctionSignal(Port("airframe", "elevator_cmd_rad"), lambda t: 0.01 * t)
    assert wave.next_change(3.0, 0.01) == pytest.approx(3.01)
    driver = SignalDriver([refs], {port: 54.0}, lambda p, v: None)
    assert driver.next_change(0.5, 0.01) == 1.0
