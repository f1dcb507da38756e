"""SSP 1.0 export: schema-valid SSD and SSV read back with fmpy.ssp, a run with fmpy's own
SSP master compared with ours, what OMSimulator needs, and the package run as it is in OSP
libcosim."""
import json
import subprocess
import sys
import textwrap
import zipfile
from dataclasses import replace
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv

from cruisefmu.cli import main
from cruisefmu.errors import UserError
from cruisefmu.cosim.master import Master, initial_values, record_ports
from cruisefmu.cosim.observers import CallbackObserver
from cruisefmu.cosim.records import Port
from cruisefmu.api import load_scenario as load
from cruisefmu.cosim.ssp.schema import ANNOTATION_TYPE, qualified as q
from cruisefmu.cosim.ssp.write import export_ssp, fmpy_parameter_set
from cruisefmu.cosim.system import build_system

from helpers.scenario_files import copy_scenario


@pytest.fixture
def open_loop(tmp_path, fmu_dir):
    return load(copy_scenario("open_loop", tmp_path, fmu_dir))


@pytest.fixture
def exported(open_loop, tmp_path):
    return open_loop, export_ssp(open_loop, tmp_path / "out" / "open_loop.ssp")


def test_package_layout_and_schema_validity(exported):
    sc, path = exported
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
    assert names == {"SystemStructure.ssd", "resources/airframe.ssv", "resources/engine.ssv",
                     "resources/Airframe.fmu", "resources/EngineComplex.fmu"}
    ssd = read_ssd(str(path), validate=True)
    for instance in ("airframe", "engine"):
        params = read_ssv(str(path), resource=f"resources/{instance}.ssv", validate=True)
        assert len(params.parameters) > 0 and all("." not in p.name for p in params.parameters)
    assert ssd.version == "1.0" and ssd.name == "open_loop"
    comps = {c.name: c for c in ssd.system.elements}
    assert {n: c.source for n, c in comps.items()} == {"airframe": "resources/Airframe.fmu",
                                                         "engine": "resources/EngineComplex.fmu"}
    kinds = {(n, k.name): k.kind for n, c in comps.items() for k in c.connectors}
    assert kinds[("airframe", "thrust_N")] == "input" and kinds[("engine", "thrust_N")] == "output"
    assert kinds[("airframe", "alpha_start_rad")] == "parameter"
    assert ("airframe", "elevator_cmd_rad") not in kinds   # unconnected input: start value only
    pairs = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
             for c in ssd.system.connections}
    assert pairs == {(c.source.instance, c.source.variable, t.instance, t.variable)
                     for c in sc.connections for t in c.targets}
    assert not ssd.system.parameterBindings   # per component: what every SSP tool reads
    assert {n: [b.source for b in c.parameterBindings] for n, c in comps.items()} == {
        "airframe": ["resources/airframe.ssv"], "engine": ["resources/engine.ssv"]}


def test_connector_types_units_and_default_experiment(exported):
    _, path = exported
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    thrust = [c for c in root.iter(q("ssd", "Connector")) if c.get("name") == "thrust_N"]
    assert all(c.find(q("ssc", "Real")).get("unit") == "N" for c in thrust) and len(thrust) == 2
    units = {u.get("name"): u.find(q("ssc", "BaseUnit")).attrib for u in root.iter(q("ssc", "Unit"))}
    assert units["N"] == {"kg": "1", "m": "1", "s": "-2"} and units["m/s"] == {"m": "1", "s": "-1"}
    exp = root.find(q("ssd", "DefaultExperiment"))
    assert float(exp.get("startTime")) == 0.0 and float(exp.get("stopTime")) == 30.0
    master = exp.find(f".//{q('cf', 'Master')}")
    assert master.get("stepSize") == "0.01" and master.get("order") == "airframe engine"


def test_omsimulator_finds_its_fixed_step_master_first_and_every_component_typed(exported):
    """What OMSimulator needs to import the package (checked by hand with OMSimulator 3.0,
    docs/scenarios.md): its own annotation first among the system's (it reads only the first;
    it matches the prefixed tag names literally), a fixed-step master at the scenario's step,
    and a type on every component (its Python reader skips one without)."""
    sc, path = exported
    with zipfile.ZipFile(path) as z:
        text = z.read("SystemStructure.ssd").decode("utf-8")
    root = ET.fromstring(text)
    system = root.find(q("ssd", "System"))
    first, second = system.find(q("ssd", "Annotations")).findall(q("ssc", "Annotation"))
    assert first.get("type") == "org.openmodelica" and second.get("type") == ANNOTATION_TYPE
    master = first.find(f"{q('oms', 'Annotations')}/{q('oms', 'SimulationInformation')}/"
                        f"{q('oms', 'FixedStepMaster')}")
    assert float(master.get("stepSize")) == sc.algorithm.step_s
    assert "<oms:Annotations>" in text and "<oms:FixedStepMaster " in text
    components = list(system.iter(q("ssd", "Component")))
    assert len(components) == 2
    assert {c.get("type") for c in components} == {"application/x-fmu-sharedlibrary"}


def test_parameter_set_holds_the_trim_of_our_master(exported):
    sc, path = exported
    params = {p.name: float(p.value) for p in fmpy_parameter_set(path).parameters}
    start, _ = initial_values(build_system(sc))
    for port, value in start.items():
        assert params[str(port)] == value  # exact: repr round-trip
    assert "airframe.elevator_cmd_rad" in params and "engine.throttle_norm" in params


def _ours(sc, h, stop):
    sc = replace(sc.with_stop_time(stop), algorithm=replace(sc.algorithm, step_s=h,
                                                             stop_time_s=stop, method="jacobi"))
    system = build_system(sc)
    rows = []
    state = Master(system).run([CallbackObserver(lambda t, row: rows.append([t] + row))])
    assert state.status == "completed", state.message
    return {str(p): np.array(rows)[:, 1 + i] for i, p in enumerate(record_ports(system))}


def test_fmpy_runs_the_package_near_our_jacobi_master(exported):
    """fmpy's SSP master is Jacobi and starts every connector at 0.0, so its first two
    steps see thrust 0 and then the thrust at V = 0, h = 0: a start-up kick of the
    order of the step. Away from it both runs stay at the trim and agree to within
    that kick, which halves with the step."""
    sc, path = exported
    params = fmpy_parameter_set(path)
    gaps = []
    for h in (0.01, 0.005):
        r = simulate_ssp(str(path), stop_time=2.0, step_size=h, parameter_set=params)
        ours = _ours(sc, h, 2.0)
        n = min(len(r), len(ours["airframe.airspeed_mps"]) - 1)
        for name in ("airframe.airspeed_mps", "airframe.theta_rad", "airframe.altitude_m",
                     "engine.thrust_N"):
            assert np.all(np.isfinite(r[name]))
        v = r["airframe.airspeed_mps"][:n]
        assert np.all(np.abs(v - 54.0) < 0.1)
        assert np.all(np.abs(r["airframe.altitude_m"][:n] - 2438.0) < 0.5)
        thrust = r["engine.thrust_N"][5:n]
        assert np.all(np.abs(thrust - 152.2) < 2.0)
        # fmpy's row k holds the values after step k + 1; ours has t = 0 first
        gaps.append(np.max(np.abs(v - ours["airframe.airspeed_mps"][1:n + 1])))
    assert gaps[0] < 0.05 and gaps[1] < 0.6 * gaps[0], gaps


def test_closed_loop_manoeuvre_exports_with_its_references(tmp_path, fmu_dir):
    sc = load(copy_scenario("flight_path_step", tmp_path, fmu_dir))
    path = export_ssp(sc.with_stop_time(5.0), tmp_path / "fp.ssp")
    ssd = read_ssd(str(path), validate=True)
    assert [c.name for c in ssd.system.elements] == ["airframe", "engine", "autopilot"]
    params = {p.name: float(p.value) for p in fmpy_parameter_set(path).parameters}
    assert params["autopilot.k_aileron_phi"] == 0.5          # from the parameter file
    assert params["autopilot.flight_path_ref_rad"] == 0.0     # initial level of the reference
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    (ref,) = root.iter(q("cf", "Reference"))
    assert ref.get("variable") == "autopilot.flight_path_ref_rad" and float(ref.get("time")) == 1.0
    assert float(root.find(q("ssd", "DefaultExperiment")).get("stopTime")) == 5.0


def test_export_ssp_cli(tmp_path, fmu_dir, capsys):
    scenario = copy_scenario("cruise", tmp_path, fmu_dir)
    out = tmp_path / "cruise.ssp"
    assert main(["export-ssp", str(scenario), str(out), "--swap", f"engine={fmu_dir / 'EngineSimple.fmu'}"]) == 0
    assert str(out) in capsys.readouterr().out
    ssd = read_ssd(str(out), validate=True)
    assert {c.name: c.source for c in ssd.system.elements}["engine"] == "resources/EngineSimple.fmu"
    assert main(["export-ssp", str(scenario), str(tmp_path / "cruise.zip")]) == 2
    err = capsys.readouterr().err
    assert "must end in .ssp" in err and len(err.strip().splitlines()) == 1


def test_export_refuses_a_bad_scenario(tmp_path, fmu_dir):
    sc = load(copy_scenario("open_loop", tmp_path, fmu_dir)).with_fmu("engine", tmp_path / "none.fmu")
    with pytest.raises(UserError, match="not found"):
        export_ssp(sc, tmp_path / "x.ssp")
    assert not (tmp_path / "x.ssp").exists()


LIBCOSIM_RUN = textwrap.dedent("""
    import json, sys
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_ssp_file(sys.argv[1])   # no step given: the package's
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    index = {s.name.decode(): s.index for s in ex.slave_infos()}
    ref = {v.name.decode(): v.reference for v in ex.slave_variables(index["airframe"])}
    assert ex.simulate_until(int(2e9))
    print("values", json.dumps({name: observer.last_real_values(index["airframe"], [ref[name]])[0]
                                for name in ("airspeed_mps", "altitude_m")}), flush=True)
""")


def test_osp_libcosim_runs_the_package_as_it_is_with_its_values_and_step(open_loop, tmp_path):
    """libcosim reads the step only from its own annotation (without one it cannot load the
    package) and parameter values only from component-level bindings: export-ssp writes
    both, so the package runs there unchanged. At throttle 0.6 the aircraft leaves the trim;
    libcosim couples as our Jacobi method does. Run in a child process: a libcosim that
    failed would take the process with it."""
    pytest.importorskip("libcosimpy")
    sc = open_loop.with_setting(Port("engine", "throttle_norm"), 0.6)
    path = export_ssp(sc, tmp_path / "ol.ssp")
    res = subprocess.run([sys.executable, "-c", LIBCOSIM_RUN, str(path)], capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    (line,) = [line for line in res.stdout.splitlines() if line.startswith("values ")]
    theirs = json.loads(line.split(" ", 1)[1])
    ours = _ours(sc, 0.01, 2.0)
    assert theirs["airspeed_mps"] == pytest.approx(ours["airframe.airspeed_mps"][-1], rel=1e-12)
    assert theirs["altitude_m"] == pytest.approx(ours["airframe.altitude_m"][-1], rel=1e-12)
    assert abs(theirs["airspeed_mps"] - 54.0) > 0.01   # the throttle of 0.6 acted
