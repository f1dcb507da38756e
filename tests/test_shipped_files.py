"""Every shipped scenario runs and every shipped sweep completes: `cruisefmu run` and
`cruisefmu sweep` exit 0 on each file of scenarios/ and scenarios/sweeps/ (the sweeps
reduced to the corners of their grids, on the session's Dask cluster); the one scenario
made to end in ground contact (dive.toml) ends so."""
from __future__ import annotations

import csv
import json
import shutil
import tomllib
from pathlib import Path

import pytest

from cruisefmu.cli import main
from helpers.scenario_files import SCENARIOS

SHIPPED_SCENARIOS = sorted(p.name for p in SCENARIOS.glob("*.toml"))
SHIPPED_SWEEPS = sorted(p.name for p in (SCENARIOS / "sweeps").glob("*.toml"))


@pytest.fixture(scope="module")
def tree(fmu_dir, tmp_path_factory) -> Path:
    """scenarios/ as shipped, next to a fmus/ folder holding the session's FMUs."""
    root = tmp_path_factory.mktemp("shipped")
    shutil.copytree(SCENARIOS, root / "scenarios")
    shutil.copytree(fmu_dir, root / "fmus")
    return root / "scenarios"


def test_there_are_shipped_files_to_check():
    assert len(SHIPPED_SCENARIOS) >= 5 and len(SHIPPED_SWEEPS) >= 2


# dive.toml flies into the ground on purpose: the airframe ends the run with ground
# contact, status terminated, which `cruisefmu run` reports with exit 1 (README)
ENDS_IN_GROUND_CONTACT = ("dive.toml",)


@pytest.mark.parametrize("name", SHIPPED_SCENARIOS)
def test_every_shipped_scenario_runs_to_its_stop_time(tree, tmp_path, capsys, name):
    out = tmp_path / "out"
    status = main(["run", str(tree / name), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    record = json.loads((out / "run.json").read_text())
    if name in ENDS_IN_GROUND_CONTACT:
        assert status == 1 and record["status"] == "terminated", err
        assert "ground contact" in record["message"] and "Traceback" not in err
    else:
        assert status == 0, err
        assert record["status"] == "completed"


def _toml(value) -> str:
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"
    raise TypeError(value)


def reduced(path: Path) -> Path:
    """The sweep with each grid cut to its two ends, each list of values to its first and
    last, each random axis to two samples; written beside it (relative paths still hold)."""
    data = tomllib.loads(path.read_text())
    for axis in data.get("axes", []):
        if "grid" in axis:
            axis["grid"] = {**axis["grid"], "num": min(2, axis["grid"]["num"])}
        for key in ("values", "labels"):
            if key in axis and len(axis[key]) > 2:
                axis[key] = [axis[key][0], axis[key][-1]]
        if "random" in axis:
            axis["random"] = {**axis["random"], "samples": min(2, axis["random"]["samples"])}
    lines = [f"{k} = {_toml(v)}" for k, v in data.items() if k != "axes"]
    for axis in data.get("axes", []):
        lines += ["", "[[axes]]"] + [f"{k} = {_toml(v)}" for k, v in axis.items()]
    target = path.with_name(f"reduced_{path.name}")
    target.write_text("\n".join(lines) + "\n")
    return target


@pytest.mark.parametrize("name", SHIPPED_SWEEPS)
def test_every_shipped_sweep_reduced_completes_every_run(tree, tmp_path, capsys, dask_client,
                                                         name):
    sweep = reduced(tree / "sweeps" / name)
    out = tmp_path / "out"
    status = main(["sweep", str(sweep), "--scheduler", dask_client.scheduler.address, "--out",
                   str(out), "--quiet"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert rows and all(r["status"] == "completed" for r in rows), [r["message"] for r in rows]


def test_the_velocity_step_envelope_is_flown_airborne():
    data = tomllib.loads((SCENARIOS / "sweeps" / "envelope_velocity_step.toml").read_text())
    altitude = next(a for a in data["axes"] if a["target"] == "trim.altitude_m")
    low = altitude["grid"]["start"] if "grid" in altitude else min(altitude["values"])
    assert low >= 300.0  # some hundreds of metres up
    assert not any(a["target"].endswith("ground_altitude_m") for a in data["axes"])
