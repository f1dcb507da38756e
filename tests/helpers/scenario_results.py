"""The results of every shipped scenario with each fixed-step algorithm, to compare two
versions of the master bit for bit.

``scenario_runs(fmu_dir)`` runs each ``scenarios/*.toml`` through ``cruisefmu.api.simulate``
with the FMUs of ``fmu_dir``, once per method (``gauss-seidel``, ``jacobi``), to
``STOP_TIME_S`` (5 s past the reference steps at 1 s; the dive ends at ground contact
before its own stop time and runs whole), every output recorded at every step; and one
system with an algebraic loop that the initialization cannot settle (its warning). Per
run: status, message, steps, time reached, start values, the initializer's record, the
warnings and, per column, the SHA-256 of its float64 bytes (little-endian) with the values
every ``EVERY_S`` (to show where two versions part when the digests differ).

``python tests/helpers/scenario_results.py OUT.json [FMU_DIR]`` writes that record.
tests/data/scenario_results_97a2af4.json is the record of main at 97a2af4 (before the
algorithm took over the coupling, issue 30), written from that checkout with the FMUs that
``make demo`` built there, its engine fit file replaced by today's (issue 33 made the shipped
fits Python-float arithmetic, which moved the complex engine by 4e-14 relative); tests/test_same_results.py compares today's master with it. This
file uses only what both versions have: ``cruisefmu.api`` (``load_scenario``, ``simulate``,
``SystemBuilder``) and the ``method`` field of the scenario's algorithm record.
"""
from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
METHODS = ("gauss-seidel", "jacobi")
STOP_TIME_S = {"dive": None}   # None: the scenario's own stop time; others: DEFAULT_STOP_S
DEFAULT_STOP_S = 6.0
EVERY_S = 0.5


def digest(values) -> str:
    return hashlib.sha256(np.ascontiguousarray(values, dtype="<f8").tobytes()).hexdigest()


def _record(result) -> dict:
    state = result.state
    t = result.time_s
    keep = [int(i) for i in np.flatnonzero(np.isclose(np.mod(t + 1e-9, EVERY_S), 0.0, atol=1e-6))]
    keep = sorted(set(keep) | {len(t) - 1})
    return {"status": state.status, "message": state.message, "steps": state.steps,
            "time_reached_s": state.time_s, "start_values": state.start_values,
            "initialization": state.initialization, "warnings": list(state.warnings),
            "sample_index": keep,
            "columns": {name: {"sha256": digest(result[name]),
                               "samples": [float(result[name][i]) for i in keep]}
                        for name in ["time_s", *result.names]}}


def loop_system(fmu_dir: Path):
    """The autopilot alone, its elevator command fed back as its pitch angle: an algebraic
    loop the initialization's passes cannot settle (``iterate_loops`` lets it run)."""
    from cruisefmu.api import SystemBuilder
    design = ROOT / "scenarios" / "designs" / "autopilot_complex.toml"
    b = SystemBuilder("loop", stop_time_s=0.5).add("ap", Path(fmu_dir) / "Autopilot.fmu",
                                                   parameter_file=design)
    b.connect("ap.elevator_cmd_rad", "ap.theta_rad")
    b.algorithm(iterate_loops=True)
    return b


def scenario_runs(fmu_dir: Path) -> dict:
    """{"<scenario>/<method>": record} for every shipped scenario and the loop system."""
    from cruisefmu.api import load_scenario, simulate
    runs = {}
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        sc = load_scenario(path, fmu_dir=fmu_dir)
        stop = STOP_TIME_S.get(sc.name, DEFAULT_STOP_S)
        for method in METHODS:
            run = replace(sc, algorithm=replace(sc.algorithm, method=method))
            runs[f"{sc.name}/{method}"] = _record(simulate(run, stop_time=stop))
    for method in METHODS:
        b = loop_system(fmu_dir).algorithm(method=method)
        runs[f"loop/{method}"] = _record(simulate(b))
    return runs


def main(argv: list[str]) -> None:
    out = Path(argv[0])
    fmu_dir = Path(argv[1]) if len(argv) > 1 else ROOT / "fmus"
    out.write_text(json.dumps(scenario_runs(fmu_dir), indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
