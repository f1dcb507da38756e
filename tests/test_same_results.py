"""The master gives the results it gave before the algorithm took over the coupling
(issue 30), bit for bit: every shipped scenario with Gauss-Seidel and with Jacobi, and a
system whose initialization does not settle, against tests/data/scenario_results_97a2af4.json
(written by tests/helpers/scenario_results.py from main at 97a2af4, with today's engine fit
file: the code before the algorithm took over the coupling, the data of now).

Every column's float64 bytes are compared through their SHA-256; where a digest differs,
the recorded samples say by how much and from when."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from helpers import scenario_results

RECORD = json.loads((Path(__file__).with_name("data") / "scenario_results_97a2af4.json").read_text())


@pytest.fixture(scope="module")
def runs(fmu_dir):
    return scenario_results.scenario_runs(fmu_dir)


def _parted(new: dict, old: dict) -> list[str]:
    """The columns whose values differ, with the first recorded sample that differs."""
    parted = []
    for name, column in old["columns"].items():
        if new["columns"][name]["sha256"] == column["sha256"]:
            continue
        where = next(((i, a, b) for i, a, b in zip(old["sample_index"], new["columns"][name]["samples"],
                                                   column["samples"]) if a != b), None)
        parted.append(f"{name}" + (f" (sample {where[0]}: {where[1]!r} against {where[2]!r})"
                                   if where else " (between the recorded samples)"))
    return parted


@pytest.mark.parametrize("run", sorted(RECORD))
def test_every_shipped_scenario_gives_the_results_of_97a2af4_bit_for_bit(runs, run):
    new, old = runs[run], RECORD[run]
    for key in ("status", "message", "steps", "time_reached_s", "start_values",
                "initialization", "warnings", "sample_index"):
        assert new[key] == old[key], (run, key)
    assert new["columns"].keys() == old["columns"].keys()
    assert _parted(new, old) == []
