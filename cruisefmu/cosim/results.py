"""Run outputs: results.csv written as the run goes, run.json at start and end.

results.csv: ``time_s [s]`` then ``instance.variable [unit]`` per recorded variable.
run.json: scenario, resolved parameters (with the parameter file and its
SHA-256) and start values, FMU files with GUID and SHA-256 (and the file a
``--swap`` replaced), ``--set`` values, algorithm, wall time, the FMUs' last
log messages and status (``running``, ``completed``, ``failed`` with the
message, or ``interrupted``), so a stopped run says so.
"""
from __future__ import annotations

import csv
import json
import platform
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .. import __version__
from .master import Master, RunState, record_ports, units
from .system import System, build_system


class CsvRecorder:
    def __init__(self, path: Path, header: list[str], flush_every_s: float = 1.0):
        self.file = open(path, "w", newline="", encoding="utf-8")
        self.writer = csv.writer(self.file)
        self.writer.writerow(header)
        self.flush_every_s, self._last = flush_every_s, time.monotonic()
        self.rows = 0

    def __call__(self, t: float, row: list[float]) -> None:
        self.writer.writerow([repr(float(t))] + [repr(float(v)) for v in row])
        self.rows += 1
        now = time.monotonic()
        if now - self._last > self.flush_every_s:
            self.file.flush()
            self._last = now

    def close(self) -> None:
        self.file.close()


def run_record(system: System, state: RunState, out_dir: Path) -> dict:
    sc = system.scenario
    return {
        "cruisefmu_version": __version__,
        "scenario": {"name": sc.name, "file": str(sc.path), "description": sc.description},
        "status": state.status, "message": state.message,
        "time_reached_s": state.time_s, "steps": state.steps,
        "wall_time_s": state.wall_time_s,
        "algorithm": asdict(sc.algorithm) | {"order": list(system.order)},
        "instances": {name: _instance_record(system, name) for name in system.fmus},
        "settings": {str(p): v for p, v in sc.settings.items()},
        "connections": [{"from": str(c.source), "to": [str(t) for t in c.targets]}
                        for c in sc.connections],
        "trim": state.trim, "start_values": state.start_values,
        "references": [{"variable": str(r.port), "kind": r.kind, "time_s": r.time_s,
                        "duration_s": r.duration_s, "delta": r.delta, "value": r.value}
                       for r in sc.references],
        "fmu_log": state.fmu_log,
        "results": "results.csv", "machine": platform.platform(),
    }


def _instance_record(system: System, name: str) -> dict:
    info, spec = system.fmus[name], system.scenario.instances[name]
    rec = {"fmu": str(info.path), "fmu_file": info.path.name, "guid": info.guid,
           "sha256": info.sha256, "model": info.description.modelName,
           "swapped_from": str(spec.original_fmu) if spec.original_fmu is not None else None,
           "parameters": system.parameters.get(name, spec.all_parameters),
           "parameter_file": None}
    if spec.parameter_file is not None:
        rec["parameter_file"] = {"path": str(spec.parameter_file),
                                 "sha256": spec.parameter_file_sha256,
                                 "parameters": spec.file_parameters}
    return rec


def write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".json.part")
    tmp.write_text(json.dumps(data, indent=2, default=str) + "\n", encoding="utf-8")
    tmp.replace(path)


def run_scenario(scenario, out_dir: Path | str, progress: bool = True) -> tuple[RunState, Path]:
    """Check, run and record one scenario into out_dir; returns the final state."""
    out_dir = Path(out_dir)
    system = build_system(scenario)
    out_dir.mkdir(parents=True, exist_ok=True)
    ports = record_ports(system)
    header = ["time_s [s]"] + [f"{p} [{u}]" for p, u in zip(ports, units(system, ports))]
    master = Master(system)
    write_json(out_dir / "run.json", run_record(system, master.state, out_dir))
    recorder = CsvRecorder(out_dir / "results.csv", header)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=scenario.algorithm.steps, desc=scenario.name, unit="step",
                   disable=None, leave=False, mininterval=0.5)
    try:
        state = master.run(recorder, bar.update if bar is not None else None)
    finally:
        recorder.close()
        if bar is not None:
            bar.close()
    write_json(out_dir / "run.json", run_record(system, state, out_dir))
    return state, out_dir


def read_results(path: Path | str) -> dict:
    """results.csv as {column name without unit: numpy array}."""
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [[float(v) for v in row] for row in reader]
    data = np.array(rows).reshape(-1, len(header))
    return {h.split(" [")[0]: data[:, i] for i, h in enumerate(header)}
