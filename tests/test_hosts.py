"""The same FMU files in the Python hosts users have, each in a venv of its own:
fmpy on every CPython of the machine that fmpy supports (pyenv's 3.9, 3.10, 3.12,
3.13; 3.9 needs fmpy 0.3.21), the FMI 3.0 builds in fmpy on 3.10 and 3.13, and libcosimpy
(OSP libcosim) in a venv with nothing else. The runtime joins each host's interpreter
through the stable ABI.

The venvs are made once (pip from the registry, pinned) and kept between test
sessions in pytest's cache folder (``.pytest_cache``, not tracked); an interpreter
the machine lacks is skipped with a reason."""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import pytest
from fmpy import read_model_description
from test_c_host import INPUTS, MODELS, STEP_S, STEPS, fmpy_rows, unzip

from cruisefmu.api import load_scenario, simulate
from cruisefmu.cosim.master import initial_values
from cruisefmu.cosim.system import build_system

REPO = Path(__file__).resolve().parents[1]
PYENV = Path("/root/.pyenv/versions")
FMPY_PINS = {"3.9": "fmpy==0.3.21", "3.10": "fmpy==0.3.32", "3.12": "fmpy==0.3.32",
             "3.13": "fmpy==0.3.32"}
LIBCOSIMPY_PIN = "libcosimpy==0.0.6"  # as in the test extra of pyproject.toml


def interpreter(minor: str) -> Path | None:
    found = sorted(PYENV.glob(f"{minor}.*/bin/python{minor}"))
    return found[-1] if found else None


def host_venv(cache: Path, python: Path, pin: str) -> Path:
    """A venv of ``python`` with ``pin`` installed (and nothing else), made once."""
    folder = cache / f"{python.parent.parent.name}-{pin.replace('==', '-')}"
    ready = folder / ".ready"
    if not ready.exists():
        subprocess.run([str(python), "-m", "venv", "--clear", str(folder)], check=True,
                       capture_output=True)
        res = subprocess.run([str(folder / "bin" / "python"), "-m", "pip", "install", "-q",
                              "--disable-pip-version-check", pin], capture_output=True, text=True)
        if res.returncode != 0:
            pytest.fail(f"pip install {pin} into {folder} failed: {res.stderr.strip()[-500:]}")
        ready.write_text(pin + "\n")
    return folder / "bin" / "python"


@pytest.fixture(scope="session")
def venv_cache(request) -> Path:
    return Path(request.config.cache.mkdir("host-venvs"))


@pytest.fixture(scope="module")
def unzipped(fmu_dir, tmp_path_factory):
    from fmpy import read_model_description
    root = tmp_path_factory.mktemp("hosts")
    return {m: (unzip(fmu_dir / f"{m}.fmu", root / m), read_model_description(str(fmu_dir / f"{m}.fmu")))
            for m in MODELS}


FMPY_RUN = textwrap.dedent("""
    import json, sys
    from fmpy.fmi2 import FMU2Slave
    cases = json.loads(sys.argv[1])
    out = {}
    for model, case in cases.items():
        s = FMU2Slave(guid=case["guid"], unzipDirectory=case["folder"], modelIdentifier=model,
                      instanceName="host")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal(case["set_vr"], case["set_values"])
        s.exitInitializationMode()
        rows = [list(s.getReal(case["get_vr"]))]
        for k in range(case["steps"]):
            s.doStep(k * case["h"], case["h"])
            rows.append(list(s.getReal(case["get_vr"])))
        s.terminate()
        s.freeInstance()
        out[model] = rows
    leftover = sorted(m for m in sys.modules if m == "pythonfmu" or m.startswith("pythonfmu."))
    print(json.dumps({"rows": out, "version": sys.version.split()[0], "pythonfmu": leftover}))
""")


@pytest.mark.parametrize("minor", sorted(FMPY_PINS, key=lambda v: tuple(map(int, v.split(".")))))
def test_every_fmu_runs_in_fmpy_on_this_cpython_as_in_this_process(minor, unzipped, venv_cache):
    python = interpreter(minor)
    if python is None:
        pytest.skip(f"no CPython {minor} on this machine (looked in {PYENV})")
    host = host_venv(venv_cache, python, FMPY_PINS[minor])
    cases = {}
    for model, (folder, md) in unzipped.items():
        vr = {v.name: v.valueReference for v in md.modelVariables}
        cases[model] = {"guid": md.guid, "folder": str(folder), "steps": STEPS, "h": STEP_S,
                        "set_vr": [vr[k] for k in INPUTS[model]],
                        "set_values": list(INPUTS[model].values()),
                        "get_vr": [v.valueReference for v in md.modelVariables
                                   if v.causality == "output"]}
    res = subprocess.run([str(host), "-c", FMPY_RUN, json.dumps(cases)], capture_output=True,
                         text=True, timeout=600, cwd=REPO)
    assert res.returncode == 0, res.stderr[-3000:]
    got = json.loads(res.stdout.splitlines()[-1])
    assert got["version"].startswith(minor + ".")
    assert got["pythonfmu"] == []       # the private framework only, nothing under that name
    for model, (folder, md) in unzipped.items():
        want = fmpy_rows(folder, md, INPUTS[model], STEPS, STEP_S)   # this process (CI: 3.11)
        assert len(got["rows"][model]) == len(want)
        for k, (g, w) in enumerate(zip(got["rows"][model], want)):
            assert g == pytest.approx(w, rel=1e-12, abs=1e-12), (model, k)


# --------------------------------------------------------------------------- FMI 3.0
FMPY_RUN3 = textwrap.dedent("""
    import json, sys
    from fmpy import simulate_fmu
    from fmpy.fmi3 import FMU3Slave
    cases = json.loads(sys.argv[1])
    out = {}
    for model, case in cases.items():
        s = FMU3Slave(guid=case["guid"], unzipDirectory=case["folder"], modelIdentifier=model,
                      instanceName="host")
        s.instantiate()
        s.enterInitializationMode(startTime=0.0)
        s.setFloat64(case["set_vr"], case["set_values"])
        s.exitInitializationMode()
        rows = [list(s.getFloat64(case["get_vr"]))]
        for k in range(case["steps"]):
            s.doStep(k * case["h"], case["h"])
            rows.append(list(s.getFloat64(case["get_vr"])))
        s.terminate()
        s.freeInstance()
        me = simulate_fmu(case["fmu"], fmi_type="ModelExchange", stop_time=1.0,
                          start_values=case["starts"], output=case["outputs"])
        out[model] = {"cs": rows, "me": [float(me[n][-1]) for n in case["outputs"]]}
    print(json.dumps({"rows": out, "version": sys.version.split()[0]}))
""")
FMI3_HOSTS = ("3.10", "3.13")


@pytest.mark.parametrize("minor", FMI3_HOSTS)
def test_every_fmi3_fmu_runs_in_fmpy_on_this_cpython_as_its_fmi2_twin(minor, unzipped, fmu3_dir,
                                                                    venv_cache, tmp_path):
    """fmpy's FMU3Slave (CS) and simulate_fmu (ME, CVode) on another CPython: the CS rows are
    the FMI 2.0 twin's in this process (to 1e-12), ME's end point fmpy's here (to 1e-9)."""
    from fmpy import simulate_fmu
    python = interpreter(minor)
    if python is None:
        pytest.skip(f"no CPython {minor} on this machine (looked in {PYENV})")
    host = host_venv(venv_cache, python, FMPY_PINS[minor])
    cases = {}
    for model, (_, md2) in unzipped.items():
        fmu = fmu3_dir / f"{model}.fmu"
        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        cases[model] = {"guid": md.guid, "folder": str(unzip(fmu, tmp_path / model)),
                        "fmu": str(fmu), "steps": STEPS, "h": STEP_S, "outputs": outputs,
                        "set_vr": [vr[k] for k in INPUTS[model]], "starts": INPUTS[model],
                        "set_values": list(INPUTS[model].values()),
                        "get_vr": [vr[n] for n in outputs]}
    res = subprocess.run([str(host), "-c", FMPY_RUN3, json.dumps(cases)], capture_output=True,
                         text=True, timeout=600, cwd=REPO)
    assert res.returncode == 0, res.stderr[-3000:]
    got = json.loads(res.stdout.splitlines()[-1])
    assert got["version"].startswith(minor + ".")
    for model, (folder, md2) in unzipped.items():
        want = fmpy_rows(folder, md2, INPUTS[model], STEPS, STEP_S)   # FMI 2.0, this process
        assert len(got["rows"][model]["cs"]) == len(want)
        for k, (g, w) in enumerate(zip(got["rows"][model]["cs"], want)):
            assert g == pytest.approx(w, rel=1e-12, abs=1e-12), (model, k)
        here = simulate_fmu(cases[model]["fmu"], fmi_type="ModelExchange", stop_time=1.0,
                            start_values=INPUTS[model], output=cases[model]["outputs"])
        assert got["rows"][model]["me"] == pytest.approx(
            [float(here[n][-1]) for n in cases[model]["outputs"]], rel=1e-9, abs=1e-9), model


# --------------------------------------------------------------------------- libcosimpy
LIBCOSIM_RUN = textwrap.dedent("""
    import json, sys
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    c = json.loads(sys.argv[1])
    ex = CosimExecution.from_step_size(step_size=c["step_ns"])
    index = {name: ex.add_local_slave(CosimLocalSlave(fmu_path=path, instance_name=name))
             for name, path in c["fmus"].items()}
    for name, values in c["initial"].items():
        for vr, value in values:
            ex.real_initial_value(index[name], vr, value)
    for source, svr, target, tvr in c["connections"]:
        ex.connect_real_variables(index[source], svr, index[target], tvr)
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    override = CosimManipulator.create_override()
    ex.add_manipulator(override)
    name, vr, at_step, value = c["reference"]
    record_name, record_vr = c["record"]
    rows = []
    for k in range(c["steps"]):
        if k == at_step:
            override.slave_real_values(index[name], [vr], [value])
        ex.step(1)
        rows.append(observer.last_real_values(index[record_name], [record_vr])[0])
    print("rows " + json.dumps(rows), flush=True)  # libcosim logs to stdout as well
""")


def _libcosim_case(scenario, fmu_dir: Path, steps: int) -> dict:
    """The system as libcosim calls: FMUs, every parameter and start value our master
    sets (the trim's included), the connections, the reference step, airspeed recorded."""
    system = build_system(scenario)
    starts, _ = initial_values(system)

    def vr(port_or_instance, variable=None):
        inst, var = (port_or_instance.instance, port_or_instance.variable) if variable is None \
            else (port_or_instance, variable)
        return system.fmus[inst].variables[var].valueReference

    initial = {name: [[vr(name, p), v] for p, v in params.items()]
               for name, params in system.parameters.items()}
    for port, value in starts.items():
        initial.setdefault(port.instance, []).append([vr(port), value])
    (ref,) = scenario.references
    step_s = scenario.algorithm.step_s
    return {"fmus": {n: str(fmu_dir / Path(s.fmu).name) for n, s in scenario.instances.items()},
            "step_ns": round(step_s * 1e9), "steps": steps, "initial": initial,
            "connections": [[src.instance, vr(src), dst.instance, vr(dst)]
                            for dst, src in system.connected.items()],
            "reference": [ref.port.instance, vr(ref.port), round(ref.time_s / step_s), ref.value],
            "record": ["airframe", vr("airframe", "airspeed_mps")]}


def test_the_velocity_step_in_libcosim_equals_our_jacobi_run(fmu_dir, venv_cache, tmp_path):
    """libcosimpy in a venv with nothing else (no numpy, no pythonfmu): the FMUs bring
    what they need. libcosim counts time in integer nanoseconds (hence 1e-9)."""
    needs = sorted({line.split(" ", 1)[1] for m in MODELS for line in
                    _record_lines(fmu_dir / f"{m}.fmu") if line.startswith("needs ")})
    if needs:
        pytest.skip(f"the FMUs' model code imports {', '.join(needs)} (beyond the standard "
                    "library), which a venv with only libcosimpy lacks")
    python = interpreter(f"{sys.version_info[0]}.{sys.version_info[1]}")
    if python is None:
        pytest.skip("no pyenv CPython of this version for the libcosimpy venv")
    host = host_venv(venv_cache, python, LIBCOSIMPY_PIN)
    sc = load_scenario(REPO / "scenarios" / "velocity_step.toml", fmu_dir=fmu_dir)
    sc = replace(sc, algorithm=replace(sc.algorithm, method="jacobi", stop_time_s=3.0))
    ours = simulate(sc, record=["airframe.airspeed_mps"])
    assert ours.ok, ours.message
    steps = len(ours.time_s) - 1
    case = _libcosim_case(sc, fmu_dir, steps)
    res = subprocess.run([str(host), "-c", LIBCOSIM_RUN, json.dumps(case)], capture_output=True,
                         text=True, timeout=600, cwd=tmp_path)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    (line,) = [x for x in res.stdout.splitlines() if x.startswith("rows ")]
    theirs = json.loads(line[5:])
    want = list(ours["airframe.airspeed_mps"][1:])
    assert max(want) - want[0] > 1.0           # the step happened
    assert theirs == pytest.approx(want, rel=1e-9)


def _record_lines(fmu: Path) -> list[str]:
    import zipfile
    with zipfile.ZipFile(fmu) as z:
        return z.read("resources/cruisefmu_python.txt").decode().splitlines()
