"""The FMUs as Model Exchange in a host that is not Python: tests/c_host/me_host.c, a plain C
FMI 2.0 Model Exchange host (explicit Euler with state, time and step events, every status
checked), run as a separate process with an empty environment (``env -i PATH=/usr/bin:/bin``)
from a temporary working directory, and again with every Python installation of the machine
hidden (``unshare -m``; root only), as tests/test_c_host.py runs Co-Simulation. The same
algorithm through fmpy's FMU2Model in this process gives the same numbers bit for bit."""
from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Model, fmi2Real

from cruisefmu_components.slaves.airframe import Airframe
from helpers.c_hosts import compile_c, fmpy_initialized, run_hidden, unzip
from helpers.hidden_python import CLEAN_ENV

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")

MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
STEP_S, STEPS = 1e-3, 2000  # 2 s of explicit Euler
ENGINE = ({"throttle_start_norm": 0.4, "throttle_norm": 0.7, "airspeed_mps": 50.0,
           "altitude_m": 2000.0}, [(1.0, "throttle_norm", 1.5)])
RUNS = {  # model -> (start values, [(time, input, value)]: inputs changed at time events)
    "EngineSimple": ENGINE, "EngineComplex": ENGINE,
    "Airframe": ({"thrust_N": 40.0, "elevator_cmd_rad": -0.02}, [(0.5, "elevator_cmd_rad", 0.6)]),
    "Autopilot": ({"airspeed_mps": 52.0, "theta_rad": 0.05, "flight_path_rad": 0.01,
                   "airspeed_ref_mps": 54.0}, [(1.0, "airspeed_ref_mps", 70.0)]),
}
DIVE = {"altitude_start_m": 5.0, "theta_start_rad": -0.1}   # 5 m up, 5.4 m/s down


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_c("me_host.c", tmp_path_factory.mktemp("me_host") / "me_host")


@pytest.fixture(scope="module")
def fmus(fmu_dir, tmp_path_factory):
    """model -> (unzip folder, model description); the folders' names hold a space."""
    root = tmp_path_factory.mktemp("me host fmus")
    return {m: (unzip(fmu_dir / f"{m}.fmu", root / f"{m} unzipped"),
                read_model_description(str(fmu_dir / f"{m}.fmu"))) for m in MODELS}


def fmu_args(folder: Path, md, sets: dict, events: list, gets) -> list[str]:
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return ([str(folder), md.modelExchange.modelIdentifier, md.guid,
             str(md.numberOfContinuousStates), str(md.numberOfEventIndicators)]
            + [f"{vr[k]}={v!r}" for k, v in sets.items()]
            + [f"@{t!r}:{vr[k]}={v!r}" for t, k, v in events] + [f"?{vr[k]}" for k in gets])


def outputs_of(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.causality == "output"]


def command(host, groups: list[list[str]], steps: int = STEPS, h: float = STEP_S) -> list[str]:
    args = [str(host), str(steps), repr(h)]
    for i, group in enumerate(groups):
        args += (["--"] if i else []) + group
    return args


def all_four(fmus) -> list[list[str]]:
    return [fmu_args(*fmus[m], *RUNS[m], outputs_of(fmus[m][1])) for m in MODELS]


def lines(stdout: str, kind: str, index: int) -> list[list[float]]:
    """The 'out' or 'event' lines of one FMU, their numbers after the FMU's index."""
    rows = []
    for line in stdout.splitlines():
        words = line.split()
        if words[:2] == [kind, str(index)]:
            rows.append([float(w) if w[0].isdigit() or w[0] == "-" else w for w in words[2:]])
    return rows


def fmpy_euler(folder: Path, md, sets: dict, events: list, steps: int = STEPS,
               h: float = STEP_S) -> tuple[list, list]:
    """me_host.c's algorithm through fmpy in this process: (out rows, event rows)."""
    nx, nz = md.numberOfContinuousStates, md.numberOfEventIndicators
    s = FMU2Model(guid=md.guid, unzipDirectory=str(folder),
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName="fmpy")
    vr = fmpy_initialized(s, md, sets)
    gets = [vr[n] for n in outputs_of(md)]

    def iterate():
        needed, terminate = True, False
        while needed and not terminate:
            needed, terminate, _, _, _, _ = s.newDiscreteStates()
        return terminate

    assert not iterate()
    s.enterContinuousTimeMode()
    x, dx, z, z_prev = ((fmi2Real * n)() for n in (nx, nx, nz, nz))
    s.getContinuousStates(x, nx)
    s.getEventIndicators(z_prev, nz)
    rows, found, pending = [[0, 0.0, *s.getReal(gets)]], [], list(events)
    for k in range(1, steps + 1):
        t = k * h
        s.getDerivatives(dx, nx)
        for i in range(nx):
            x[i] += h * dx[i]
        s.setTime(t)
        s.setContinuousStates(x, nx)
        s.getEventIndicators(z, nz)
        crossed = [i for i in range(nz) if (z_prev[i] <= 0.0 < z[i]) or (z[i] <= 0.0 < z_prev[i])]
        step_event, terminate = s.completedIntegratorStep()
        assert not terminate
        due = [e for e in pending if e[0] <= t + 0.5 * h]
        if crossed or due or step_event:
            found.append([k, t, "state" if crossed else "time" if due else "step", *crossed])
            s.enterEventMode()
            for _, name, value in due:
                s.setReal([vr[name]], [value])
                pending.remove((_, name, value))
            assert not iterate()
            s.enterContinuousTimeMode()
            s.getEventIndicators(z_prev, nz)
        else:
            z_prev[:] = z[:]
        rows.append([k, t, *s.getReal(gets)])
    s.terminate()
    s.freeInstance()
    return rows, found


@pytest.fixture(scope="module")
def normal_run(host, fmus, tmp_path_factory):
    res = subprocess.run(command(host, all_four(fmus)), capture_output=True, text=True,
                         timeout=300, cwd=tmp_path_factory.mktemp("me run"), env=CLEAN_ENV)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr
    return res


def test_each_fmu_runs_as_model_exchange_in_a_plain_c_host_and_equals_fmpy_bit_for_bit(
        normal_run, fmus):
    out = normal_run.stdout
    assert "log 3" not in out and "log 4" not in out and "status " not in out, out[-3000:]
    for i, model in enumerate(MODELS):
        rows, events = fmpy_euler(*fmus[model], *RUNS[model])
        got = lines(out, "out", i)
        assert len(got) == STEPS + 1
        assert [[int(r[0]), *r[1:]] for r in got] == rows, model
        assert [[int(e[0]), e[1], e[2], *map(int, e[3:])] for e in lines(out, "event", i)] \
            == events, model


def test_a_saturating_throttle_step_gives_its_events_where_the_closed_form_puts_them(normal_run):
    """Start 0.4, command 0.7: slewing at 2 /s until (0.7 - x) / 0.1 s = 2 /s, x = 0.5 at
    t = 0.05 s; the step to 1.5 at t = 1 s (a time event) holds the target at 1: slewing
    again until x = 0.8, from x(1 s) = 0.7 - 0.2 exp(-0.95 / 0.1) at 1 s + (0.8 - x(1 s)) / 2.
    Explicit Euler finds each at the first step past it."""
    events = lines(normal_run.stdout, "event", 0)
    rate_max = 2   # the indicator throttle_rate_max
    again = 1.0 + (0.8 - (0.7 - 0.2 * math.exp(-0.95 / 0.1))) / 2.0
    assert [e[2:] for e in events] == [["state", rate_max], ["time"], ["state", rate_max]]
    for event, when in zip(events, (0.05, 1.0, again)):
        assert when - 1e-9 <= event[1] < when + 2 * STEP_S, (event, when)


def test_ground_contact_ends_the_model_exchange_run_at_the_cosimulation_fmus_time(
        host, fmus, tmp_path):
    folder, md = fmus["Airframe"]
    res = subprocess.run(command(host, [fmu_args(folder, md, {**DIVE, "thrust_N": 100.0,
                                                              "elevator_cmd_rad": -0.05}, [],
                                                 ["altitude_m"])]),
                         capture_output=True, text=True, timeout=120, cwd=tmp_path, env=CLEAN_ENV)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    (ended,) = [line.split() for line in res.stdout.splitlines() if line.startswith("terminated")]
    (message,) = [line for line in res.stdout.splitlines() if " logEvents ground contact" in line]
    cs = Airframe(instance_name="cs")                 # the same dive as Co-Simulation
    cs.setup_experiment(0.0, None, None)
    cs.enter_initialization_mode()
    cs.set_real([next(vr for vr, v in cs.vars.items() if v.name == n) for n in
                 (*DIVE, "thrust_N", "elevator_cmd_rad")], [*DIVE.values(), 100.0, -0.05])
    cs.exit_initialization_mode()
    t = 0.0
    while cs.do_step(t, 0.01):
        t += 0.01
    contact = float(cs._terminated_message.split("t=")[1].split(" ")[0])
    assert 0.5 < contact < 1.5
    assert float(ended[3]) == pytest.approx(contact, abs=5e-3)     # Euler at 1 ms against RK4
    assert f"ground contact at t={float(ended[3]):.6g} s" in message


def test_every_fmu_runs_as_model_exchange_with_no_python_installation_visible_bit_for_bit(
        host, fmus, normal_run, tmp_path_factory):
    res = run_hidden(host, [fmus[m][0] for m in MODELS], lambda exe: command(exe, all_four(fmus)),
                     tmp_path_factory.mktemp("me hidden"))
    assert res.stdout == normal_run.stdout
