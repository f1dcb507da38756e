"""One run into a folder: ``results.csv`` written as the run goes and ``run.json`` at the
start and at the end, plus the samples in memory (a ``Result``), so nothing is read back.

results.csv: ``time_s [s]`` then ``instance.variable [unit]`` per recorded variable.
run.json: scenario, resolved parameters (with the parameter file and its SHA-256) and
start values, FMU files with GUID and SHA-256 (and the file a ``--swap`` replaced),
``--set`` values, algorithm, wall time, the FMUs' last log messages and status
(``running``, ``completed``, ``terminated`` or ``failed`` with the message, or
``interrupted``), so a stopped run says so.
"""
from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from ..provenance import machine
from ..version import __version__
from .master import Master, RunState, record_ports, units
from .observers import CsvRecorder, MemoryRecorder, Progress
from .results import Result
from .system import System


def run_record(system: System, state: RunState) -> dict:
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
        "initialization": state.initialization, "start_values": state.start_values,
        "warnings": state.warnings,
        "references": [{"variable": str(r.port), "kind": r.kind, "time_s": r.time_s,
                        "duration_s": r.duration_s, "delta": r.delta, "value": r.value}
                       for r in sc.references],
        "fmu_log": state.fmu_log,
        "results": "results.csv", "machine": machine(),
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
    """``data`` as JSON at ``path``, replaced atomically (a reader never sees half a file)."""
    tmp = path.with_suffix(".json.part")
    tmp.write_text(json.dumps(data, indent=2, default=str) + "\n", encoding="utf-8")
    tmp.replace(path)


def run_into(system: System, out_dir: Path | str, progress: bool = True, pool=None) -> Result:
    """Run the checked ``system`` and record it into ``out_dir`` (created if need be);
    returns the run as a ``Result`` (its ``state`` says how it ended)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    master = Master(system, pool)
    write_json(out_dir / "run.json", run_record(system, master.state))
    ports = record_ports(system)
    memory = MemoryRecorder()
    observers = [CsvRecorder(out_dir / "results.csv", ports, units(system, ports)), memory]
    if progress:
        observers.append(Progress(system.scenario.algorithm.steps, system.scenario.name))
    state = master.run(observers=observers)
    write_json(out_dir / "run.json", run_record(system, state))
    return Result.of_run(system, state, memory)
