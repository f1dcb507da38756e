"""The FMI 3.0 FMUs in a host that is not Python: tests/c_host/fmu3_host.c, a plain C FMI
3.0 host (Co-Simulation, and Model Exchange with explicit Euler and events; every status
checked), run as a separate process with an empty environment (``env -i PATH=/usr/bin:/bin``)
from a temporary working directory, and again with every Python installation of the machine
hidden (``unshare -m``; root only). Its numbers are the FMI 2.0 twins' in the FMI 2.0 hosts
(tests/c_host/fmu_host.c, me_host.c, which tests/test_c_host.py and test_c_host_me.py hold
to fmpy), bit for bit; the end of the simulation in a Co-Simulation step is
terminateSimulation at the moment of contact."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
from fmpy import read_model_description
from test_c_host import INPUTS, STEP_S, STEPS, run_host
from test_c_host import fmu_args as fmu2_cs_args
from test_c_host_me import DIVE, RUNS, command, fmu_args, lines

from helpers.c_hosts import compile_c, run_hidden, unzip
from helpers.hidden_python import CLEAN_ENV

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")

MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
ME_STEPS, ME_STEP_S = 2000, 1e-3  # test_c_host_me's run: 2 s of explicit Euler


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("c hosts")
    return {name: compile_c(f"{name}.c", folder / name) for name in ("fmu3_host", "fmu_host",
                                                                       "me_host")}


def _unzipped(fmu_dir: Path, root: Path) -> dict:
    return {m: (unzip(fmu_dir / f"{m}.fmu", root / f"{m} unzipped"),
                read_model_description(str(fmu_dir / f"{m}.fmu"))) for m in MODELS}


@pytest.fixture(scope="module")
def fmus(fmu_dir, fmu3_dir, tmp_path_factory) -> tuple[dict, dict]:
    """(FMI 2.0, FMI 3.0): model -> (unzip folder, model description); names with a space."""
    return (_unzipped(fmu_dir, tmp_path_factory.mktemp("fmi2 fmus")),
            _unzipped(fmu3_dir, tmp_path_factory.mktemp("fmi3 fmus")))


def _outputs(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.causality == "output"]


def cs_groups(fmus3) -> list[list[str]]:
    return [fmu_args(*fmus3[m], INPUTS[m], [], _outputs(fmus3[m][1])) for m in MODELS]  # no events


def me_groups(fmus3) -> list[list[str]]:
    return [fmu_args(*fmus3[m], *RUNS[m], _outputs(fmus3[m][1])) for m in MODELS]


def fmu3_command(host, mode: str, groups, steps: int, h: float) -> list[str]:
    return [str(host), mode, *command(host, groups, steps, h)[1:]]


def _run(args, cwd: Path) -> subprocess.CompletedProcess:
    res = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=cwd, env=CLEAN_ENV)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr
    assert "log 3" not in res.stdout and "status " not in res.stdout, res.stdout[-3000:]
    return res


@pytest.fixture(scope="module")
def cs_run(hosts, fmus, tmp_path_factory):
    return _run(fmu3_command(hosts["fmu3_host"], "cs", cs_groups(fmus[1]), STEPS, STEP_S),
                tmp_path_factory.mktemp("cs run"))


@pytest.fixture(scope="module")
def me_run(hosts, fmus, tmp_path_factory):
    return _run(fmu3_command(hosts["fmu3_host"], "me", me_groups(fmus[1]), ME_STEPS, ME_STEP_S),
                tmp_path_factory.mktemp("me run"))


def test_each_fmu_runs_as_cosimulation_as_its_fmi2_twin_in_the_fmi2_host_bit_for_bit(
        hosts, fmus, cs_run, tmp_path):
    groups = [fmu2_cs_args(*fmus[0][m], INPUTS[m], _outputs(fmus[0][m][1])) for m in MODELS]
    fmi2 = run_host(hosts["fmu_host"], groups, STEPS, STEP_S, tmp_path)
    assert fmi2.returncode == 0, fmi2.stderr
    for i in range(len(MODELS)):
        got = lines(cs_run.stdout, "out", i)
        assert len(got) == STEPS + 1 and got == lines(fmi2.stdout, "out", i), MODELS[i]
    assert list(tmp_path.iterdir()) == []   # nothing written to the working directory


def test_each_fmu_runs_as_model_exchange_with_euler_as_its_fmi2_twin_bit_for_bit(hosts, fmus,
                                                                               me_run, tmp_path):
    groups = [fmu_args(*fmus[0][m], *RUNS[m], _outputs(fmus[0][m][1])) for m in MODELS]
    fmi2 = _run(command(hosts["me_host"], groups, ME_STEPS, ME_STEP_S), tmp_path)
    for kind in ("out", "event", "terminated"):
        for i in range(len(MODELS)):
            assert lines(me_run.stdout, kind, i) == lines(fmi2.stdout, kind, i), (kind, MODELS[i])
    assert lines(me_run.stdout, "event", 0)    # the throttle step's events are there


def test_ground_contact_ends_a_cosimulation_run_at_the_moment_of_contact(hosts, fmus, tmp_path):
    folder, md = fmus[1]["Airframe"]
    group = fmu_args(folder, md, {**DIVE, "thrust_N": 100.0, "elevator_cmd_rad": -0.05}, [],
                      ["altitude_m"])
    res = _run(fmu3_command(hosts["fmu3_host"], "cs", [group], 200, 0.01), tmp_path)
    (ended,) = [line.split() for line in res.stdout.splitlines() if line.startswith("terminated")]
    (message,) = [line for line in res.stdout.splitlines() if " logEvents ground contact" in line]
    k, contact = int(ended[2]), float(ended[3])
    assert (k - 1) * 0.01 < contact < k * 0.01       # lastSuccessfulTime: inside the last step
    assert f"ground contact at t={contact:.6g} s" in message
    assert len(lines(res.stdout, "out", 0)) == k     # no output after the end


def test_every_fmu_runs_both_ways_with_no_python_installation_visible_bit_for_bit(
        hosts, fmus, cs_run, me_run, tmp_path_factory):
    folders = [fmus[1][m][0] for m in MODELS]
    for mode, groups, steps, h, normal in (("cs", cs_groups(fmus[1]), STEPS, STEP_S, cs_run),
                                           ("me", me_groups(fmus[1]), 200, ME_STEP_S, me_run)):
        res = run_hidden(hosts["fmu3_host"], folders,
                         lambda exe: fmu3_command(exe, mode, groups, steps, h),  # noqa: B023
                         tmp_path_factory.mktemp(f"hidden {mode}"))
        for i in range(len(MODELS)):
            assert lines(res.stdout, "out", i) == lines(normal.stdout, "out", i)[:steps + 1]
