"""A parameter the model rejects fails the run with the FMU's message, not with a dead
instance: at fmi2SetReal (outside its range), at the first fmi2GetReal of the outputs in
initialization mode (no outputs for these values) or at fmi2ExitInitializationMode (values
that do not fit together)."""
import json

import pytest

from cruisefmu.cli import main
from helpers.scenario_files import copy_scenario


@pytest.mark.parametrize("scenario, setting, message", [
    ("open_loop", "airframe.ground_altitude_m=3000",
     "fmi2ExitInitializationMode: InitializationError: initialization failed: "
     "altitude_start_m=2438.0 is below ground_altitude_m=3000.0"),
    ("velocity_step", "autopilot.gamma_den_2=0",
     "fmi2GetReal: InputError: no outputs for the current values: compensator denominator is "
     "all zeros"),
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
    assert message in err and "Traceback" not in err, err
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["status"] == "failed" and message in record["message"]
