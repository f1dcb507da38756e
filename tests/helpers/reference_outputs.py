"""Outputs of the four FMUs and of the engine models on fixed inputs, to compare two
versions of the code.

``fmu_runs(fmu_dir)`` runs each FMU alone in fmpy (inputs changed at every step,
parameters at their defaults and, for EngineComplex, at values off the shipped fit
table) and two closed loops through the public API; ``engine_models()`` evaluates the
engine models in process over a grid of throttle, airspeed and altitude. Both return
{run: {variable: [values]}}. ``python tests/reference_outputs.py OUT.json`` builds the
FMUs of the checkout it lives in and writes {"autopilot": the design flown, "fmus": ...,
"engines": ...} (floats as ``repr``).

tests/data/outputs_9cb2642.json is that record for main at 9cb2642, whose FMUs still
imported numpy, written from a checkout of it; tests/test_same_outputs.py compares
today's code with it. This file uses only what both versions have: fmpy,
cruisefmu.fmu_build.build.build, cruisefmu.api and components.engines.make_engine.
"""
from __future__ import annotations

import json
import math
import re
import sys
import tempfile
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

ROOT = Path(__file__).resolve().parents[2]
ENGINE_GRID = [(throttle, airspeed, altitude) for altitude in (-2000.0, -350.0, 0.0, 1234.5, 2438.0, 6000.0, 11000.0)
               for airspeed in (0.0, 4.0, 12.5, 20.0, 37.0, 54.0, 71.3, 90.0, 110.0)
               for throttle in (0.0, 0.35, 1.0)]
OFF_TABLE = {"propeller_diameter_m": 0.92, "fit_advance_ratio_min": 0.35,
             "fit_advance_ratio_max": 0.95}


def _run_alone(fmu: Path, parameters: dict, steps: list) -> dict:
    """steps: [(step_s, {input: value})]; every output after initialization and each step."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    unzipped = extract(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ref")
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        for name, value in parameters.items():
            slave.setReal([vr[name]], [value])
        slave.exitInitializationMode()
        record = {name: [] for name in outputs}

        def sample():
            for name, value in zip(outputs, slave.getReal([vr[n] for n in outputs])):
                record[name].append(value)

        sample()
        t = 0.0
        for h, inputs in steps:
            for name, value in inputs.items():
                slave.setReal([vr[name]], [value])
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            t += h
            sample()
        slave.terminate()
    finally:
        slave.freeInstance()
    return record


def _engine_steps() -> list:
    return [(0.05, {"throttle_norm": th, "airspeed_mps": v, "altitude_m": h})
            for th, v, h in ENGINE_GRID]


def _airframe_steps() -> list:
    return [(0.05, {"thrust_N": 420.0 + 60.0 * math.sin(0.3 * k),
                    "elevator_cmd_rad": -0.03 + 0.02 * math.sin(0.17 * k),
                    "aileron_cmd_rad": 0.01 * math.sin(0.11 * k),
                    "rudder_cmd_rad": 0.005 * math.cos(0.07 * k)}) for k in range(60)]


def _autopilot_steps() -> list:
    """Changing measurements; communication steps 0.01, 0.05 and 0.02 s (the
    compensators' discretization is redone at each change)."""
    out = []
    for k in range(120):
        h = 0.01 if k < 50 else 0.05 if k < 90 else 0.02
        out.append((h, {"airspeed_mps": 54.0 + 3.0 * math.sin(0.05 * k),
                        "alpha_rad": 0.03 + 0.01 * math.sin(0.08 * k),
                        "q_radps": 0.02 * math.cos(0.1 * k), "theta_rad": 0.03 + 0.02 * math.sin(0.06 * k),
                        "flight_path_rad": 0.015 * math.sin(0.07 * k), "phi_rad": 0.01 * math.sin(0.2 * k),
                        "p_radps": 0.01 * math.cos(0.2 * k), "r_radps": 0.002, "beta_rad": 0.001,
                        "airspeed_ref_mps": 54.0 if k < 30 else 58.0,
                        "flight_path_ref_rad": 0.0 if k < 60 else 0.02}))
    return out


def shipped_design() -> dict:
    """The Autopilot parameters of scenarios/designs/autopilot_complex.toml, which the
    scenarios flown here name (a record keeps them: a regenerated design changes them)."""
    return _design("autopilot_complex")


def _design(name: str) -> dict:
    """The Autopilot parameters of a shipped design (scenarios/designs)."""
    import tomllib
    with open(ROOT / "scenarios" / "designs" / f"{name}.toml", "rb") as f:
        data = tomllib.load(f)
    table = data.get("parameters", data)
    return {k: float(v) for k, v in table.items() if isinstance(v, (int, float))}


def _closed_loop(fmu_dir: Path, scenario: str, engine: str, autopilot: dict) -> dict:
    """The scenario for 10 s with ``autopilot``'s gains and compensators set (the trim
    values are the trim the master computes, as in any run)."""
    from cruisefmu.api import load_scenario, simulate
    sc = load_scenario(ROOT / "scenarios" / f"{scenario}.toml", fmu_dir=fmu_dir)
    gains = {f"autopilot.{k}": v for k, v in autopilot.items() if "_trim_" not in k}
    result = simulate(sc, swap={"engine": str(fmu_dir / f"{engine}.fmu")}, set=gains,
                      stop_time=10.0)
    assert result.ok, result.message
    every = 10  # 0.1 s of the 0.01 s communication step
    return {"time_s": result.time_s[::every].tolist(),
            **{name: result[name][::every].tolist() for name in result.names}}


ENGINE_MODELS = {"simple": ("simple", {}), "complex": ("complex", {}),
                 "complex off the table": ("complex", OFF_TABLE),
                 "complex, 300 m altitude grid": ("complex", {"altitude_step_m": 300.0}),
                 "complex, scaled": ("complex", {"power_available_scale": 0.87})}
MODEL_GRID = [(throttle, airspeed, altitude)
              for altitude in [-2000.0 + 500.0 * i for i in range(27)] + [2438.0, 10999.9]
              for airspeed in [0.0, 9.99, 10.0, 19.0] + [20.0 + 3.7 * i for i in range(20)] + [95.0]
              for throttle in (0.7,)]


def engine_models() -> dict:
    from cruisefmu_components.engines import make_engine
    out = {}
    for run, (name, params) in ENGINE_MODELS.items():
        engine = make_engine(name, **params)
        values = [engine.evaluate(*point) for point in MODEL_GRID]
        out[run] = {field: [float(getattr(v, field)) for v in values]
                    for field in ("thrust_N", "power_available_W", "propeller_efficiency")}
    return out


def fmu_runs(fmu_dir: Path, autopilot: dict) -> dict:
    """``autopilot``: the Autopilot parameters (a design's) of the runs with an autopilot."""
    fmu_dir = Path(fmu_dir)
    return {
        "EngineSimple": _run_alone(fmu_dir / "EngineSimple.fmu", {}, _engine_steps()),
        "EngineComplex": _run_alone(fmu_dir / "EngineComplex.fmu", {}, _engine_steps()),
        "EngineComplex off the table": _run_alone(fmu_dir / "EngineComplex.fmu", OFF_TABLE,
                                                  _engine_steps()),
        "Airframe": _run_alone(fmu_dir / "Airframe.fmu", {"airspeed_start_mps": 54.0,
                                                          "alpha_start_rad": 0.03,
                                                          "theta_start_rad": 0.03},
                               _airframe_steps()),
        "Autopilot": _run_alone(fmu_dir / "Autopilot.fmu", autopilot,
                                _autopilot_steps()),
        "velocity_step with EngineComplex": _closed_loop(fmu_dir, "velocity_step", "EngineComplex",
                                                         autopilot),
        "flight_path_step with EngineSimple": _closed_loop(fmu_dir, "flight_path_step",
                                                           "EngineSimple", autopilot),
    }


def main(argv=None) -> None:
    sys.path.insert(0, str(ROOT))  # this checkout's code, whatever is installed
    from cruisefmu.fmu_build.build import build
    out = Path((argv or sys.argv[1:])[0])
    with tempfile.TemporaryDirectory() as tmp:
        build(Path(tmp))
        autopilot = shipped_design()
        record = {"autopilot": autopilot, "fmus": fmu_runs(Path(tmp), autopilot),
                  "engines": engine_models()}
    # one line per variable
    text = re.sub(r"\[([^\[\]{}\"]*)\]", lambda m: "[" + " ".join(m.group(1).split()) + "]",
                  json.dumps(record, indent=1))
    out.write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
