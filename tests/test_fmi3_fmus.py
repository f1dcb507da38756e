"""The FMI 3.0 builds of the four FMUs (``cruisefmu build --fmi-version 3``) as an FMI 3.0
tool sees them, against their FMI 2.0 twins: the archive (both interfaces, terminals,
documentation), fmpy's and fmutool's checks, every variable and dependency read back the
same, the instantiation token, and the same numbers in fmpy as Co-Simulation (to 1e-12 at
the same step) and as Model Exchange (CVode, within its tolerance); the end of the
simulation in a step, a retried discarded step and the FMU state through fmpy's FMU3Slave.

FMUs are built once per session (``fmu_dir``, ``fmu3_dir`` in conftest.py)."""
from __future__ import annotations

import json
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

from cruisefmu.flight.plant import Aircraft
from cruisefmu.flight.trim import trim
from cruisefmu.fmu_build.build import code_hash
from cruisefmu_components.slaves.airframe import Airframe
from cruisefmu_components.slaves.autopilot import Autopilot
from cruisefmu_components.slaves.engine_complex import EngineComplex
from cruisefmu_components.slaves.engine_simple import EngineSimple
from helpers.fmu_checks import assert_checkers_clean

MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
SLAVES = {"EngineSimple": EngineSimple, "EngineComplex": EngineComplex, "Airframe": Airframe,
          "Autopilot": Autopilot}
SCHEMA = Path(__import__("fmpy").__file__).parent / "schema" / "fmi3"
H, STOP = 0.01, 2.0  # the communication step and the stop time of the runs


def _xml(fmu: Path, name: str = "modelDescription.xml") -> ET.Element:
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read(name))


@pytest.fixture(scope="module")
def starts():
    """model -> the start values of a run from the trim (54 m/s, 2438 m) with a step in an
    input, so the states move: the throttle command +0.1, the elevator command -0.02 rad, the
    autopilot's airspeed reference +0.05 m/s (its speed compensator within the throttle's
    limits)."""
    p = trim(Aircraft.with_engine("complex"), 54.0, 2438.0)
    engine = {"throttle_norm": p.throttle_norm + 0.1, "throttle_start_norm": p.throttle_norm,
              "airspeed_mps": 54.0, "altitude_m": 2438.0}
    return {"EngineSimple": engine, "EngineComplex": engine,
            "Airframe": {"airspeed_start_mps": 54.0, "alpha_start_rad": p.alpha_rad,
                         "theta_start_rad": p.theta_rad, "altitude_start_m": 2438.0,
                         "elevator_start_rad": p.elevator_rad, "thrust_N": p.thrust_N,
                         "elevator_cmd_rad": p.elevator_rad - 0.02},
            "Autopilot": {"airspeed_mps": 54.0, "alpha_rad": p.alpha_rad, "theta_rad": p.theta_rad,
                          "airspeed_ref_mps": 54.05, "alpha_trim_rad": p.alpha_rad,
                          "theta_trim_rad": p.theta_rad, "elevator_trim_rad": p.elevator_rad,
                          "throttle_trim_norm": p.throttle_norm}}


# ------------------------------------------------------------------------- the archive
@pytest.mark.parametrize("model", MODELS)
def test_each_archive_offers_both_interfaces_with_its_terminals_and_documentation(fmu3_dir, model):
    fmu = fmu3_dir / f"{model}.fmu"
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
        page = z.read("documentation/index.html").decode()
    assert f"binaries/x86_64-linux/{model}.so" in names
    assert not any(n.startswith("binaries/linux64") for n in names)
    assert {"terminalsAndIcons/terminalsAndIcons.xml", "documentation/externalDependencies.txt",
            "documentation/licenses/license.txt"} <= names
    root = _xml(fmu)
    assert root.get("fmiVersion") == "3.0"
    cs, me = root.find("CoSimulation"), root.find("ModelExchange")
    assert cs.get("modelIdentifier") == me.get("modelIdentifier") == model
    assert cs.get("canReturnEarlyAfterIntermediateUpdate") == "false"
    assert cs.get("mightReturnEarlyFromDoStep") == cs.get("hasEventMode") == "false"
    for variable in root.find("ModelVariables"):  # the documentation shows every variable
        assert f"<td>{variable.get('name')}</td>" in page


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validation_and_fmutool_check_are_clean(fmu3_dir, model):
    assert_checkers_clean(fmu3_dir / f"{model}.fmu", "3.0")


@pytest.mark.parametrize("model", MODELS)
def test_the_terminals_follow_fmi3s_schema_and_group_every_port_once(fmu3_dir, model):
    from lxml import etree
    with zipfile.ZipFile(fmu3_dir / f"{model}.fmu") as z:
        text = z.read("terminalsAndIcons/terminalsAndIcons.xml")
    schema = etree.XMLSchema(etree.parse(str(SCHEMA / "fmi3TerminalsAndIcons.xsd")))
    schema.assertValid(etree.fromstring(text))
    terminals = {t.get("name"): [m.get("variableName") for m in t]
                 for t in ET.fromstring(text).iter("Terminal")}
    expected = {"EngineSimple": ["throttle_command", "flight_condition", "propulsion"],
                "Airframe": ["controls", "state"],
                "Autopilot": ["measurements", "references", "commands"]}
    assert list(terminals) == expected.get(model, expected["EngineSimple"])
    ports = [v.get("name") for v in _xml(fmu3_dir / f"{model}.fmu").find("ModelVariables")
             if v.get("causality") in ("input", "output")]
    assert sorted(sum(terminals.values(), [])) == sorted(ports)


# ------------------------------------------------------------------------- the same variables
def _by_name(root: ET.Element) -> dict:
    out = {}
    for v in root.find("ModelVariables"):
        attrs = dict(v.attrib)
        if v.tag == "ScalarVariable":
            attrs.update(v.find("Real").attrib)
        out[attrs.pop("name")] = attrs
    return out


@pytest.mark.parametrize("model", MODELS)
def test_every_variable_reads_back_as_its_fmi2_twin_bit_for_bit(fmu_dir, fmu3_dir, model):
    two, three = _xml(fmu_dir / f"{model}.fmu"), _xml(fmu3_dir / f"{model}.fmu")
    old, new = _by_name(two), _by_name(three)
    index = {i: name for i, name in enumerate(old, start=1)}
    for name, attrs in old.items():
        attrs = dict(attrs)
        if "derivative" in attrs:  # FMI 2.0 names the state by index, FMI 3.0 by reference
            attrs["derivative"] = old[index[int(attrs["derivative"])]]["valueReference"]
        assert new[name] == attrs, name     # start, min, max, unit, description: the same text
    extra = {n: a for n, a in new.items() if n not in old}
    indicators = SLAVES[model].indicators
    assert list(extra) == ["time"] + [name for name, _ in indicators]
    assert extra["time"]["causality"] == "independent" and extra["time"]["unit"] == "s"
    assert all(a["causality"] == "local" and a["initial"] == "calculated"
               for n, a in extra.items() if n != "time")
    assert sorted(int(a["valueReference"]) for a in new.values()) == list(range(len(new)))


def _unknowns(root: ET.Element, names: dict, tags) -> dict:
    """{(list, variable name): sorted dependency names} of ModelStructure."""
    out = {}
    for tag in tags:
        for u in root.iterfind(f"ModelStructure/{tag}"):
            key = u.get("index") or u.get("valueReference")
            deps = u.get("dependencies", "").split()
            out[(tags[tag], names[key])] = sorted(names[d] for d in deps)
    return out


@pytest.mark.parametrize("model", MODELS)
def test_model_structure_is_the_fmi2_twins_plus_the_event_indicators(fmu_dir, fmu3_dir, model):
    two, three = _xml(fmu_dir / f"{model}.fmu"), _xml(fmu3_dir / f"{model}.fmu")
    names2 = {str(i): v.get("name") for i, v in enumerate(two.find("ModelVariables"), start=1)}
    names3 = {v.get("valueReference"): v.get("name") for v in three.find("ModelVariables")}
    assert _unknowns(two, names2, {"Outputs/Unknown": "out", "Derivatives/Unknown": "der",
                                   "InitialUnknowns/Unknown": "init"}) == \
        _unknowns(three, names3, {"Output": "out", "ContinuousStateDerivative": "der",
                                  "InitialUnknown": "init"})
    slave = SLAVES[model](instance_name="s", fmi_version="3.0")
    indicators = _unknowns(three, names3, {"EventIndicator": "z"})
    assert [name for _, name in indicators] == list(slave.indicator_names)
    assert len(indicators) == int(two.get("numberOfEventIndicators"))
    for (_, name), deps in indicators.items():
        assert deps == sorted(slave.indicator_dependencies()[name])


@pytest.mark.parametrize("model", MODELS)
def test_the_instantiation_token_follows_from_the_code_and_is_not_the_guid(fmu_dir, fmu3_dir,
                                                                          model):
    token = _xml(fmu3_dir / f"{model}.fmu").get("instantiationToken")
    bundle = f"cruisefmu_bundle_{code_hash()}"
    assert token == "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, f"cruisefmu:fmi3:{bundle}:{model}")
    assert token != _xml(fmu_dir / f"{model}.fmu").get("guid")
    with zipfile.ZipFile(fmu3_dir / f"{model}.fmu") as z:
        assert f"guid {token}" in z.read("resources/cruisefmu_python.txt").decode()


# ------------------------------------------------------------------------- the same numbers
def _outputs(fmu: Path) -> list[str]:
    return [v.name for v in read_model_description(str(fmu)).modelVariables
            if v.causality == "output"]


@pytest.mark.parametrize("model", MODELS)
def test_as_cosimulation_in_fmpy_each_gives_its_fmi2_twins_outputs(fmu_dir, fmu3_dir, starts,
                                                                  model):
    runs = [simulate_fmu(str(folder / f"{model}.fmu"), fmi_type="CoSimulation", stop_time=STOP,
                         output_interval=H, start_values=starts[model],
                         output=_outputs(folder / f"{model}.fmu"))
            for folder in (fmu_dir, fmu3_dir)]
    assert len(runs[0]) == len(runs[1]) == round(STOP / H) + 1
    for name in runs[0].dtype.names:
        a, b = runs[0][name], runs[1][name]
        assert np.all(np.abs(a - b) <= 1e-12 * np.maximum(1.0, np.abs(a))), name
    assert any(np.ptp(runs[1][name]) > 0.0 for name in runs[1].dtype.names[1:])


@pytest.mark.parametrize("model", MODELS)
def test_as_model_exchange_in_fmpy_each_gives_its_fmi2_twins_outputs(fmu_dir, fmu3_dir, starts,
                                                                    model):
    rtol = 1e-8
    runs = [simulate_fmu(str(folder / f"{model}.fmu"), fmi_type="ModelExchange", solver="CVode",
                         relative_tolerance=rtol, stop_time=STOP, output_interval=0.1,
                         start_values=starts[model], output=_outputs(folder / f"{model}.fmu"))
            for folder in (fmu_dir, fmu3_dir)]
    assert len(runs[0]) == len(runs[1])
    for name in runs[0].dtype.names:
        a, b = runs[0][name], runs[1][name]
        assert np.all(np.abs(a - b) <= 10 * rtol * np.maximum(1.0, np.abs(a))), name


# ------------------------------------------------------------------------- fmpy's FMU3Slave
LOG: list = []
LOGGER = fmi3LogMessageCallback(lambda env, status, category, message: LOG.append(
    (int(status), (category or b"").decode(), (message or b"").decode())))


def _slave(fmu3_dir, tmp_path, model: str, **start) -> tuple[FMU3Slave, dict]:
    md = read_model_description(str(fmu3_dir / f"{model}.fmu"))
    folder = extract(str(fmu3_dir / f"{model}.fmu"), str(tmp_path / model))
    s = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=model, instanceName="s3")
    s.instantiate(loggingOn=True, logMessage=LOGGER)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.enterInitializationMode(startTime=0.0)
    if start:
        s.setFloat64([vr[k] for k in start], list(start.values()))
    s.exitInitializationMode()
    return s, vr


def test_ground_contact_ends_the_simulation_in_a_step_at_the_moment_of_contact(fmu3_dir, tmp_path):
    s, vr = _slave(fmu3_dir, tmp_path, "Airframe", altitude_start_m=5.0, theta_start_rad=-0.1)
    t, steps = 0.0, []
    while t < 3.0:
        del LOG[:]
        steps.append((t, s.doStep(t, 0.05)))
        if steps[-1][1][1]:
            break
        t += 0.05
    t, (event, terminate, early, last) = steps[-1]
    assert terminate and not event and not early and t < last < t + 0.05
    assert [m for _, c, m in LOG if c == "logEvents"] == [
        m for _, _, m in LOG if m.startswith("ground contact at t=")]
    contact = float(LOG[-1][2].split("t=")[1].split(" s")[0])
    assert contact == pytest.approx(last, abs=1e-5)
    assert s.getFloat64([vr["time"], vr["altitude_m"]])[1] == pytest.approx(0.0, abs=1e-5)
    del LOG[:]
    with pytest.raises(FMICallException):
        s.doStep(t, 0.05)
    assert "fmi3DoStep: CallError: the model ended the simulation (ground contact" in LOG[-1][2]
    s.terminate()
    s.freeInstance()


def test_a_discarded_step_leaves_the_fmu_where_it_was_and_a_retry_steps_on(fmu3_dir, tmp_path):
    s, vr = _slave(fmu3_dir, tmp_path, "EngineSimple")
    s.doStep(0.0, 0.05)
    s.setFloat64([vr["airspeed_mps"]], [-5.0])
    del LOG[:]
    with pytest.raises(FMICallException) as exc:
        s.doStep(0.05, 0.05)
    assert exc.value.status == 2  # fmi3Discard
    assert LOG == [(2, "logStatusDiscard", "s3 at t=0.05 s: airspeed_mps=-5.0 must be >= 0")]
    assert s.getFloat64([vr["time"]]) == [0.05]
    s.setFloat64([vr["airspeed_mps"]], [54.0])   # FMI 3.0: the FMU is still in stepMode
    assert s.doStep(0.05, 0.05) == (False, False, False, pytest.approx(0.1))
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("model", MODELS)
def test_an_fmu_state_serialized_and_restored_replays_the_steps_bit_for_bit(fmu3_dir, tmp_path,
                                                                         starts, model):
    s, vr = _slave(fmu3_dir, tmp_path, model, **starts[model])
    outputs = [vr[n] for n in _outputs(fmu3_dir / f"{model}.fmu")]
    s.doStep(0.0, H)
    state = s.getFMUState()
    first = [s.getFloat64(outputs) for k in range(1, 5) if not s.doStep(k * H, H)[1]]
    restored = s.deserializeFMUState(s.serializeFMUState(state))
    s.setFMUState(restored)
    assert json.loads(bytes(s.serializeFMUState(restored)))["fmi"]["state"] == "stepMode"
    again = [s.getFloat64(outputs) for k in range(1, 5) if not s.doStep(k * H, H)[1]]
    assert again == first
    s.freeFMUState(state)
    s.freeFMUState(restored)
    s.terminate()
    s.freeInstance()
