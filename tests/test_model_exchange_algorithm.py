"""The ``model-exchange`` algorithm (cruisefmu/cosim/algorithms/model_exchange.py): the Model
Exchange FMUs of a system integrated as one ODE by CVODE. Against the monolithic reference
of the continuous closed loop (cruisefmu.flight.continuous), against Gauss-Seidel, with the
dive's ground contact, a Co-Simulation member among Model Exchange ones, a tunable parameter
set by an event, a swapped engine, its options and report, and the command line."""
from __future__ import annotations

import json
import math
import re
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cruisefmu.api import load_scenario, simulate
from cruisefmu.cli import main
from cruisefmu.cosim.events import TimedEvent
from cruisefmu.cosim.system import build_system
from cruisefmu.errors import UserError
from cruisefmu.flight import continuous
from cruisefmu.flight.plant import Aircraft
from cruisefmu.flight.trim import trim

from helpers.scenario_files import SCENARIOS, copy_scenario

DESIGN = SCENARIOS / "designs" / "autopilot_complex.toml"
ME = "model-exchange"


def speed_step(t: float) -> float:
    return 58.0 if t >= 1.0 - 1e-9 else 54.0


def reference(engine: str, duration_s: float) -> dict:
    """The velocity step of scenarios/velocity_step.toml as one continuous system."""
    point = trim(Aircraft.with_engine(engine), 54.0, 2438.0)
    autopilot = continuous.trimmed_autopilot(tomllib.loads(DESIGN.read_text())["parameters"],
                                             point)
    return continuous.simulate(engine, point, autopilot, speed_step, lambda t: 0.0,
                               changes=(1.0,), duration_s=duration_s, step_s=2e-3,
                               record_every=5)


@pytest.fixture(scope="module")
def folder(fmu_dir, tmp_path_factory) -> Path:
    """velocity_step.toml and dive.toml with the session's FMUs and the shipped design."""
    root = tmp_path_factory.mktemp("me scenarios")
    for name in ("velocity_step", "dive"):
        copy_scenario(name, root, fmu_dir)
    (root / "designs" / "autopilot_complex.toml").write_text(DESIGN.read_text())
    return root


@pytest.fixture(scope="module")
def monolithic() -> dict:
    return reference("complex", 30.0)


def errors(result, ref) -> tuple[float, float]:
    """(largest |V - V_ref| in m/s, largest |gamma - gamma_ref| in deg) over the run."""
    assert np.allclose(result["time_s"], ref["time_s"], rtol=0.0, atol=1e-9)
    return (float(np.abs(result["airframe.airspeed_mps"] - ref["airspeed_mps"]).max()),
            math.degrees(float(np.abs(result["airframe.flight_path_rad"]
                                      - ref["flight_path_rad"]).max())))


def test_the_velocity_step_as_model_exchange_at_rtol_1e8_equals_the_monolithic_reference(
        folder, monolithic):
    result = simulate(folder / "velocity_step.toml", algorithm=ME,
                      algorithm_options={"rtol": 1e-8, "atol": 1e-8})
    assert result.status == "completed" and result["time_s"][-1] == pytest.approx(30.0)
    dv, dgamma = errors(result, monolithic)
    assert dv < 1e-5 and dgamma < 1e-5, (dv, dgamma)
    assert result["airframe.airspeed_mps"][-1] - 54.0 > 3.9     # the step happened
    report = result.algorithm_report
    assert report["rtol"] == report["atol"] == 1e-8 and report["states"] == 19
    assert report["events"]["time"] == 1 and report["events"]["state"] >= 2   # the throttle's
    assert report["rhs_evaluations"] > report["solver_steps"] > 0


def test_with_the_default_tolerances_it_is_ten_times_more_accurate_than_gauss_seidel(
        folder, monolithic):
    me = errors(simulate(folder / "velocity_step.toml", algorithm=ME), monolithic)
    gs = errors(simulate(folder / "velocity_step.toml"), monolithic)     # at 0.01 s
    assert me[0] * 10 < gs[0] and me[1] * 10 < gs[1], (me, gs)


def test_the_dive_as_model_exchange_ends_terminated_at_ground_contact_as_cosimulation_does(
        folder):
    cs = simulate(folder / "dive.toml")
    me = simulate(folder / "dive.toml", algorithm=ME)
    contact = {}
    for name, result in (("cs", cs), ("me", me)):
        assert result.status == "terminated", result.message
        found = re.search(r"ground contact at t=([0-9.]+) s", result.message)
        contact[name] = float(found.group(1))
    assert 5.0 < contact["me"] < 12.0
    assert me["airframe.altitude_m"][-1] == pytest.approx(0.0, abs=1e-5)   # sampled at contact
    assert contact["me"] == pytest.approx(contact["cs"], abs=1e-3)
    assert me["time_s"][-1] == pytest.approx(contact["me"], abs=1e-5)   # the event's time (6 digits)
    assert me.algorithm_report["events"]["state"] >= 1


def _cosimulation_only(fmu: Path, dest: Path) -> Path:
    """A copy of ``fmu`` whose model description declares no Model Exchange."""
    with zipfile.ZipFile(fmu) as zi, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zo:
        for item in zi.infolist():
            data = zi.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb"\s*<ModelExchange[^>]*/>", b"", data)
            zo.writestr(item, data)
    return dest


def test_a_cosimulation_member_is_stepped_at_the_communication_points_its_outputs_held(
        folder, fmu_dir, tmp_path):
    engine = _cosimulation_only(fmu_dir / "EngineComplex.fmu", tmp_path / "EngineComplex.fmu")
    options = {"rtol": 1e-8, "atol": 1e-8}
    pure = simulate(folder / "velocity_step.toml", algorithm=ME, algorithm_options=options,
                    stop_time=5.0)
    mixed = simulate(folder / "velocity_step.toml", algorithm=ME, algorithm_options=options,
                     stop_time=5.0, swap={"engine": engine})
    gs = simulate(folder / "velocity_step.toml", stop_time=5.0)
    report = mixed.algorithm_report
    assert mixed.status == "completed" and report["cosimulation_members"] == ["engine"]
    assert report["states"] == 18                       # the airframe's and the autopilot's
    assert report["events"]["time"] > 400               # its thrust jumps at each point
    held = np.abs(mixed["airframe.airspeed_mps"] - pure["airframe.airspeed_mps"]).max()
    coupled = np.abs(gs["airframe.airspeed_mps"] - pure["airframe.airspeed_mps"]).max()
    assert 0.0 < held < coupled     # only the thrust is held: closer than Gauss-Seidel


def test_a_tunable_parameter_set_by_an_event_acts_from_that_point(folder):
    result = simulate(folder / "velocity_step.toml", algorithm=ME, stop_time=6.0,
                      events=[TimedEvent(5.0, lambda m: m.set("autopilot.elevator_trim_rad",
                                                                -0.05))])
    assert result.status == "completed", result.message
    k = int(round(5.0 / 0.01))
    before, after = result["autopilot.elevator_cmd_rad"][k - 1:k + 2:2]
    trimmed = result.state.start_values["autopilot.elevator_trim_rad"]   # the trim wrote it
    assert after - before == pytest.approx(-0.05 - trimmed, abs=2e-3)
    assert result.algorithm_report["events"]["time"] == 2   # the reference step, the event


def test_a_next_event_time_a_member_gives_is_an_event_inside_the_step(folder, monkeypatch):
    """Our FMUs have no time events of their own; a member that gives nextEventTime (here the
    autopilot, at 0.505 s, between two communication points) gets its event there."""
    from cruisefmu.cosim.algorithms import me_instance, model_exchange
    original, at = me_instance.ModelExchangeInstance.new_discrete_states, []

    def announcing(self):
        info = original(self)
        if self.name == "autopilot":
            info.nextEventTimeDefined, info.nextEventTime = (1, 0.505) if at == [0.0] else (0, 0.0)
        return info

    def event(self, t):
        at.append(t)
        return event.original(self, t)
    event.original = model_exchange.ModelExchange._event
    monkeypatch.setattr(me_instance.ModelExchangeInstance, "new_discrete_states", announcing)
    monkeypatch.setattr(model_exchange.ModelExchange, "_event", event)
    result = simulate(folder / "velocity_step.toml", algorithm=ME, stop_time=0.6)
    assert result.status == "completed", result.message
    assert at[:2] == [0.0, 0.505] and result.algorithm_report["events"]["time"] == 1


def test_a_swapped_engine_runs_as_model_exchange_and_equals_its_own_reference(folder, fmu_dir):
    result = simulate(folder / "velocity_step.toml", algorithm=ME, stop_time=10.0,
                      algorithm_options={"rtol": 1e-8, "atol": 1e-8},
                      swap={"engine": fmu_dir / "EngineSimple.fmu"})
    dv, dgamma = errors(result, reference("simple", 10.0))
    assert dv < 1e-5 and dgamma < 1e-5, (dv, dgamma)


def test_the_options_and_the_system_are_checked_with_one_line_each(folder, fmu_dir, tmp_path,
                                                                   capsys):
    with pytest.raises(UserError, match="algorithm_options= 'rtol': expected a finite number > 0, "
                                        "got -1.0"):
        simulate(folder / "velocity_step.toml", algorithm=ME, algorithm_options={"rtol": -1.0})
    engine = _cosimulation_only(fmu_dir / "EngineComplex.fmu", tmp_path / "EngineComplex.fmu")
    airframe = _cosimulation_only(fmu_dir / "Airframe.fmu", tmp_path / "Airframe.fmu")
    sc = load_scenario(folder / "dive.toml")
    with pytest.raises(UserError, match="no instance's FMU offers Model Exchange"):
        build_system(sc.with_algorithm(ME).with_fmu("engine", engine).with_fmu("airframe",
                                                                              airframe))
    assert main(["run", str(folder / "velocity_step.toml"), "--algorithm", ME, "--atol", "0",
                 "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--atol: expected a finite number > 0, got 0.0" in err[0], err


def test_run_model_exchange_records_the_solver_tolerances_evaluations_steps_and_events(
        folder, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(folder / "velocity_step.toml"), "--algorithm", ME, "--rtol", "1e-7",
                 "--atol", "1e-9", "--out", str(out), "--quiet", "--no-plots"]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "completed"
    assert record["algorithm"]["method"] == ME
    assert record["algorithm"]["options"] == {"rtol": 1e-7, "atol": 1e-9}
    report = record["algorithm_report"]
    assert report["solver"].startswith("SUNDIALS 7.") and "CVODE" in report["solver"]
    assert (report["rtol"], report["atol"]) == (1e-7, 1e-9)
    assert report["steps"] == 3000 and report["solver_steps"] > 0
    assert report["rhs_evaluations"] > 0 and report["events"] == {"state": 2, "time": 1}
    capsys.readouterr()


def test_inspect_says_which_interfaces_an_fmu_offers(fmu_dir, folder, capsys):
    assert main(["inspect", str(fmu_dir / "Airframe.fmu")]) == 0
    err = capsys.readouterr().err
    assert "Airframe.fmu: FMI 2.0 Co-Simulation and Model Exchange (15 continuous states, " \
           "13 event indicators)" in err
    assert main(["inspect", str(folder / "velocity_step.toml")]) == 0
    err = capsys.readouterr().err
    assert "instance engine (EngineComplex.fmu): FMI 2.0 Co-Simulation and Model Exchange (1 " \
           "continuous state, 4 event indicators)" in err
