"""A parameter the model rejects at initialization fails the run with the FMU's message,
not with a dead instance (pythonfmu reports exceptions there only as fmi2Fatal)."""
import json

import pytest

from cruisefmu.cli import main
from helpers.scenario_files import copy_scenario


@pytest.mark.parametrize("scenario, setting, message", [
    ("open_loop", "airframe.airspeed_start_mps=-5", "airspeed_start_mps=-5.0 must be > 0"),
    ("velocity_step", "autopilot.gamma_den_2=0", "compensator denominator is all zeros"),
])
def test_bad_parameter_at_initialization_fails_the_run_with_the_fmu_message(
        fmu_dir, tmp_path, capsys, scenario, setting, message):
    path = copy_scenario(scenario, tmp_path / "sc", fmu_dir)
    extra = ["--set", "autopilot.gamma_den_1=0", "--set", "autopilot.gamma_den_0=0"] \
        if scenario == "velocity_step" else []
    code = main(["run", str(path), "--set", setting, *extra, "--stop-time", "0.1", "--quiet",
                 "--no-plots", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1
    assert message in err and "initialization failed" in err and "Traceback" not in err
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["status"] == "failed" and message in record["message"]
