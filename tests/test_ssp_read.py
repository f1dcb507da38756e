"""SSP 1.0 import: the package `export-ssp` writes runs with our master as the scenario
did; a package written by hand in another tool's layout runs; every bad package is one
line naming the element, exit 2."""
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cruisefmu.api import simulate
from cruisefmu.cli import main
from cruisefmu.api import load_scenario as load
from cruisefmu.cosim.ssp.write import export_ssp
from cruisefmu.cosim.ssp.read import read_ssp
from cruisefmu.cosim.system import build_system
from cruisefmu.errors import UserError

from helpers.scenario_files import copy_scenario

DATA = Path(__file__).parent / "data"

SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="hand">
  <ssd:System name="two_engines">
    <ssd:Elements>
      <ssd:Component name="left" source="resources/EngineSimple.fmu">
        <ssd:Connectors>
          <ssd:Connector name="thrust_N" kind="output"><ssc:Real unit="N"/></ssd:Connector>
          <ssd:Connector name="propeller_efficiency_norm" kind="output"/>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="left">
                <ssv:Parameters>
                  <ssv:Parameter name="throttle_start_norm"><ssv:Real value="0.6"/></ssv:Parameter>
                  <ssv:Parameter name="throttle_norm"><ssv:Real value="0.6"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="right" source="resources/EngineComplex.fmu">
        <ssd:Connectors>
          <ssd:Connector name="throttle_norm" kind="input"/>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="left" startConnector="propeller_efficiency_norm"
                      endElement="right" endConnector="throttle_norm"/>
    </ssd:Connections>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="resources/values.ssv"/>
    </ssd:ParameterBindings>
    {extra}
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1.5"/>
</ssd:SystemStructureDescription>
"""
SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="values">
  <ssv:Parameters>
    <ssv:Parameter name="left.airspeed_mps"><ssv:Real value="50"/></ssv:Parameter>
    <ssv:Parameter name="left.altitude_m"><ssv:Real value="1000"/></ssv:Parameter>
    <ssv:Parameter name="right.airspeed_mps"><ssv:Real value="50"/></ssv:Parameter>
    <ssv:Parameter name="right.altitude_m"><ssv:Real value="1000"/></ssv:Parameter>
    <ssv:Parameter name="right.throttle_start_norm"><ssv:Real value="0.2"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


def hand_written(path, fmu_dir, extra="", ssd=None, files=("EngineSimple", "EngineComplex")):
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd if ssd is not None else SSD.replace("{extra}", extra))
        z.writestr("resources/values.ssv", SSV)
        for name in files:
            z.write(fmu_dir / f"{name}.fmu", f"resources/{name}.fmu")
    return path


def test_an_exported_package_runs_as_its_scenario(tmp_path, fmu_dir):
    sc = load(copy_scenario("velocity_step", tmp_path, fmu_dir)).with_stop_time(3.0)
    package = export_ssp(sc, tmp_path / "vs.ssp")
    back = read_ssp(package)
    assert back.name == "velocity_step" and set(back.instances) == set(sc.instances)
    from dataclasses import replace
    assert back.algorithm == replace(sc.algorithm, order=("airframe", "engine", "autopilot"))
    direct, via_ssp = simulate(sc), simulate(back)
    assert direct.ok and via_ssp.ok, (direct.message, via_ssp.message)
    for name in ("airframe.airspeed_mps", "airframe.altitude_m", "engine.thrust_N"):
        assert np.max(np.abs(direct[name] - via_ssp[name])) < 1e-9, name
    assert direct["airframe.airspeed_mps"][-1] > 55.0  # the step reference came along


def test_the_cli_runs_an_ssp_package(tmp_path, fmu_dir, capsys):
    sc = copy_scenario("cruise", tmp_path, fmu_dir)
    assert main(["export-ssp", str(sc), str(tmp_path / "cruise.ssp")]) == 0
    status = main(["run", str(tmp_path / "cruise.ssp"), "--stop-time", "1", "--quiet",
                   "--no-plots", "--out", str(tmp_path / "run")])
    assert status == 0, capsys.readouterr().err
    assert (tmp_path / "run" / "results.csv").read_text().count("\n") == 102


def test_a_hand_written_package_runs(tmp_path, fmu_dir):
    sc = read_ssp(hand_written(tmp_path / "hand.ssp", fmu_dir))
    assert sc.name == "two_engines" and sc.algorithm.stop_time_s == 1.5
    assert sc.algorithm.step_s == 0.01  # no master annotation: the documented default
    r = simulate(sc)
    assert r.ok, r.message
    # right's throttle command is left's propeller efficiency: its actuator closes on it
    assert r["right.throttle_position_norm"][-1] == pytest.approx(
        r["left.propeller_efficiency_norm"][-1], abs=2e-3)
    assert r["left.throttle_position_norm"][-1] == pytest.approx(0.6)


@pytest.mark.parametrize("case, expected", [
    ("missing fmu", "Component 'right': source 'resources/EngineComplex.fmu' is not in the package"),
    ("unknown connector", "Component 'left': unknown connector 'thrust_kN'"),
    ("sub-system", "<System> is not supported"),
    ("signal dictionary", "<SignalDictionaries> is not supported"),
    ("unknown element", "Connection 1: unknown element 'middle'"),
    ("integer value", "parameter 'left.altitude_m': only Real values are supported, got Integer"),
    ("no ssd", "system structure SystemStructure.ssd is not in the package"),
    ("not a zip", "not a readable SSP package"),
])
def test_a_bad_package_is_one_line_naming_the_element(case, expected, tmp_path, fmu_dir, capsys):
    path = tmp_path / "bad.ssp"
    if case == "missing fmu":
        hand_written(path, fmu_dir, files=("EngineSimple",))
    elif case == "unknown connector":
        hand_written(path, fmu_dir, ssd=SSD.replace('name="thrust_N"', 'name="thrust_kN"')
                     .replace("{extra}", ""))
    elif case == "sub-system":
        hand_written(path, fmu_dir, ssd=SSD.replace("{extra}", "").replace(
            "<ssd:Elements>", '<ssd:Elements><ssd:System name="inner"/>'))
    elif case == "signal dictionary":
        hand_written(path, fmu_dir, extra="<ssd:SignalDictionaries/>")
    elif case == "unknown element":
        hand_written(path, fmu_dir, ssd=SSD.replace('endElement="right"', 'endElement="middle"')
                     .replace("{extra}", ""))
    elif case == "integer value":
        hand_written(path, fmu_dir)
        with zipfile.ZipFile(path) as z:
            members = {n: z.read(n) for n in z.namelist()}
        members["resources/values.ssv"] = SSV.replace(
            '"left.altitude_m"><ssv:Real value="1000"/>',
            '"left.altitude_m"><ssv:Integer value="1000"/>').encode()
        with zipfile.ZipFile(path, "w") as z:
            for n, data in members.items():
                z.writestr(n, data)
    elif case == "no ssd":
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("resources/values.ssv", SSV)
    else:
        path.write_text("not a zip")
    with pytest.raises(UserError, match=expected.replace("(", r"\(").replace(")", r"\)")):
        read_ssp(path)
    assert main(["run", str(path), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err


def _line_of(text: str, needle: str) -> int:
    return text[:text.index(needle)].count("\n") + 1


# (where, how to put <ssd:Frobnicate/> (or another unknown element) in the package, the file)
UNKNOWN = {
    "under the root": (lambda ssd: ssd.replace("<ssd:DefaultExperiment", "<ssd:Frobnicate/>\n  "
                                               "<ssd:DefaultExperiment"), "SystemStructure.ssd"),
    "in the System": (lambda ssd: ssd.replace("{extra}", "<ssd:Frobnicate/>"), "SystemStructure.ssd"),
    "in a Component": (lambda ssd: ssd.replace("<ssd:Connectors>", "<ssd:Frobnicate/><ssd:Connectors>",
                                               1), "SystemStructure.ssd"),
    "in a Connection": (lambda ssd: ssd.replace('endConnector="throttle_norm"/>',
                                                'endConnector="throttle_norm"><ssd:Frobnicate/>'
                                                '</ssd:Connection>'), "SystemStructure.ssd"),
    "in a Connector": (lambda ssd: ssd.replace('<ssc:Real unit="N"/>', '<ssc:Frobnicate/>'),
                       "SystemStructure.ssd"),
    "another namespace": (lambda ssd: ssd.replace("{extra}", '<x:Elements xmlns:x="urn:other"/>'),
                          "SystemStructure.ssd"),
    "in the DefaultExperiment": (lambda ssd: ssd.replace(
        '<ssd:DefaultExperiment startTime="0" stopTime="1.5"/>',
        '<ssd:DefaultExperiment startTime="0" stopTime="1.5"><ssd:Frobnicate/>'
        '</ssd:DefaultExperiment>'), "SystemStructure.ssd"),
}


@pytest.mark.parametrize("case", sorted(UNKNOWN))
def test_an_unknown_element_anywhere_is_refused_naming_it_and_its_line(case, tmp_path, fmu_dir,
                                                                      capsys):
    change, member = UNKNOWN[case]
    ssd = change(SSD).replace("{extra}", "")
    path = hand_written(tmp_path / "bad.ssp", fmu_dir, ssd=ssd)
    tag = "x:Elements" if case == "another namespace" else "Frobnicate"
    line = _line_of(ssd, f"<{tag}" if case == "another namespace" else "Frobnicate")
    with pytest.raises(UserError, match=rf"{member}: line {line}: unknown element <") as caught:
        read_ssp(path)
    assert "Frobnicate" in str(caught.value) or "urn:other" in str(caught.value)
    assert main(["run", str(path), "--quiet", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and f"line {line}" in err


def test_an_unknown_element_in_a_parameter_file_is_refused_with_its_line(tmp_path, fmu_dir):
    path = hand_written(tmp_path / "bad.ssp", fmu_dir)
    ssv = SSV.replace("<ssv:Parameters>", "<ssv:Parameters><ssv:Frobnicate/>")
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    members["resources/values.ssv"] = ssv.encode()
    with zipfile.ZipFile(path, "w") as z:
        for n, data in members.items():
            z.writestr(n, data)
    with pytest.raises(UserError, match=rf"resources/values.ssv: line {_line_of(ssv, 'Frobnicate')}"
                                        r": unknown element <ssv:Frobnicate> in <ssv:Parameters>"):
        read_ssp(path)


def test_another_tools_annotation_is_its_own_business(tmp_path, fmu_dir):
    """What is inside an ssc:Annotation of another type is not checked."""
    extra = ('<ssd:Annotations><ssc:Annotation type="com.example.layout">'
             '<ex:Window xmlns:ex="urn:example"><ex:Frobnicate/></ex:Window>'
             '</ssc:Annotation></ssd:Annotations>')
    assert read_ssp(hand_written(tmp_path / "ok.ssp", fmu_dir, extra=extra)).name == "two_engines"


OMS_STEP = ('<ssd:Annotations><ssc:Annotation type="org.openmodelica">'
            '<oms:Annotations xmlns:oms="urn:any-schema-address"><oms:SimulationInformation>'
            '<oms:FixedStepMaster description="oms-ma" stepSize="0.005"/>'
            '</oms:SimulationInformation></oms:Annotations></ssc:Annotation></ssd:Annotations>')
OSP_STEP = ('<ssd:DefaultExperiment startTime="0" stopTime="1.5"><ssd:Annotations>'
            '<ssc:Annotation type="com.opensimulationplatform">'
            '<osp:Algorithm xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">'
            '<osp:FixedStepAlgorithm baseStepSize="0.025"/></osp:Algorithm>'
            '</ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>')


@pytest.mark.parametrize("tool, step_s", [("OMSimulator", 0.005), ("OSP libcosim", 0.025)])
def test_another_tools_fixed_step_is_the_communication_step(tmp_path, fmu_dir, tool, step_s):
    ssd = SSD.replace("{extra}", OMS_STEP if tool == "OMSimulator" else "")
    if tool == "OSP libcosim":
        ssd = ssd.replace('<ssd:DefaultExperiment startTime="0" stopTime="1.5"/>', OSP_STEP)
    sc = read_ssp(hand_written(tmp_path / "p.ssp", fmu_dir, ssd=ssd))
    assert sc.algorithm.step_s == step_s and sc.algorithm.steps == round(1.5 / step_s)


def test_a_package_omsimulator_wrote_runs_at_its_step_with_the_airframe_first(tmp_path, fmu_dir):
    """tests/data/omsimulator_open_loop.ssd: the airframe and the complex engine wired open
    loop in OMSimulator 3.0.0-114 (throttle 0.6, the trim's elevator, step 0.005 s) and
    exported there. Its layout is OMSimulator's: the engine listed first, each component's
    values inline, the FMUs as resources/000N_name.fmu, version "2.0", the step in its own
    annotation only. OMSimulator's own run of it ends at 54.608015610477786 m/s at 5 s."""
    path = tmp_path / "oms.ssp"
    with zipfile.ZipFile(path, "w") as z:
        z.write(DATA / "omsimulator_open_loop.ssd", "SystemStructure.ssd")
        z.write(fmu_dir / "Airframe.fmu", "resources/0001_airframe.fmu")
        z.write(fmu_dir / "EngineComplex.fmu", "resources/0002_engine.fmu")
    sc = read_ssp(path)
    assert list(sc.instances) == ["engine", "airframe"] and sc.algorithm.step_s == 0.005
    assert build_system(sc).order == ("airframe", "engine")
    r = simulate(sc)
    assert r.ok, r.message
    assert r["airframe.airspeed_mps"][-1] == pytest.approx(54.608015610477786, rel=1e-12)


def test_a_package_that_gives_no_step_runs_at_the_default_with_one_warning(tmp_path, fmu_dir,
                                                                          capsys):
    path = hand_written(tmp_path / "hand.ssp", fmu_dir)
    (note,) = read_ssp(path).notes
    assert note.startswith(str(path)) and "gives no communication step" in note
    status = main(["run", str(path), "--quiet", "--no-plots", "--stop-time", "0.1",
                   "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert status == 0
    assert [line for line in err.splitlines() if "warning" in line] == [
        f"cruisefmu run: warning: {note}"]
    assert not read_ssp(hand_written(tmp_path / "oms.ssp", fmu_dir,
                                     ssd=SSD.replace("{extra}", OMS_STEP))).notes
