"""Run outputs: results.csv written as the run goes, run.json at start and end, and the
in-memory ``Result`` of the Python API.

results.csv: ``time_s [s]`` then ``instance.variable [unit]`` per recorded variable.
run.json: scenario, resolved parameters (with the parameter file and its
SHA-256) and start values, FMU files with GUID and SHA-256 (and the file a
``--swap`` replaced), ``--set`` values, algorithm, wall time, the FMUs' last
log messages and status (``running``, ``completed``, ``terminated`` or ``failed``
with the message, or ``interrupted``), so a stopped run says so.
"""
from __future__ import annotations

import csv
import json
import platform
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .. import __version__
from .master import Master, RunState, record_ports, units
from .observers import CsvRecorder, MemoryRecorder, Progress
from .system import System, build_system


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
        "initialization": state.initialization, "start_values": state.start_values,
        "warnings": state.warnings,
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


def run_scenario(scenario, out_dir: Path | str, progress: bool = True,
                 pool=None) -> tuple[RunState, Path]:
    """Check (unless given a checked ``System``), run and record one scenario into
    out_dir; returns the final state."""
    out_dir = Path(out_dir)
    system = scenario if isinstance(scenario, System) else build_system(scenario)
    scenario = system.scenario
    out_dir.mkdir(parents=True, exist_ok=True)
    master = Master(system, pool)
    write_json(out_dir / "run.json", run_record(system, master.state, out_dir))
    ports = record_ports(system)
    observers = [CsvRecorder(out_dir / "results.csv", ports, units(system, ports))]
    if progress:
        observers.append(Progress(scenario.algorithm.steps, scenario.name))
    state = master.run(observers=observers)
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


class Result:
    """One run in memory: ``time_s`` and each recorded variable as numpy arrays
    (``result["airframe.airspeed_mps"]``), their ``units``, and how the run ended
    (``status``, ``message``, ``state``)."""

    def __init__(self, system: System, state: RunState, recorder: MemoryRecorder):
        data = recorder.array()
        self.system, self.state = system, state
        self.time_s = data[:, 0]
        self.names = [str(p) for p in recorder.ports]
        self.units = dict(zip(self.names, recorder.units))
        self.values = {n: data[:, i + 1] for i, n in enumerate(self.names)}

    @property
    def status(self) -> str:
        return self.state.status

    @property
    def message(self) -> str:
        return self.state.message

    @property
    def ok(self) -> bool:
        return self.state.status == "completed"

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.values[name]
        except KeyError:
            raise KeyError(f"{name!r} was not recorded (recorded: {', '.join(self.names)})") from None

    def __repr__(self) -> str:
        return (f"<Result {self.system.scenario.name}: {self.status}, {len(self.time_s)} samples "
                f"to t={self.time_s[-1] if len(self.time_s) else 0:g} s, {len(self.names)} variables>")

    def to_csv(self, path: Path | str) -> Path:
        """results.csv in the format ``cruisefmu run`` writes (units in the header)."""
        path = Path(path)
        recorder = CsvRecorder(path, self.names, [self.units[n] for n in self.names])
        columns = [self.values[n] for n in self.names]
        for i, t in enumerate(self.time_s):
            recorder.sample(t, [c[i] for c in columns])
        recorder.finished(self.state)
        return path

    def to_dataframe(self):
        """A pandas DataFrame indexed by ``time_s`` (needs pandas, not a dependency)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Result.to_dataframe needs pandas (pip install pandas)") from None
        return pd.DataFrame(self.values, index=pd.Index(self.time_s, name="time_s"))

    def plot(self, variables=None, path: Path | str | None = None, title: str | None = None):
        """One panel per variable against time; saved to ``path`` if given. Returns the
        matplotlib Figure."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        names = list(variables) if variables is not None else self.names
        fig = Figure(figsize=(8, 1.8 * len(names) + 0.6), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
        for ax, name in zip(axes, names):
            ax.plot(self.time_s, self[name], lw=1.2)
            ax.set_ylabel(f"{name}\n[{self.units.get(name) or '-'}]", fontsize=8)
            ax.grid(True, alpha=0.3)
        axes[-1].set_xlabel("time [s]")
        fig.suptitle(title or f"{self.system.scenario.name} ({self.status})")
        if path is not None:
            fig.savefig(path, dpi=110)
        return fig
