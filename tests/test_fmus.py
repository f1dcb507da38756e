"""The four FMUs as a user's FMI tool sees them: build, conformance, units and
structure, numbers against the model functions, FMU state, bad input, isolation.

Each FMU is driven through fmpy's FMU2Slave API (instantiate, setupExperiment,
initialization, setReal, doStep, getReal) exactly as a co-simulation master
does. FMUs are built once per session (``fmu_dir`` in conftest.py) and each is
unzipped once (``unzipped``); an instance costs a few milliseconds.
"""
from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile
from itertools import count
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException, calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from cruisefmu_components import actuators
from cruisefmu_components import airframe as af
from cruisefmu_components.autopilot import AutopilotParams, Compensator, Measurements, commands
from cruisefmu_components.engines import ComplexEngine, SimpleEngine, SimpleEngineParams
from cruisefmu_components.integrator import advance
from cruisefmu.fmu_build.build import build, code_hash
from cruisefmu.provenance import sha256_of
from cruisefmu.flight.plant import Aircraft
from cruisefmu.flight.trim import trim

from helpers.fmu_checks import assert_checkers_clean

MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
ENGINES = {"EngineSimple": SimpleEngine(), "EngineComplex": ComplexEngine()}
FMI2_DISCARD = 2
REPO = Path(__file__).resolve().parents[1]

# --------------------------------------------------------------------------- harness
# One logger for every instance, kept alive for the whole process. It is a plain
# ctypes callback (no fmpy.logging.addLoggerProxy: that proxy keeps a single
# process-wide target, so registering a test logger would redirect every other
# fmpy user's messages). Messages of these FMUs never contain '%' (see
# components/slaves/base.py), so the unformatted string is the message.
LOG: list[tuple[str, int, str, str]] = []


def _log(env, instance, status, category, message):
    LOG.append(((instance or b"").decode(), status, (category or b"").decode(),
                (message or b"").decode()))


_LOGGER = fmi2CallbackLoggerTYPE(_log)
CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = _LOGGER
CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
_names = count()


class Instance:
    """One FMU instance: parameters/start inputs are set in initialization mode."""

    def __init__(self, unzipped, model: str, **start: float):
        self.md = unzipped[model][1]
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.output_names = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.name = f"{model}_{next(_names)}"
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipped[model][0],
                               modelIdentifier=model, instanceName=self.name)
        self.slave.instantiate(callbacks=CALLBACKS, loggingOn=True)
        _dedupe_sys_path()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.set(**start)
        self.slave.exitInitializationMode()
        self.time = 0.0

    def set(self, **values: float) -> None:
        if values:
            self.slave.setReal([self.vr[n] for n in values], [float(v) for v in values.values()])

    def get(self, *names: str) -> list[float]:
        return list(self.slave.getReal([self.vr[n] for n in names]))

    def outputs(self) -> dict[str, float]:
        return dict(zip(self.output_names, self.get(*self.output_names)))

    def step(self, h: float) -> None:
        self.slave.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def run(self, n: int, h: float) -> list[list[float]]:
        """n steps; all outputs after each one."""
        rows = []
        for _ in range(n):
            self.step(h)
            rows.append(self.get(*self.output_names))
        return rows

    def messages(self) -> list[tuple[int, str, str]]:
        return [(s, c, m) for name, s, c, m in LOG if name == self.name]

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _dedupe_sys_path() -> None:
    """pythonfmu inserts the resources folder into sys.path at every
    instantiation; keep one entry per folder so this process's imports stay fast."""
    seen: set[str] = set()
    sys.path[:] = [p for p in sys.path if not (p in seen or seen.add(p))]


@pytest.fixture(scope="session")
def unzipped(fmu_dir, tmp_path_factory):
    """model -> (unzip folder, fmpy model description), each FMU extracted once."""
    root = tmp_path_factory.mktemp("unzipped")
    return {m: (extract(str(fmu_dir / f"{m}.fmu"), str(root / m)),
                read_model_description(str(fmu_dir / f"{m}.fmu"))) for m in MODELS}


def _xml(fmu: Path) -> ET.Element:
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


@pytest.fixture(scope="module")
def trim_point():
    return trim(Aircraft.with_engine("complex"), 54.0, 2438.0)


def _trim_start(point) -> dict[str, float]:
    return {"airspeed_start_mps": point.airspeed_mps, "alpha_start_rad": point.alpha_rad,
            "theta_start_rad": point.theta_rad, "altitude_start_m": point.altitude_m,
            "elevator_start_rad": point.elevator_rad, "thrust_N": point.thrust_N,
            "elevator_cmd_rad": point.elevator_rad}


# --------------------------------------------------------------------------- build
def test_build_writes_four_fmus_each_with_its_binary_and_bundled_code(fmu_dir, unzipped):
    assert sorted(p.name for p in fmu_dir.glob("*.fmu")) == sorted(f"{m}.fmu" for m in MODELS)
    bundles = set()
    for model in MODELS:
        with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as z:
            names = set(z.namelist())
        md = read_model_description(str(fmu_dir / f"{model}.fmu"))
        assert md.coSimulation.modelIdentifier == model
        assert {"modelDescription.xml", f"binaries/linux64/{model}.so",
                "resources/slavemodule.txt"} <= names
        assert not any("__pycache__" in n for n in names)
        (bundle,) = {n.split("/")[1] for n in names if n.startswith("resources/cruisefmu_bundle_")}
        assert {f"resources/{bundle}/engines.py",
                f"resources/{bundle}/data/simonini_victor1plus.csv"} <= names
        # the bundle is named by the hash of exactly the code it holds
        unpacked = Path(unzipped[model][0]) / "resources" / bundle
        assert bundle == f"cruisefmu_bundle_{code_hash(unpacked)}"
        bundles.add(bundle)
    assert len(bundles) == 1


def test_two_builds_of_one_source_are_the_same_bytes_and_keep_guids(tmp_path, monkeypatch):
    """What `make demo` twice does: the same FMU files, SHA-256 for SHA-256 (the time
    recorded is SOURCE_DATE_EPOCH, or the commit's date in a clean checkout)."""
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1781690400")
    build(tmp_path / "first")
    again = build(tmp_path / "second")
    assert [p.name for p in again] == [f"{m}.fmu" for m in MODELS]
    guids = set()
    for model in MODELS:
        first, second = tmp_path / "first" / f"{model}.fmu", tmp_path / "second" / f"{model}.fmu"
        assert sha256_of(first) == sha256_of(second), model
        md = read_model_description(str(first))
        assert md.generationDateAndTime == "2026-06-17T10:00:00Z"
        assert md.guid == read_model_description(str(second)).guid
        guids.add(md.guid)
    assert len(guids) == 4


def test_code_hash_depends_on_content_not_location(tmp_path):
    copy = tmp_path / "components"
    shutil.copytree(REPO / "components", copy)
    assert code_hash(copy) == code_hash()
    (copy / "integrator.py").write_text((copy / "integrator.py").read_text() + "\n# changed\n")
    assert code_hash(copy) != code_hash()


# --------------------------------------------------------------------------- conformance
@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validation_and_fmutool_check_are_clean(fmu_dir, model):
    assert_checkers_clean(fmu_dir / f"{model}.fmu")


# --------------------------------------------------------------------------- units, structure
SI_SUFFIX = {  # name suffix -> unit; longest suffix wins
    "_mps": "m/s", "_radps": "rad/s", "_per_s": "1/s", "_rad": "rad", "_norm": "1", "_kg": "kg",
    "_m": "m", "_N": "N", "_W": "W", "_s": "s",
}
BASE = {"m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1}, "1/s": {"s": -1},
        "rad": {"rad": 1}, "1": {}, "kg": {"kg": 1}, "m": {"m": 1},
        "N": {"kg": 1, "m": 1, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3}, "s": {"s": 1}}


def _suffix_unit(name: str):
    for suffix in sorted(SI_SUFFIX, key=len, reverse=True):
        if name.endswith(suffix):
            return SI_SUFFIX[suffix]
    return None


@pytest.mark.parametrize("model", MODELS)
def test_every_real_port_declares_the_unit_of_its_si_suffix_and_units_are_defined(fmu_dir, model):
    root = _xml(fmu_dir / f"{model}.fmu")
    used = set()
    for sv in root.iter("ScalarVariable"):
        name, real = sv.get("name"), sv.find("Real")
        assert real is not None, name
        unit, expected = real.get("unit"), _suffix_unit(name)
        if sv.get("causality") in ("input", "output") and expected is None:
            expected = "1"                 # a port without SI suffix is dimensionless
        if expected is not None:
            assert unit == expected, (name, unit)
        if unit is not None:
            used.add(unit)
    defined = {}
    for u in root.find("UnitDefinitions"):
        base = u.find("BaseUnit")
        defined[u.get("name")] = {} if base is None else {k: int(v) for k, v in base.attrib.items()}
    assert set(defined) == used
    for unit, exponents in defined.items():
        assert exponents == BASE[unit], unit


@pytest.mark.parametrize("model", MODELS)
def test_model_structure_lists_every_output_in_outputs_and_initial_unknowns(fmu_dir, model):
    root = _xml(fmu_dir / f"{model}.fmu")
    variables = list(root.find("ModelVariables"))
    outputs = {str(i) for i, sv in enumerate(variables, 1) if sv.get("causality") == "output"}
    structure = root.find("ModelStructure")
    listed = [u.get("index") for u in structure.find("Outputs")]
    initial = [u.get("index") for u in structure.find("InitialUnknowns")]
    assert sorted(listed) == sorted(outputs) and len(listed) == len(outputs)
    assert sorted(initial) == sorted(outputs)
    inputs = {str(i) for i, sv in enumerate(variables, 1) if sv.get("causality") == "input"}
    for u in structure.find("Outputs"):
        assert set(u.get("dependencies", "").split()) <= inputs


@pytest.mark.parametrize("before_setup", [True, False], ids=["before setup", "after setup"])
@pytest.mark.parametrize("model", MODELS)
def test_inputs_and_parameters_set_before_initialization_are_kept_through_it(unzipped, model,
                                                                            before_setup):
    """FMI 2.0 lets a host set an input or parameter with a start value in the instantiated
    state (fmpy's ``start_values`` does, after fmi2SetupExperiment); the value read back
    after initialization is the one set, not the start value."""
    md = unzipped[model][1]
    values = {}
    for v in md.modelVariables:
        if v.causality in ("input", "parameter") and v.type == "Real" and v.start is not None:
            x = 1.01 * float(v.start) + 1e-3
            values[v.valueReference] = min(float(v.max or x), max(float(v.min or x), x))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped[model][0], modelIdentifier=model,
                      instanceName=f"{model}_{next(_names)}")
    slave.instantiate(callbacks=CALLBACKS)
    try:
        if before_setup:
            slave.setReal(list(values), list(values.values()))
        slave.setupExperiment(startTime=0.0)
        if not before_setup:
            slave.setReal(list(values), list(values.values()))
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        assert slave.getReal(list(values)) == list(values.values())
    finally:
        slave.terminate()
        slave.freeInstance()


@pytest.mark.parametrize("model", ["EngineSimple", "EngineComplex"])
def test_engine_outputs_depend_directly_on_airspeed_and_altitude_only(unzipped, model):
    md = unzipped[model][1]
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert deps == {"thrust_N": {"airspeed_mps", "altitude_m"},
                    "power_available_W": {"airspeed_mps", "altitude_m"},
                    "propeller_efficiency_norm": {"airspeed_mps", "altitude_m"},
                    "throttle_position_norm": set()}


@pytest.mark.parametrize("model", MODELS)
def test_outputs_react_to_an_input_before_a_step_only_where_a_dependency_is_declared(unzipped,
                                                                                   model):
    """A master orders its calls by the declared direct feedthrough: an output
    that changes with an input without a doStep must declare that input."""
    md = unzipped[model][1]
    declared = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    changed_any = set()
    with Instance(unzipped, model) as fmu:
        for v in inputs:
            start = float(v.start)
            before = fmu.outputs()
            fmu.set(**{v.name: start + (0.02 if abs(start) < 1 else 0.02 * start)})
            after = fmu.outputs()
            fmu.set(**{v.name: start})
            for out in before:
                if after[out] != before[out]:
                    assert v.name in declared[out], (out, v.name)
                    changed_any.add(out)
    expected_feedthrough = {"EngineSimple": {"thrust_N", "power_available_W"},
                            "EngineComplex": {"thrust_N", "power_available_W",
                                              "propeller_efficiency_norm"},
                            "Airframe": {"load_factor_x"},
                            "Autopilot": {"elevator_cmd_rad", "throttle_cmd_norm",
                                          "aileron_cmd_rad", "rudder_cmd_rad"}}[model]
    assert changed_any == expected_feedthrough


ENGINE_CONTRACT = {
    "throttle_norm": ("input", "1"), "airspeed_mps": ("input", "m/s"), "altitude_m": ("input", "m"),
    "thrust_N": ("output", "N"), "power_available_W": ("output", "W"),
    "propeller_efficiency_norm": ("output", "1"), "throttle_position_norm": ("output", "1"),
}


@pytest.mark.parametrize("model", ["EngineSimple", "EngineComplex"])
def test_both_engines_share_one_port_contract(unzipped, model):
    md = unzipped[model][1]
    ports = {v.name: (v.causality, v.unit) for v in md.modelVariables
             if v.causality in ("input", "output")}
    assert ports == ENGINE_CONTRACT
    assert all(v.type == "Real" and v.variability == "continuous" for v in md.modelVariables
               if v.causality in ("input", "output"))


# --------------------------------------------------------------------------- engines
ENGINE_POINTS = [(0.3, 30.0, 500.0), (0.6, 54.0, 2438.0), (1.0, 80.0, 6000.0),
                 (0.45, 5.0, 0.0), (0.8, 40.0, 11000.0)]


@pytest.mark.parametrize("model", ["EngineSimple", "EngineComplex"])
@pytest.mark.parametrize("throttle,speed,altitude", ENGINE_POINTS)
def test_engine_outputs_equal_the_model_function_from_initialization_on(unzipped, model,
                                                                        throttle, speed, altitude):
    want = ENGINES[model].evaluate(throttle, speed, altitude)
    with Instance(unzipped, model, throttle_start_norm=throttle, throttle_norm=throttle,
                  airspeed_mps=speed, altitude_m=altitude) as fmu:
        names = ("thrust_N", "power_available_W", "propeller_efficiency_norm",
                 "throttle_position_norm")
        expected = [want.thrust_N, want.power_available_W, want.propeller_efficiency, throttle]
        assert fmu.get(*names) == pytest.approx(expected, rel=1e-12, abs=1e-12)  # before any step
        fmu.run(5, 0.1)
        assert fmu.get(*names) == pytest.approx(expected, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("model", ["EngineSimple", "EngineComplex"])
def test_engine_throttle_actuator_settles_on_the_command_and_thrust_follows_the_model(unzipped,
                                                                                     model):
    with Instance(unzipped, model, throttle_start_norm=0.2, throttle_norm=0.85,
                  airspeed_mps=60.0, altitude_m=1500.0) as fmu:
        rows = fmu.run(30, 0.1)
        position = [r[fmu.output_names.index("throttle_position_norm")] for r in rows]
        assert all(b >= a for a, b in zip(position, position[1:]))      # monotone, no overshoot
        assert position[0] == pytest.approx(0.2 + 0.1 * 2.0, abs=1e-9)  # rate limit 2/s
        assert position[-1] == pytest.approx(0.85, abs=1e-9)
        want = ENGINES[model].evaluate(position[-1], 60.0, 1500.0)
        assert fmu.get("thrust_N", "power_available_W") == \
            pytest.approx([want.thrust_N, want.power_available_W], rel=1e-12)


def _settled_thrust(unzipped, model, command, speed=54.0, altitude=2438.0):
    with Instance(unzipped, model, throttle_start_norm=0.5, throttle_norm=command,
                  airspeed_mps=speed, altitude_m=altitude) as fmu:
        fmu.run(30, 0.1)
        return fmu.get("thrust_N", "throttle_position_norm")


@pytest.mark.parametrize("model", ["EngineSimple", "EngineComplex"])
def test_throttle_command_outside_0_1_saturates_in_the_actuator(unzipped, model):
    over, full = _settled_thrust(unzipped, model, 1.7), _settled_thrust(unzipped, model, 1.0)
    assert over == full
    assert full[0] == pytest.approx(ENGINES[model].evaluate(1.0, 54.0, 2438.0).thrust_N, rel=1e-9)
    under = _settled_thrust(unzipped, model, -0.4)
    assert under == pytest.approx([0.0, 0.0], abs=1e-9)
    description = {v.name: v.description for v in unzipped[model][1].modelVariables}
    assert "saturates" in description["throttle_norm"]


# --------------------------------------------------------------------------- airframe
def test_airframe_outputs_after_initialization_are_the_air_data_of_the_trim(unzipped, trim_point):
    x = trim_point.state()
    ad = af.air_data(x)
    forces, _ = af.forces_and_moments(x, trim_point.thrust_N, trim_point.elevator_rad, 0.0, 0.0,
                                      af.AirframeParams())
    nx, ny, nz = af.load_factors(x, forces, trim_point.thrust_N, af.AirframeParams())
    with Instance(unzipped, "Airframe", **_trim_start(trim_point)) as fmu:
        out = fmu.outputs()
    expected = {"airspeed_mps": ad.airspeed_mps, "alpha_rad": ad.alpha_rad, "beta_rad": 0.0,
                "theta_rad": trim_point.theta_rad, "altitude_m": 2438.0,
                "flight_path_rad": af.flight_path_angle(x), "p_radps": 0.0, "q_radps": 0.0,
                "r_radps": 0.0, "phi_rad": 0.0, "psi_rad": 0.0, "north_m": 0.0, "east_m": 0.0,
                "elevator_rad": trim_point.elevator_rad, "aileron_rad": 0.0, "rudder_rad": 0.0,
                "load_factor_x": nx, "load_factor_y": ny, "load_factor_z": nz}
    assert out == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert out["airspeed_mps"] == pytest.approx(54.0, rel=1e-14)
    assert out["alpha_rad"] == pytest.approx(trim_point.alpha_rad, rel=1e-12)
    assert out["flight_path_rad"] == pytest.approx(0.0, abs=1e-14)
    # steady level flight: specific force balances gravity, n = (sin theta, 0, -cos theta)
    theta = trim_point.theta_rad
    assert (out["load_factor_x"], out["load_factor_z"]) == \
        pytest.approx((math.sin(theta), -math.cos(theta)), abs=1e-9)


def test_airframe_started_at_trim_stays_trimmed_for_5_s(unzipped, trim_point):
    with Instance(unzipped, "Airframe", **_trim_start(trim_point)) as fmu:
        start = fmu.outputs()
        fmu.run(100, 0.05)
        end = fmu.outputs()
    assert fmu.time == pytest.approx(5.0)
    assert end["airspeed_mps"] == pytest.approx(54.0, abs=1e-6)
    assert end["alpha_rad"] == pytest.approx(start["alpha_rad"], abs=1e-8)
    assert end["theta_rad"] == pytest.approx(start["theta_rad"], abs=1e-8)
    assert end["q_radps"] == pytest.approx(0.0, abs=1e-8)
    assert end["altitude_m"] == pytest.approx(2438.0, abs=1e-5)
    assert end["elevator_rad"] == start["elevator_rad"]
    assert end["north_m"] == pytest.approx(54.0 * 5.0, rel=1e-9)


def _airframe_in_process(point, commands_rad, n, h):
    """Airframe + surface actuators integrated with components.integrator."""
    params = af.AirframeParams()
    acts = (actuators.ELEVATOR, actuators.AILERON, actuators.RUDDER)
    x = np.concatenate([point.state(), [point.elevator_rad, 0.0, 0.0]])

    def f(t, x):
        dx = np.empty(15)
        dx[:12] = af.derivatives(x[:12], point.thrust_N, x[12], x[13], x[14], params)
        for i, (act, cmd) in enumerate(zip(acts, commands_rad)):
            dx[12 + i] = act.derivative(x[12 + i], cmd)
        return dx

    rows = []
    for k in range(n):
        x = advance(f, k * h, x, h, 0.005)
        ad = af.air_data(x[:12])
        rows.append({"airspeed_mps": ad.airspeed_mps, "alpha_rad": ad.alpha_rad,
                     "q_radps": x[af.Q], "theta_rad": x[af.THETA],
                     "altitude_m": -x[af.DOWN], "flight_path_rad": af.flight_path_angle(x[:12]),
                     "elevator_rad": x[12], "north_m": x[af.NORTH]})
    return rows


def test_airframe_elevator_step_matches_in_process_integration(unzipped, trim_point):
    step = math.radians(-1.0)
    cmd = trim_point.elevator_rad + step
    n, h = 40, 0.05
    expected = _airframe_in_process(trim_point, (cmd, 0.0, 0.0), n, h)
    with Instance(unzipped, "Airframe", integration_step_s=0.005, **_trim_start(trim_point)) as fmu:
        fmu.set(elevator_cmd_rad=cmd)
        got = [dict(zip(fmu.output_names, row)) for row in fmu.run(n, h)]
    for g, e in zip(got, expected):
        for key, value in e.items():
            assert g[key] == pytest.approx(value, rel=1e-12, abs=1e-13), key
    # first-order actuator, tau = 0.05 s, not rate limited for a 1 deg step
    assert got[0]["elevator_rad"] - trim_point.elevator_rad == \
        pytest.approx(step * (1.0 - math.exp(-1.0)), rel=1e-5)
    # trailing edge up (Cm_de < 0): nose pitches up, the aircraft climbs
    assert max(r["q_radps"] for r in got[:10]) > 0.01
    assert got[-1]["flight_path_rad"] > 0.0


# --------------------------------------------------------------------------- autopilot
AP_PARAMS = AutopilotParams(airspeed_trim_mps=54.0, alpha_trim_rad=0.0145, theta_trim_rad=0.0145,
                            elevator_trim_rad=-0.0564, throttle_trim_norm=0.497,
                            k_elevator_airspeed=0.01, k_elevator_alpha=-0.3, k_elevator_q=-0.2,
                            k_elevator_theta=-0.5, k_throttle_airspeed=0.05,
                            k_throttle_alpha=0.1, k_throttle_q=0.02, k_throttle_theta=0.3,
                            k_aileron_phi=0.6, k_aileron_p=0.15, k_rudder_r=0.35,
                            k_rudder_beta=0.2)
AP_INPUTS = {"airspeed_mps": 52.5, "alpha_rad": 0.02, "beta_rad": 0.01, "p_radps": 0.03,
             "q_radps": -0.02, "r_radps": 0.015, "phi_rad": 0.05, "theta_rad": 0.03,
             "flight_path_rad": 0.01}
AP_REFS = {"airspeed_ref_mps": 54.0, "flight_path_ref_rad": 0.02}
AP_OUTPUTS = ("elevator_cmd_rad", "throttle_cmd_norm", "aileron_cmd_rad", "rudder_cmd_rad")


def _ap_parameters(p: AutopilotParams) -> dict[str, float]:
    return {name: getattr(p, name) for name in AutopilotParams.names()}


def test_autopilot_inputs_are_the_measurements_of_the_control_law():
    """The slave passes itself as the Measurements of components.autopilot.commands."""
    from cruisefmu_components.slaves.autopilot import MEASURED
    assert tuple(MEASURED) == Measurements._fields


def test_autopilot_outputs_equal_the_control_law_with_its_compensators(unzipped):
    p = AP_PARAMS
    m = Measurements(**AP_INPUTS)
    gamma, speed = Compensator(*p.gamma_tf), Compensator(*p.speed_tf)
    e_gamma = AP_REFS["flight_path_ref_rad"] - AP_INPUTS["flight_path_rad"]
    e_speed = AP_REFS["airspeed_ref_mps"] - AP_INPUTS["airspeed_mps"]
    h = 0.05
    with Instance(unzipped, "Autopilot", **_ap_parameters(p), **AP_INPUTS, **AP_REFS) as fmu:
        for k in range(20):
            want = commands(p, m, AP_REFS["airspeed_ref_mps"], AP_REFS["flight_path_ref_rad"],
                            gamma.output(e_gamma), speed.output(e_speed))
            assert fmu.get(*AP_OUTPUTS) == pytest.approx(list(want), rel=1e-12, abs=1e-15), k
            fmu.step(h)
            gamma.advance(e_gamma, h)
            speed.advance(e_speed, h)
        assert any(v != 0.0 for v in gamma.x) and any(v != 0.0 for v in speed.x)
        # lateral hold: pure proportional on the current measurements
        assert fmu.get("aileron_cmd_rad", "rudder_cmd_rad") == pytest.approx(
            [-(0.6 * 0.05 + 0.15 * 0.03), -(0.35 * 0.015 + 0.2 * 0.01)], rel=1e-12)


# --------------------------------------------------------------------------- FMU state
def _state_setup(model, trim_point):
    """(start values, inputs set after initialization, watched output) with moving internals."""
    if model.startswith("Engine"):
        return ({"throttle_start_norm": 0.2, "throttle_norm": 0.9, "airspeed_mps": 50.0,
                 "altitude_m": 1000.0}, {}, "throttle_position_norm")
    if model == "Airframe":
        return (_trim_start(trim_point),
                {"elevator_cmd_rad": trim_point.elevator_rad - 0.03, "aileron_cmd_rad": 0.02},
                "elevator_rad")
    return ({**_ap_parameters(AP_PARAMS), **AP_INPUTS, **AP_REFS}, {}, "elevator_cmd_rad")


@pytest.mark.parametrize("model", MODELS)
def test_fmu_state_get_set_and_serialize_replay_bit_identically(unzipped, trim_point, model):
    md = unzipped[model][1]
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    start, later, watched = _state_setup(model, trim_point)
    n, h = 10, 0.02
    with Instance(unzipped, model, **start) as fmu:
        fmu.set(**later)
        fmu.run(3, h)
        t0 = fmu.time
        state = fmu.slave.getFMUstate()
        first = fmu.run(n, h)
        column = [row[fmu.output_names.index(watched)] for row in first]
        assert len(set(column)) == n          # internals really move during the replay
        fmu.slave.setFMUstate(state)
        fmu.time = t0
        assert fmu.run(n, h) == first
        blob = fmu.slave.serializeFMUstate(state)
        fmu.slave.freeFMUstate(state)
        fmu.set(**{k: 0.0 for k in later})    # disturb, then restore from bytes
        fmu.run(2, h)
        restored = fmu.slave.deSerializeFMUstate(blob)
        fmu.slave.setFMUstate(restored)
        fmu.slave.freeFMUstate(restored)
        fmu.time = t0
        assert fmu.run(n, h) == first
    with Instance(unzipped, model) as fresh:     # another instance, default parameters
        restored = fresh.slave.deSerializeFMUstate(blob)
        fresh.slave.setFMUstate(restored)
        fresh.slave.freeFMUstate(restored)
        fresh.time = t0
        assert fresh.run(n, h) == first


# --------------------------------------------------------------------------- bad input
FMI2_ERROR = 3
NON_FINITE_INPUTS = [("EngineSimple", "airspeed_mps", math.nan), ("EngineComplex", "airspeed_mps",
                     math.inf), ("EngineSimple", "throttle_norm", math.nan),
                     ("EngineComplex", "altitude_m", -math.inf), ("Airframe", "thrust_N", math.nan),
                     ("Autopilot", "q_radps", math.nan)]
BAD_ENGINE_INPUTS = [("airspeed_mps", -5.0), ("altitude_m", 20000.0)]


def _errors(fmu) -> list[str]:
    return [m for s, c, m in fmu.messages() if s == FMI2_ERROR]


@pytest.mark.parametrize("model,name,value", NON_FINITE_INPUTS)
def test_a_non_finite_input_is_refused_by_set_real_and_changes_nothing(unzipped, trim_point, model,
                                                                       name, value):
    start = _trim_start(trim_point) if model == "Airframe" else {}
    with Instance(unzipped, model, **start) as fmu:
        fmu.step(0.05)
        before, inputs = fmu.outputs(), fmu.get(name)
        with pytest.raises(FMICallException) as exc:
            fmu.set(**{name: value})
        assert exc.value.status == FMI2_ERROR
        assert f"{name}={value!r} is not a finite number" in _errors(fmu)[-1]
        assert fmu.get(name) == inputs and fmu.outputs() == before   # nothing was written
        fmu.step(0.05)                                                  # and the FMU steps on


@pytest.mark.parametrize("model", ["EngineSimple", "EngineComplex"])
@pytest.mark.parametrize("name,value", BAD_ENGINE_INPUTS)
def test_an_engine_input_outside_the_model_gives_no_outputs_and_a_discarded_step(unzipped, model,
                                                                                 name, value):
    """Finite but outside the model (negative airspeed, 20 km): fmi2GetReal of the outputs is
    fmi2Error (no stale values), fmi2DoStep is fmi2Discard naming the input; the FMU state
    saved before the step brings the instance back."""
    with Instance(unzipped, model, throttle_start_norm=0.4, throttle_norm=0.7) as fmu:
        fmu.step(0.1)
        before, saved = fmu.outputs(), fmu.slave.getFMUstate()
        fmu.set(**{name: value})
        with pytest.raises(FMICallException) as exc:
            fmu.outputs()
        assert exc.value.status == FMI2_ERROR
        assert f"{name}={value!r}" in _errors(fmu)[-1], fmu.messages()
        with pytest.raises(FMICallException) as exc:
            fmu.step(0.1)
        assert exc.value.status == FMI2_DISCARD
        discards = [m for s, c, m in fmu.messages() if s == FMI2_DISCARD]
        assert discards[-1].startswith(f"{fmu.name} at t=") and f"{name}={value!r}" in discards[-1]
        with pytest.raises(FMICallException):       # stepFailed: no step without a restore
            fmu.step(0.1)
        fmu.slave.setFMUstate(saved)
        fmu.slave.freeFMUstate(saved)
        assert fmu.outputs() == before               # the discarded step left the actuator alone
        fmu.step(0.1)
        position = fmu.get("throttle_position_norm")[0]
        assert position > before["throttle_position_norm"]
        assert fmu.get("thrust_N")[0] == pytest.approx(
            ENGINES[model].evaluate(position, 54.0, 2438.0).thrust_N, rel=1e-12)


def test_a_low_speed_floor_of_zero_is_refused_with_its_range(unzipped):
    """T = P/V is singular at V = 0: the floor min_airspeed_mps must stay >= 1 m/s."""
    fmu = FMU2Slave(guid=unzipped["EngineSimple"][1].guid, unzipDirectory=unzipped["EngineSimple"][0],
                    modelIdentifier="EngineSimple", instanceName="floor")
    fmu.instantiate(callbacks=CALLBACKS, loggingOn=True)
    vr = {v.name: v.valueReference for v in unzipped["EngineSimple"][1].modelVariables}
    fmu.setupExperiment(startTime=0.0)
    with pytest.raises(FMICallException) as exc:
        fmu.setReal([vr["min_airspeed_mps"]], [0.0])
    assert exc.value.status == FMI2_ERROR
    message = [m for n, s, c, m in LOG if n == "floor" and s == FMI2_ERROR][-1]
    assert "min_airspeed_mps=0.0 is outside its range [1, 100] m/s" in message
    fmu.freeInstance()


# --------------------------------------------------------------------------- isolation
def _run_python(code: str, cwd: Path, timeout=300) -> dict:
    """A fresh interpreter (the project is installed in it), run outside the repository."""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=timeout, cwd=cwd)
    assert res.returncode == 0, res.stdout + res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_fmus_of_two_code_versions_run_their_own_code_side_by_side(fmu_dir, tmp_path):
    alt_src = tmp_path / "src" / "components"
    shutil.copytree(REPO / "components", alt_src, ignore=shutil.ignore_patterns("__pycache__"))
    engines_py = alt_src / "engines.py"
    default = SimpleEngineParams().propeller_efficiency
    assert default != 0.7
    text, n = re.subn(r"propeller_efficiency: float = [0-9.]+", "propeller_efficiency: float = 0.7",
                      engines_py.read_text())
    assert n == 1
    engines_py.write_text(text)
    alt_dir = tmp_path / "alt"
    build(alt_dir, only=("EngineSimple",), components_dir=alt_src)
    original, altered = fmu_dir / "EngineSimple.fmu", alt_dir / "EngineSimple.fmu"
    assert read_model_description(str(original)).guid != read_model_description(str(altered)).guid

    code = textwrap.dedent(f"""
        import importlib.util, json, sys
        import cruisefmu_components.engines as installed
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        slaves, dirs = {{}}, {{}}
        for tag, path in (("original", {str(original)!r}), ("altered", {str(altered)!r})):
            md = read_model_description(path)
            dirs[tag] = str(extract(path))
            s = FMU2Slave(guid=md.guid, unzipDirectory=dirs[tag], modelIdentifier="EngineSimple",
                          instanceName=tag)
            s.instantiate()
            vr = {{v.name: v.valueReference for v in md.modelVariables}}
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.setReal([vr["throttle_start_norm"], vr["throttle_norm"], vr["airspeed_mps"],
                       vr["altitude_m"]], [0.6, 0.6, 54.0, 2438.0])
            s.exitInitializationMode()
            slaves[tag] = (s, vr)
        out = {{}}
        for tag, (s, vr) in slaves.items():       # both alive: interleave the calls
            s.doStep(0.0, 0.5)
        for tag, (s, vr) in slaves.items():
            out[tag] = s.getReal([vr["thrust_N"], vr["propeller_efficiency_norm"]])
        bundles = {{m.split(".")[0] for m in sys.modules if m.startswith("cruisefmu_bundle_")}}
        files = {{b: sys.modules[b + ".engines"].__file__ for b in bundles}}
        spec = importlib.util.spec_from_file_location(
            "alt_components", {str(alt_src / "__init__.py")!r},
            submodule_search_locations=[{str(alt_src)!r}])
        alt = importlib.util.module_from_spec(spec)
        sys.modules["alt_components"] = alt
        spec.loader.exec_module(alt)
        import alt_components.engines as alt_engines
        for s, _ in slaves.values():
            s.terminate(); s.freeInstance()
        print(json.dumps({{
            "fmu": out, "dirs": dirs, "bundle_files": files,
            "expected_altered": alt_engines.SimpleEngine().evaluate(0.6, 54.0, 2438.0).thrust_N,
            "installed_file": installed.__file__,
            "installed_is_loaded": sys.modules["cruisefmu_components.engines"] is installed,
            "installed_efficiency": installed.SimpleEngineParams().propeller_efficiency,
            "installed_thrust": installed.SimpleEngine().evaluate(0.6, 54.0, 2438.0).thrust_N,
        }}))
    """)
    r = _run_python(code, tmp_path)
    want_original = SimpleEngine().evaluate(0.6, 54.0, 2438.0).thrust_N
    want_altered = SimpleEngine(SimpleEngineParams(propeller_efficiency=0.7)).evaluate(
        0.6, 54.0, 2438.0).thrust_N
    assert r["fmu"]["original"] == pytest.approx([want_original, default], rel=1e-12)
    assert r["fmu"]["altered"] == pytest.approx([want_altered, 0.7], rel=1e-12)
    assert r["expected_altered"] == pytest.approx(want_altered, rel=1e-12)
    # each FMU imported its own bundle from its own unzip folder, nothing else
    with zipfile.ZipFile(original) as z:
        original_bundle = z.read("resources/slavemodule.txt").decode().replace(
            "engine_simple_", "cruisefmu_bundle_")
    bundles = {original_bundle: "original",
               f"cruisefmu_bundle_{code_hash(alt_src)}": "altered"}
    assert set(r["bundle_files"]) == set(bundles)
    for bundle, tag in bundles.items():
        assert Path(r["bundle_files"][bundle]).is_relative_to(r["dirs"][tag])
    # the installed package is untouched
    assert Path(r["installed_file"]) == REPO / "components" / "engines.py"
    assert r["installed_is_loaded"] and r["installed_efficiency"] == default
    assert r["installed_thrust"] == pytest.approx(want_original, rel=1e-15)


def test_each_fmu_can_be_instantiated_200_times_in_one_process(fmu_dir, tmp_path):
    """The slave module's dict keeps a reference count equal to the references it really
    has over 200 instantiations (pythonfmu 0.7's binary lost one per instantiation, which
    REFCOUNT_PIN in cruisefmu.fmu_build.build makes up for in the fallback build; the native runtime
    imports the module once and loses none). A shortfall is a use-after-free once the
    module is released."""
    code = textwrap.dedent(f"""
        import gc, json, sys, types
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        def held(obj):
            # references held by objects, not by the frames of this call
            n = 0
            for r in gc.get_referrers(obj):
                if isinstance(r, list):
                    for x in r:
                        n += x is obj
                elif isinstance(r, dict):
                    for v in r.values():
                        n += v is obj
                elif not isinstance(r, types.FrameType):
                    n += 1
            return n

        out = {{}}
        for model in {list(MODELS)!r}:
            path = {str(fmu_dir)!r} + "/" + model + ".fmu"
            md = read_model_description(path)
            d = extract(path)
            first = md.modelVariables[[v.causality for v in md.modelVariables].index("output")]
            values = []
            s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=model)
            for i in range(200):           # one library handle, 200 instances one after another
                s.instantiate()
                if i % 50 == 0 or i == 199:
                    s.setupExperiment(startTime=0.0)
                    s.enterInitializationMode(); s.exitInitializationMode()
                    s.doStep(0.0, 0.1)
                    values.append(s.getReal([first.valueReference])[0])
                    s.terminate()
                s.fmi2FreeInstance(s.component)
            s.freeLibrary()
            ns = sys.modules[open(f"{{d}}/resources/slavemodule.txt").read().strip()].__dict__
            count = sys.getrefcount(ns) - 1
            out[model] = {{"values": values, "refcount": count, "references": held(ns)}}
            del ns
        print(json.dumps(out))
    """)
    r = _run_python(code, tmp_path)
    for model, got in r.items():
        assert len(got["values"]) == 5 and len(set(got["values"])) == 1, (model, got)
        assert got["refcount"] == got["references"], (model, got)
