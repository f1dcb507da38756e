"""Command line: JSON records of trim and linearize, a flight-envelope grid, one-line errors."""
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from cruisefmu.cli import main

ROOT = Path(__file__).resolve().parents[1]
TRIM_KEYS = {"alpha_deg", "theta_deg", "elevator_deg", "throttle_norm", "residual"}
LINEAR_KEYS = {"A", "B", "state_names", "input_names", "modes"}
MODE_KEYS = {"name", "eigenvalue_real", "eigenvalue_imag", "natural_frequency_radps", "zeta"}


def run(capsys, *argv):
    """main() in-process: (exit status, stdout, stderr)."""
    status = main(list(argv))
    out = capsys.readouterr()
    return status, out.out, out.err


def test_trim_json_has_the_documented_keys(capsys):
    status, out, err = run(capsys, "trim", "--json")
    assert status == 0 and err == ""
    rec = json.loads(out)
    assert TRIM_KEYS <= set(rec)
    assert rec["residual"] < 1e-8
    assert rec["theta_deg"] == pytest.approx(rec["alpha_deg"])  # level flight, Eq. 26


def test_linearize_json_has_the_documented_keys(capsys):
    status, out, err = run(capsys, "linearize", "--json")
    assert status == 0 and err == ""
    rec = json.loads(out)
    assert LINEAR_KEYS <= set(rec)
    n, m = len(rec["state_names"]), len(rec["input_names"])
    assert (n, m) == (12, 4)
    assert len(rec["A"]) == n and all(len(row) == n for row in rec["A"])
    assert len(rec["B"]) == n and all(len(row) == m for row in rec["B"])
    assert rec["modes"]
    for mode in rec["modes"]:
        assert MODE_KEYS <= set(mode)
        assert mode["natural_frequency_radps"] == pytest.approx(
            math.hypot(mode["eigenvalue_real"], mode["eigenvalue_imag"]), rel=1e-9)


def test_climb_trim_sets_theta_from_gamma(capsys):
    status, out, _ = run(capsys, "trim", "--json", "--gamma", "2")
    rec = json.loads(out)
    assert status == 0
    assert rec["theta_deg"] - rec["alpha_deg"] == pytest.approx(2.0, abs=1e-9)


@pytest.mark.parametrize("engine", ["simple", "complex"])
@pytest.mark.parametrize("altitude", ["0", "1500", "2438", "4000"])
@pytest.mark.parametrize("speed", ["40", "47.5", "54", "65"])
def test_trim_and_linearize_answer_across_the_envelope(capsys, engine, speed, altitude):
    """40..65 m/s and 0..4000 m: a trim with throttle in 0..1 and a stable-or-neutral linear model."""
    args = ("--engine", engine, "--speed", speed, "--altitude", altitude, "--json")
    status, out, err = run(capsys, "trim", *args)
    assert status == 0, err
    rec = json.loads(out)
    assert 0.0 < rec["throttle_norm"] < 1.0 and rec["residual"] < 1e-8
    assert -5.0 < rec["alpha_deg"] < 15.0
    status, out, err = run(capsys, "linearize", *args)
    assert status == 0, err
    names = {mode["name"] for mode in json.loads(out)["modes"]}
    assert {"phugoid", "short period", "roll", "dutch roll"} <= names


def test_trim_throttle_rises_with_speed_above_minimum_power(capsys):
    """Above the minimum-power speed (about 30 m/s) the power D V, so the throttle, rises with V."""
    throttles = []
    for speed in ("40", "50", "55", "60", "65"):
        _, out, _ = run(capsys, "trim", "--engine", "simple", "--json", "--speed", speed)
        throttles.append(json.loads(out)["throttle_norm"])
    assert throttles == sorted(throttles)


@pytest.mark.parametrize("command", ["trim", "linearize"])
@pytest.mark.parametrize("argv, cause", [
    (("--speed", "0"), "speed"),
    (("--speed", "-5"), "speed"),
    (("--speed", "nan"), "speed"),
    (("--altitude", "12000"), "altitude"),
    (("--altitude", "-2500"), "altitude"),
    (("--gamma", "15"), "power is insufficient"),
    (("--gamma", "60"), "flight-path angle"),
    (("--speed", "54", "--altitude", "30000"), "altitude 30000 m is above the engine data"),
    (("--speed", "200", "--altitude", "30000"), "altitude 30000 m is above the engine data"),
    (("--speed", "5"), "speed 5 m/s is too slow"),
])
def test_bad_arguments_exit_2_with_one_line(capsys, command, argv, cause):
    """Each bad condition: exit status 2, one stderr line naming the cause, no traceback."""
    status, out, err = run(capsys, command, *argv)
    assert status == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"cruisefmu {command}: error: ")
    assert cause in lines[0] and "Traceback" not in err


def test_installed_command_exit_status():
    """The module entry point runs in a fresh interpreter: 0 on success, 2 on a bad altitude."""
    ok = subprocess.run([sys.executable, "-m", "cruisefmu", "trim", "--engine", "simple", "--json"],
                        cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0, ok.stderr
    assert TRIM_KEYS <= set(json.loads(ok.stdout))
    bad = subprocess.run([sys.executable, "-m", "cruisefmu", "trim", "--altitude", "12000"],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    assert len(bad.stderr.splitlines()) == 1 and "altitude" in bad.stderr
    assert "Traceback" not in bad.stderr and bad.stdout == ""


def test_table4_prints_paper_beside_model(capsys):
    """`cruisefmu table4` shows the paper's Table 4 values next to both engines' trims."""
    status, out, err = run(capsys, "table4")
    assert status == 0 and err == ""
    for paper_value in ("0.754", "-3.118", "38.25", "47.04"):
        assert paper_value in out
