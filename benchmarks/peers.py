"""The same co-simulation in cruisefmu's master and in two peers, alternated in one run;
writes its section of docs/benchmarks.md (not a test).

    .venv/bin/cruisefmu build && .venv/bin/python benchmarks/peers.py [--rounds 7]

The system: ``scenarios/velocity_step.toml`` (Airframe, EngineComplex and Autopilot FMUs,
16 connections, the 54 m/s, 2438 m trim, the airspeed reference 54 -> 58 m/s at 1 s,
30 s at 0.01 s), every output of every FMU recorded at every step, the same FMU files:

* **cruisefmu**: ``cruisefmu.simulate()`` of the scenario, as it is (Gauss-Seidel) and with
  ``method = "jacobi"`` (the peers' scheme);
* **OSP libcosim** (libcosimpy, its C library and default worker threads): an execution
  built from the same FMU files, start values (parameters and the trim, computed by our
  master's initialization without stepping) and connections, a time-series observer of
  every output, an override manipulator setting the reference at 1 s, the samples read back;
* **fmpy's SSP master** (``fmpy.ssp.simulation.simulate_ssp``, Jacobi) on the package of
  ``cruisefmu export-ssp``, the reference given as a system input connected to the
  autopilot (fmpy records every connector).

Each timing covers what a user of the tool waits for from the FMU files to the samples in
memory: unpacking, instantiation, initialization, 3000 steps, recording.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
import zipfile
from dataclasses import replace
from pathlib import Path
from xml.etree import ElementTree as ET

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from bench_env import fmus_missing, load_average, machine  # noqa: E402

SCENARIO = ROOT / "scenarios" / "velocity_step.toml"


def scenario():
    from cruisefmu.api import load_scenario
    return load_scenario(SCENARIO)


# ------------------------------------------------------------------ cruisefmu
def cruisefmu_run(sc) -> tuple[float, int, float]:
    """(seconds, variables recorded, final airspeed m/s)."""
    from cruisefmu.api import simulate
    t = time.perf_counter()
    r = simulate(sc)
    elapsed = time.perf_counter() - t
    assert r.ok, r.message
    return elapsed, len(r.names), float(r["airframe.airspeed_mps"][-1])


# ------------------------------------------------------------------ OSP libcosim
class Libcosim:
    """The scenario as a libcosim execution (libcosim_run.py), built afresh for every run."""

    def __init__(self, sc):
        from libcosim_run import LibcosimRun
        self.execution = LibcosimRun(sc)
        assert len(self.execution.events) == 1   # the velocity step's reference

    def run(self) -> tuple[float, int, float]:
        samples = self.execution.run()
        series = samples.values
        steps = self.execution.sc.algorithm.steps
        assert all(len(s) == steps for s in series.values()), [len(s) for s in series.values()]
        speed = next(v for p, v in series.items() if p.variable == "airspeed_mps")
        return samples.wall_time_s, len(series), float(speed[-1])


def libcosim_threads() -> str:
    return f"its default worker pool on {os.cpu_count()} cores"


# ------------------------------------------------------------------ fmpy's SSP master
SSD, SSC = ("http://ssp-standard.org/SSP1/SystemStructureDescription",
            "http://ssp-standard.org/SSP1/SystemStructureCommon")


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def with_reference_input(package: Path, port) -> None:
    """Add a system input connector named after ``port`` and connect it to that input (an SSP
    master can drive a system input over time; fmpy's ``simulate_ssp(input=...)`` does)."""
    with zipfile.ZipFile(package) as z:
        members = {n: z.read(n) for n in z.namelist()}
    root = ET.fromstring(members["SystemStructure.ssd"])
    system = root.find(_q(SSD, "System"))
    connectors = ET.Element(_q(SSD, "Connectors"))
    connector = ET.SubElement(connectors, _q(SSD, "Connector"), name=port.variable, kind="input")
    ET.SubElement(connector, _q(SSC, "Real"))
    system.insert(0, connectors)  # Connectors come first in a System (the schema's order)
    for component in system.find(_q(SSD, "Elements")):
        if component.get("name") == port.instance:
            own = component.find(_q(SSD, "Connectors"))
            c = ET.SubElement(own, _q(SSD, "Connector"), name=port.variable, kind="input")
            ET.SubElement(c, _q(SSC, "Real"))
    ET.SubElement(system.find(_q(SSD, "Connections")), _q(SSD, "Connection"),
                  startConnector=port.variable, endElement=port.instance, endConnector=port.variable)
    members["SystemStructure.ssd"] = ET.tostring(root, xml_declaration=True, encoding="UTF-8")
    with zipfile.ZipFile(package, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)


class FmpySsp:
    def __init__(self, sc, folder: Path):
        from cruisefmu.cosim.events import reference_level
        from cruisefmu.cosim.ssp.write import export_ssp, fmpy_parameter_set
        from cruisefmu.cosim.system import build_system
        self.sc = sc
        system = build_system(sc)
        (self.reference, events), = system.references.items()
        self.path = export_ssp(sc, folder / f"{sc.name}.ssp")
        with_reference_input(self.path, self.reference)
        self.parameters = fmpy_parameter_set(self.path)
        initial = next(p.value for p in self.parameters.parameters if p.name == str(self.reference))

        def level(t: float) -> float:
            value = reference_level(events, t, initial)
            return initial if value is None else value
        self.input = {self.reference.variable: level}
        self.outputs = [f"{name}.{v}" for name in system.fmus for v in system.fmus[name].outputs()]

    def run(self) -> tuple[float, int, float]:
        from fmpy.ssp.simulation import simulate_ssp
        alg = self.sc.algorithm
        t = time.perf_counter()
        result = simulate_ssp(str(self.path), stop_time=alg.stop_time_s, step_size=alg.step_s,
                              parameter_set=self.parameters, input=self.input)
        elapsed = time.perf_counter() - t
        names = result.dtype.names
        speed = next(n for n in names if n.endswith("airframe.airspeed_mps"))
        recorded = sum(1 for n in names if any(n.endswith(o) for o in self.outputs))
        return elapsed, recorded, float(result[speed][-1])


# ------------------------------------------------------------------ report
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--out", default=str(ROOT / "docs" / "benchmarks.md"))
    args = ap.parse_args(argv)
    if fmus_missing():
        return 2
    from importlib.metadata import PackageNotFoundError, version
    try:
        versions = {p: version(p) for p in ("libcosimpy", "fmpy")}
    except PackageNotFoundError:
        print("libcosimpy is not installed: make .venv/bin/.installed-test (the test extra)",
              file=sys.stderr)
        return 2
    load_before = load_average()
    sc = scenario()
    jacobi = replace(sc, algorithm=replace(sc.algorithm, method="jacobi"))
    with tempfile.TemporaryDirectory() as tmp:
        peers = {"cruisefmu (Gauss-Seidel, the scenario's)": lambda: cruisefmu_run(sc),
                 "cruisefmu (Jacobi)": lambda: cruisefmu_run(jacobi),
                 "OSP libcosim": Libcosim(sc).run,
                 "fmpy's SSP master (Jacobi)": FmpySsp(sc, Path(tmp)).run}  # names as below
        for run in peers.values():  # warm: FMU files read, bundles imported, tables built
            run()
        times = {name: [] for name in peers}
        recorded, final = {}, {}
        for _ in range(args.rounds):
            for name, run in peers.items():
                elapsed, recorded[name], final[name] = run()
                times[name].append(elapsed)
    load_after = load_average()
    ours, libcosim_name, fmpy_name = "cruisefmu (Jacobi)", "OSP libcosim", "fmpy's SSP master (Jacobi)"
    med = {name: statistics.median(t) for name, t in times.items()}

    def ratio(name):  # per round, against our Jacobi run of the same round
        return [a / b for a, b in zip(times[name], times[ours])]

    rows = []
    for name in peers:
        r = ratio(name)
        rows.append(f"| {name} | {med[name]:.3f} s ({min(times[name]):.3f}..{max(times[name]):.3f}) | "
                    f"{statistics.median(r):.2f} x ({min(r):.2f}..{max(r):.2f}) | {recorded[name]} | "
                    f"{final[name]:.4f} |")
    slowest_peer = min(statistics.median(ratio(n)) for n in peers if not n.startswith("cruisefmu"))
    body = f"""## cruisefmu beside libcosim and fmpy on the same system (`benchmarks/peers.py`)

Measured on {time.strftime('%Y-%m-%d %H:%M')}; machine: {machine()}; load average (1/5/15 min)
{load_before} before and {load_after} after (the 2 cores are shared). libcosimpy
{versions['libcosimpy']} (OSP libcosim, {libcosim_threads()}), fmpy {versions['fmpy']} (`simulate_ssp`). The velocity step:
3 FMUs (the same files), 16 connections, trimmed at 54 m/s and 2438 m, reference 54 -> 58 m/s at
1 s, 30 s at 0.01 s, every output of every FMU recorded at every step; each timing from the FMU
files to the samples in memory (unpacking, instantiation, initialization, 3000 steps, recording).
Each unpacks the FMUs its own way: cruisefmu leaves the CPython each FMU carries packed (8.3 of
its 8.8 MB; the runtime joins the running interpreter, docs/decisions.md), the peers unpack it all.
{args.rounds} rounds after one warm-up run each, the four alternated in every round; medians (ranges
min..max), ratios per round against cruisefmu with the peers' Jacobi scheme.
Re-run: `.venv/bin/python benchmarks/peers.py`.

| master | wall time | / cruisefmu (Jacobi) | outputs recorded | airspeed at 30 s (m/s) |
|---|---|---|---|---|
{chr(10).join(rows)}

cruisefmu is {'at least as fast as' if slowest_peer >= 1.0 else '**slower than**'} both peers
(the nearer one takes {slowest_peer:.2f} x its time). fmpy records every connector (the 27
outputs, the connected inputs and the reference), reads them one `fmi2GetReal` each and starts
every connector at 0.0, so its first step gives the autopilot zero airspeed (docs/master.md):
its airspeed at 30 s differs from ours by {final[fmpy_name] - final[ours]:+.1e} m/s, libcosim's by
{final[libcosim_name] - final[ours]:+.1e} m/s. libcosim starts from the same start values and steps the three
FMUs on its worker threads; each FMU call takes the Python interpreter's lock, so they run one
at a time, plus the threads' hand-overs. Our master makes its FMI calls through bare function
pointers on batched, preallocated buffers (docs/benchmarks.md, the split of a step).
"""
    from cruisefmu.studies.docs_sections import write_section
    write_section(args.out, "peers", body)
    print(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
