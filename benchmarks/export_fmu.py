"""The whole system as one FMU: fmu-manipulation-toolbox's container against our own master,
measured side by side in one run; writes its section of docs/benchmarks.md (not a test).

    .venv/bin/cruisefmu build && .venv/bin/python benchmarks/export_fmu.py [--rounds 5]

The velocity step (30 s, 3000 steps of 0.01 s), in alternation so a drift of the shared
machine hits every variant:

* our master in this process (``Master``: initialize, then the stepping loop timed),
  Gauss-Seidel and Jacobi: its stepping loop is plain Python over ctypes, what a
  standard-library master inside an FMU would run;
* the exported FMU (``cruisefmu export-fmu``) driven by fmpy's ``FMU2Slave`` in this
  process: sequential (Gauss-Seidel), parallel in one thread and in one thread per child
  (Jacobi), and the sequential one with an outer step of 0.1 s (ten inner steps per call);
* the exported FMU in the C host of tests/c_host (``env -i``): the whole process, one output
  printed per step.

Correctness, once: each variant's largest difference from the master with the same
algorithm, and the container built by ``fmucontainer -container cruise.ssp:0.01`` from the
SSP package ``export-ssp`` writes (what the issue found): its outputs, and how far its
airspeed and altitude are from the trim after 10 s with nothing driven.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from run_benchmarks import machine  # noqa: E402

SCENARIO = ROOT / "scenarios" / "velocity_step.toml"
CRUISE = ROOT / "scenarios" / "cruise.toml"
HOST_SOURCE = ROOT / "tests" / "c_host" / "fmu_host.c"
STEP_AT = 100  # the reference step at t = 1 s


def master_loop(sc) -> tuple[tuple, np.ndarray]:
    """(wall, CPU) seconds of the stepping loop, and the airspeed at its start and end."""
    from cruisefmu.cosim.master import Master
    from cruisefmu.cosim.system import build_system
    m = Master(build_system(sc))
    try:
        m.initialize()
        v = [m.get("airframe.airspeed_mps")]
        t, cpu = time.perf_counter(), time.process_time()
        for _ in range(sc.algorithm.steps):
            m.step()
        loop = (time.perf_counter() - t, time.process_time() - cpu)
        v.append(m.get("airframe.airspeed_mps"))
    finally:
        m.close()
    return loop, np.array(v)


class Fmu:
    """An exported FMU through fmpy's FMU2Slave, unpacked once."""

    def __init__(self, path: Path):
        from fmpy import extract, read_model_description
        self.path, self.md = path, read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.dir = extract(str(path))

    def loop(self, h: float, steps: int) -> tuple[tuple, np.ndarray]:
        from fmpy.fmi2 import FMU2Slave
        f = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="bench")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        ref, out = [self.vr["airspeed_ref_mps"]], [self.vr["airspeed_mps"]]
        at = int(round(STEP_AT * 0.01 / h))
        start = f.getReal(out)[0]
        t, cpu = time.perf_counter(), time.process_time()
        for k in range(steps):
            if k == at:
                f.setReal(ref, [58.0])
            f.doStep(k * h, h)
        loop = (time.perf_counter() - t, time.process_time() - cpu)
        end = f.getReal(out)[0]
        f.terminate()
        f.freeInstance()
        return loop, np.array([start, end])


def c_host(fmu: Fmu, work: Path) -> tuple[float, float]:
    """Wall seconds of the C host process for the 30 s run (reference at 58 m/s from the
    start: the host sets inputs in initialization mode only), and the last airspeed."""
    exe = work / "fmu_host"
    if not exe.exists():
        subprocess.run(["gcc", "-std=c11", "-O2", "-o", str(exe), str(HOST_SOURCE), "-ldl"],
                       check=True)
        with zipfile.ZipFile(fmu.path) as z:
            z.extractall(work / "unzipped")
    args = [str(exe), "3000", "0.01", str(work / "unzipped"), fmu.md.coSimulation.modelIdentifier,
            fmu.md.guid, f"{fmu.vr['airspeed_ref_mps']}=58.0", f"?{fmu.vr['airspeed_mps']}"]
    t = time.perf_counter()
    res = subprocess.run(args, capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"},
                         cwd=work)
    wall = time.perf_counter() - t
    assert res.returncode == 0, res.stdout[-1000:] + res.stderr
    last = [line for line in res.stdout.splitlines() if line.startswith("out ")][-1]
    return wall, float(last.split()[-1])


def ssp_container(work: Path) -> dict:
    """``fmucontainer -container cruise.ssp:0.01`` on our SSP export of the trimmed cruise:
    its outputs, and its airspeed and altitude (link values, the only readable ones) after
    10 s with nothing driven, against the trim."""
    from fmu_manipulation_toolbox.assembly import Assembly
    from fmpy import read_model_description, simulate_fmu

    from cruisefmu.api import load_scenario
    from cruisefmu.cosim.ssp.write import export_ssp
    export_ssp(load_scenario(CRUISE), work / "cruise.ssp")
    Assembly("cruise.ssp", default_step_size=0.01, fmu_directory=work).make_fmu()
    md = read_model_description(str(work / "cruise.fmu"))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    res = simulate_fmu(str(work / "cruise.fmu"), stop_time=10.0, output_interval=0.01,
                       output=["airframe.airspeed_mps", "airframe.altitude_m"])
    return {"outputs": len(outputs), "airspeed": float(res["airframe.airspeed_mps"][-1]),
            "altitude": float(res["airframe.altitude_m"][-1])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--out", default=str(ROOT / "docs" / "benchmarks.md"))
    args = parser.parse_args()

    from cruisefmu.api import load_scenario
    from cruisefmu.export import export_fmu

    gs = load_scenario(SCENARIO)
    jac = replace(gs, algorithm=replace(gs.algorithm, method="jacobi"))
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        t = time.perf_counter()
        export_fmu(gs, work / "seq.fmu")
        export_s = time.perf_counter() - t
        export_fmu(jac, work / "par.fmu")
        export_fmu(jac, work / "mt.fmu", threads=True)
        fmus = {name: Fmu(work / f"{name}.fmu") for name in ("seq", "par", "mt")}
        variants = {
            "master, Gauss-Seidel": lambda: master_loop(gs),
            "master, Jacobi": lambda: master_loop(jac),
            "container, sequential (Gauss-Seidel)": lambda: fmus["seq"].loop(0.01, 3000),
            "container, parallel, 1 thread (Jacobi)": lambda: fmus["par"].loop(0.01, 3000),
            "container, parallel, 3 threads (Jacobi)": lambda: fmus["mt"].loop(0.01, 3000),
            "container, sequential, outer step 0.1 s": lambda: fmus["seq"].loop(0.1, 300),
        }
        times = {name: [] for name in variants}
        cpus = {name: [] for name in variants}
        last = {}
        host = []
        for _ in range(args.rounds):
            for name, run in variants.items():
                (seconds, cpu), values = run()
                times[name].append(seconds)
                cpus[name].append(cpu)
                last[name] = values[-1]
            host.append(c_host(fmus["seq"], work))
        (work / "ssp").mkdir()
        ssp = ssp_container(work / "ssp")

    med = {name: statistics.median(v) for name, v in times.items()}
    cpu = {name: statistics.median(v) for name, v in cpus.items()}
    same = {"master, Gauss-Seidel": "master, Gauss-Seidel", "master, Jacobi": "master, Jacobi"}
    rows = ["| variant | stepping loop, wall | per step, wall | CPU (all threads) | wall against "
            "our master (G-S), per round | airspeed at 30 s | differs from the master with the "
            "same algorithm by |", "|---|---|---|---|---|---|---|"]
    for name, seconds in med.items():
        base = "master, Jacobi" if "Jacobi" in name else "master, Gauss-Seidel"
        ratio = statistics.median(a / b for a, b in zip(times[name], times["master, Gauss-Seidel"]))
        rows.append(f"| {name} | {seconds:.3f} s ({min(times[name]):.3f}..{max(times[name]):.3f}) | "
                    f"{seconds / 3000 * 1e6:.0f} us | {cpu[name]:.3f} s | {ratio:.2f} x | "
                    f"{last[name]:.12f} m/s | "
                    f"{'-' if name in same else f'{abs(last[name] - last[base]):.1e} m/s'} |")
    host_wall = statistics.median(w for w, _ in host)
    body = f"""## The whole system as one FMU (`cruisefmu export-fmu`)

Measured by `benchmarks/export_fmu.py` ({args.rounds} rounds in alternation, medians, min..max);
machine: {machine()}. The velocity step of `scenarios/velocity_step.toml`, 30 s, steps of
0.01 s; our master in this process against the exported FMU (an FMUContainer of
fmu-manipulation-toolbox with our three FMUs inside) driven by fmpy's `FMU2Slave`. Only the
stepping loop is timed (instantiation and initialization apart); CPU time is the process's
(all threads), less sensitive to the load of the shared machine than wall time.
docs/decisions.md draws the conclusion.

{chr(10).join(rows)}

* The C host of tests/c_host (`env -i`, a fresh process: start of the children's Python,
  instantiation, 3000 steps, one output printed per step): {host_wall:.2f} s wall
  (reference at 58 m/s from the start; last airspeed {host[-1][1]:.12f} m/s).
* `cruisefmu export-fmu` itself (the system initialized once with the trim, the container
  built and packed): {export_s:.2f} s.
* The container that `fmucontainer -container cruise.ssp:0.01` builds from our
  `export-ssp` package of the trimmed cruise: {ssp['outputs']} outputs; with nothing driven,
  after 10 s its airspeed is {ssp['airspeed']:.3f} m/s and its altitude {ssp['altitude']:.1f} m
  (the trim: 54 m/s, 2438 m): it starts from the FMUs' declared start values, not the trim.
"""
    from cruisefmu.studies.docs_sections import write_section
    write_section(args.out, "export-fmu", body)
    print(body)


if __name__ == "__main__":
    main()
