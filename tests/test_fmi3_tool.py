"""The tool takes FMI 3.0 FMUs wherever it takes FMI 2.0 ones: a system may mix them
(cosim/instance3.py under the same algorithms), and the velocity step with one FMI 3.0
engine, or with every FMU FMI 3.0, gives the FMI 2.0 run's numbers to 1e-12; the end of the
simulation, `inspect`, the engine of a design, an SSP package and a sweep case with FMI 3.0
FMUs (`export-fmu --fmi-version 3`: tests/test_export_fmu.py)."""
from __future__ import annotations

import json
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from test_design import _plant

from cruisefmu.api import load_scenario, simulate
from cruisefmu.cli import main
from cruisefmu.cosim.ssp.write import export_ssp
from cruisefmu.flight.fmu_engine import FmuEngine
from cruisefmu.studies.sweep.cases import run_case
from cruisefmu.studies.sweep.spec import load_sweep

SCENARIO = "scenarios/velocity_step.toml"


def _same(a, b, tol: float = 1e-12) -> None:
    assert a.names == b.names and np.array_equal(a.time_s, b.time_s)
    for name in a.names:
        x, y = np.asarray(a[name]), np.asarray(b[name])
        assert np.all(np.abs(x - y) <= tol * np.maximum(1.0, np.abs(x))), name


@pytest.fixture(scope="module")
def fmi2_run(fmu_dir):
    return simulate(load_scenario(SCENARIO, fmu_dir=fmu_dir))


def test_one_fmi3_engine_in_the_fmi2_velocity_step_gives_the_fmi2_result(fmu_dir, fmu3_dir,
                                                                         fmi2_run):
    mixed = simulate(load_scenario(SCENARIO, fmu_dir=fmu_dir),
                     swap={"engine": str(fmu3_dir / "EngineComplex.fmu")})
    _same(fmi2_run, mixed)


def test_the_velocity_step_of_fmi3_fmus_only_gives_the_fmi2_result(fmu3_dir, fmi2_run):
    _same(fmi2_run, simulate(load_scenario(SCENARIO, fmu_dir=fmu3_dir)))


def test_model_exchange_integrates_fmi3_fmus_as_their_fmi2_twins(fmu_dir, fmu3_dir):
    """The model-exchange algorithm takes an FMI 3.0 FMU's Model Exchange interface
    (fmi3InstantiateModelExchange, fmi3UpdateDiscreteStates) as it takes FMI 2.0's: an FMI 3.0
    engine, or every FMU FMI 3.0, gives the FMI 2.0 run, the same solver work included."""
    sc = load_scenario(SCENARIO, fmu_dir=fmu_dir).with_stop_time(10.0, "test")
    two = simulate(sc, algorithm="model-exchange")
    mixed = simulate(sc, algorithm="model-exchange",
                     swap={"engine": str(fmu3_dir / "EngineComplex.fmu")})
    three = simulate(load_scenario(SCENARIO, fmu_dir=fmu3_dir).with_stop_time(10.0, "test"),
                     algorithm="model-exchange")
    for run in (mixed, three):
        assert run.status == "completed", run.message
        assert run.algorithm_report["cosimulation_members"] == []
        assert run.algorithm_report["rhs_evaluations"] == two.algorithm_report["rhs_evaluations"]
        _same(two, run)


def test_the_adaptive_step_rolls_fmi3_fmus_back_as_fmi2_ones(fmu_dir, fmu3_dir):
    """Rollback through fmi3GetFMUState/fmi3SetFMUState: the same steps, rejections and
    samples as the FMI 2.0 run. With constant extrapolation: FMI 3.0 has no input derivatives,
    which the FMI 2.0 engine and airframe take with linear or quadratic extrapolation."""
    runs = [simulate(load_scenario(SCENARIO, fmu_dir=d).with_stop_time(10.0, "test"),
                     algorithm="adaptive",
                     algorithm_options={"rtol": 1e-3, "extrapolation": "constant"})
            for d in (fmu_dir, fmu3_dir)]
    assert runs[0].algorithm_report["rejected"] > 0
    assert runs[1].algorithm_report == runs[0].algorithm_report
    _same(*runs)


def test_ground_contact_of_an_fmi3_airframe_ends_the_run_at_the_moment_of_contact(fmu_dir,
                                                                                 fmu3_dir,
                                                                                 tmp_path):
    for folder in (fmu_dir, fmu3_dir):
        assert main(["run", "scenarios/dive.toml", "--fmu-dir", str(folder), "--out",
                     str(tmp_path / folder.name)]) == 1               # terminated
    two, three = (json.loads((tmp_path / f.name / "run.json").read_text())
                  for f in (fmu_dir, fmu3_dir))
    assert two["status"] == three["status"] == "terminated"
    assert two["message"] == three["message"]                           # the FMU's message
    contact = float(three["message"].split("t=")[1].split(" s")[0])
    assert three["time_reached_s"] == pytest.approx(contact, abs=1e-5)   # FMI 3.0 says when
    assert two["time_reached_s"] <= contact < two["time_reached_s"] + 0.01  # FMI 2.0: the step


def test_inspect_shows_an_fmi3_fmu_as_its_fmi2_twin_with_time_and_the_event_indicators(
        fmu_dir, fmu3_dir, capsys):
    rows = {}
    for folder in (fmu_dir, fmu3_dir):
        assert main(["inspect", str(folder / "EngineSimple.fmu"), "--json"]) == 0
        rows[folder] = json.loads(capsys.readouterr().out)
    two, three = rows[fmu_dir], rows[fmu3_dir]
    by_name = {r["name"]: r for r in three}
    for row in two:
        assert {**by_name[row["name"]], "type": row["type"]} == row     # Float64 for Real
        assert by_name[row["name"]]["type"] == "Float64"
    extra = [r["name"] for r in three if r["name"] not in {r["name"] for r in two}]
    assert extra == ["time", "throttle_position_min", "throttle_position_max",
                     "throttle_rate_max", "throttle_rate_min"]
    assert main(["inspect", str(fmu3_dir / "EngineSimple.fmu")]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split() == ["name", "causality", "variability", "unit", "start", "description"]
    assert table[1].split()[:4] == ["time", "independent", "continuous", "s"]


def test_an_fmi3_engine_fmu_gives_a_design_the_same_trim_and_linear_model(fmu_dir, fmu3_dir):
    plants = []
    for folder in (fmu_dir, fmu3_dir):
        engine = FmuEngine(folder / "EngineComplex.fmu")
        try:
            plants.append(_plant(engine))
        finally:
            engine.close()
    (p2, a2, b2), (p3, a3, b3) = plants
    assert p3 == p2 and np.array_equal(a3, a2) and np.array_equal(b3, b2)


def test_an_ssp_package_of_fmi3_fmus_runs_as_the_fmi2_velocity_step(fmu3_dir, fmi2_run, tmp_path):
    package = tmp_path / "velocity_step3.ssp"
    export_ssp(load_scenario(SCENARIO, fmu_dir=fmu3_dir), package)
    members = [read_model_description(str(fmu3_dir / f"{m}.fmu")).fmiVersion
               for m in ("Airframe", "EngineComplex", "Autopilot")]
    assert members == ["3.0"] * 3
    _same(fmi2_run, simulate(load_scenario(package)))


def test_a_sweep_case_with_an_fmi3_engine_gives_the_fmi2_cases_metrics(fmu_dir, fmu3_dir,
                                                                      tmp_path):
    folder = tmp_path / "fmus"       # the FMI 2.0 FMUs and, beside them, an FMI 3.0 engine
    shutil.copytree(fmu_dir, folder)
    shutil.copy(fmu3_dir / "EngineComplex.fmu", folder / "EngineComplex3.fmu")
    (tmp_path / "sweep.toml").write_text(textwrap.dedent(f"""
        name = "fmi3_engine"
        base = {str(Path(SCENARIO).resolve())!r}
        metrics = ["trim_throttle", "final_speed_error_mps", "speed_settling_time_s"]
        stop_time_s = 10.0
        [[axes]]
        name = "engine"
        target = "fmu:engine"
        values = ["fmus/EngineComplex.fmu", "fmus/EngineComplex3.fmu"]
        labels = ["fmi2", "fmi3"]
        """))
    sweep = load_sweep(tmp_path / "sweep.toml", fmu_dir=folder)
    rows = [run_case(sweep, case, reuse=False) for case in sweep.cases()]
    assert [r["status"] for r in rows] == ["completed", "completed"]
    for metric in sweep.metrics:
        assert rows[0][metric] == rows[1][metric], metric
