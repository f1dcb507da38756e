"""What the conformance tests of both interfaces share (tests/test_conformance.py for
Co-Simulation, tests/test_conformance_me.py for Model Exchange): the FMU as the cases see it
(``Model``), the C host's output parsed into ``Event``s, the host compiled, a case run in it
alone with an empty environment, fmpy's logger, and the checks of a refused or clean call."""
from __future__ import annotations

import math
import subprocess
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException, calloc, free
from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.fmi3 import fmi3LogMessageCallback

from .c_hosts import compile_c
from .hidden_python import CLEAN_ENV

OK, DISCARD, ERROR = 0, 2, 3


@dataclass
class Model:
    """What the cases need of one FMU's modelDescription.xml."""
    name: str
    folder: Path
    guid: str
    vr: dict
    starts: dict          # name -> the start attribute's text
    ranges: dict          # parameter -> (min text or None, max text or None)
    inputs: list
    outputs: list
    fixed: list
    tunable: list
    units: dict = field(default_factory=dict)


def load_model(name: str, fmu: Path, folder: Path) -> Model:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    for so in folder.glob("binaries/*/*"):
        so.chmod(0o755)
    md = read_model_description(str(fmu))
    import xml.etree.ElementTree as ET
    root = ET.parse(folder / "modelDescription.xml").getroot()
    starts, ranges, units = {}, {}, {}
    for sv in root.find("ModelVariables"):  # FMI 2.0 ScalarVariable/Real, FMI 3.0 Float64
        real = sv.find("Real") if sv.tag == "ScalarVariable" else sv
        if real.get("start") is not None:
            starts[sv.get("name")] = real.get("start")
        if sv.get("causality") == "parameter":
            ranges[sv.get("name")] = (real.get("min"), real.get("max"))
        units[sv.get("name")] = real.get("unit")
    by = {v.name: v for v in md.modelVariables}
    return Model(name, folder, md.guid, {n: v.valueReference for n, v in by.items()}, starts, ranges,
                 [n for n, v in by.items() if v.causality == "input"],
                 [n for n, v in by.items() if v.causality == "output"],
                 [n for n, v in by.items() if v.causality == "parameter" and v.variability == "fixed"],
                 [n for n, v in by.items() if v.causality == "parameter" and v.variability == "tunable"],
                 units)



@dataclass
class Event:
    call: str
    status: object          # int, or "ok"/"null"/"done" for instantiate and free
    values: list | None
    logs: list              # (status, category, message) logged during the call


def parse(stdout: str) -> dict[str, list[Event]]:
    cases: dict[str, list[Event]] = {}
    current, logs = None, []
    for line in stdout.splitlines():
        if line.startswith("case "):
            current = cases.setdefault(line[5:], [])
        elif line.startswith("log "):
            status, category, message = line[4:].split(" ", 2)
            logs.append((int(status), category, message))
        elif line.startswith("= "):
            call, status = line[2:].split(" ")
            current.append(Event(call, int(status) if status.lstrip("-").isdigit() else status,
                                 None, logs))
            logs = []
        elif line.startswith("values"):
            current[-1].values = [float(x) for x in line.split()[1:]]
    return cases



def compile_host(exe: Path, source: str = "conformance_host.c") -> Path:
    """tests/c_host/conformance_host.c (or conformance3_host.c) compiled into exe."""
    return compile_c(source, exe)


def run_scripts(host: Path, models: dict, script_of, tmp_path_factory) -> dict:
    """Each model's script (``script_of(model)``) in its own C host process, the four at once,
    each with an empty environment in an empty working directory, which must stay empty:
    model -> case -> [Event]."""
    procs = {}
    for name, m in models.items():
        cwd = tmp_path_factory.mktemp(f"cwd_{name}")
        proc = subprocess.Popen([str(host), str(m.folder), name, m.guid], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd,
                                env=CLEAN_ENV)
        procs[name] = (proc, cwd)
    out = {}
    for name, (proc, cwd) in procs.items():
        stdout, stderr = proc.communicate(script_of(models[name]), timeout=300)
        assert proc.returncode == 0, f"{name}: exit {proc.returncode}\n{stderr}\n{stdout[-2000:]}"
        assert list(cwd.iterdir()) == []   # nothing written to the working directory
        out[name] = parse(stdout)
    return out


def run_case(host: Path, m: Model, name: str, lines: list[str], cwd: Path) -> list:
    """One case of script lines in the C host, alone (empty environment): its events. The
    host must reach the script's end."""
    script = "\n".join([f"case {name}", *lines]) + "\n"
    res = subprocess.run([str(host), str(m.folder), m.name, m.guid], input=script,
                         capture_output=True, text=True, env=CLEAN_ENV, cwd=cwd, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    return parse(res.stdout)[name]


# fmpy's callbacks: every message of an instance into LOG (status, category, message)
LOG: list = []
LOGGER = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: LOG.append(
    (int(status), (cat or b"").decode(), (msg or b"").decode())))
LOGGER3 = fmi3LogMessageCallback(lambda env, status, cat, msg: LOG.append(
    (int(status), (cat or b"").decode(), (msg or b"").decode())))  # FMI 3.0's
CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = LOGGER
CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)


def errors(event: Event) -> list[str]:
    return [msg for status, _, msg in event.logs if status == ERROR]


def refused(event: Event, *texts: str) -> str:
    """The one error message of a call that returned fmi2Error; it holds every text."""
    assert event.status == ERROR, event
    found = errors(event)
    assert len(found) == 1, event
    for text in texts:
        assert text in found[0], (text, found[0])
    assert "\n" not in found[0] and "Traceback" not in found[0]
    return found[0]


def clean(event: Event):
    assert event.status in (OK, "ok", "done"), event
    assert not errors(event), event


def play(script: str, calls: dict, instantiate, release,
         version: str = "fmi2") -> dict[str, list[Event]]:
    """A conformance script through fmpy, in this process: case -> [Event], as ``parse``
    gives them for the C host. ``calls``: command -> f(args) giving (call name, function) or
    a list of them (one command, several FMI calls); a function's list result is the values,
    FMICallException its status. ``instantiate(command)`` (False: it returned NULL) and
    ``release()`` do the instantiate* and free commands, whose events are named
    ``<version>Instantiate`` and ``<version>FreeInstance``."""
    cases: dict[str, list[Event]] = {}
    current = None
    for line in script.splitlines():
        cmd, *args = line.split()
        if cmd == "case":
            current = cases.setdefault(args[0], [])
            continue
        del LOG[:]
        if cmd.startswith("instantiate"):
            made = instantiate(cmd)
            current.append(Event(f"{version}Instantiate", "null" if made is False else "ok",
                                 None, list(LOG)))
            continue
        if cmd == "free":
            release()
            current.append(Event(f"{version}FreeInstance", "done", None, list(LOG)))
            continue
        steps = calls[cmd](args)
        for call, fn in [steps] if isinstance(steps, tuple) else steps:
            try:
                result, status = fn(), OK
            except FMICallException as exc:
                result, status = None, exc.status
            values = result if isinstance(result, list) else None
            current.append(Event(call, status, [float(v) for v in values] if values else values,
                                 list(LOG)))
            del LOG[:]
    return cases


def assert_same_events(c: dict, py: dict) -> None:
    """The C host's and fmpy's events of one FMU: the same calls, statuses, error messages
    and values, case by case."""
    assert list(c) == list(py)
    for case in c:
        assert [(e.call, e.status) for e in c[case]] == [(e.call, e.status) for e in py[case]], case
        for a, b in zip(c[case], py[case]):
            assert errors(a) == errors(b), (case, a.call)
            if a.values is not None and b.values is not None:
                assert a.values == b.values or all(
                    (x == y) or (math.isnan(x) and math.isnan(y)) for x, y in zip(a.values, b.values))


def script(cases: dict, m) -> str:
    """The conformance script of one FMU: every case (name -> f(m) -> lines) with lines."""
    lines = []
    for name, build in cases.items():
        body = build(m)
        if body:
            lines += [f"case {name}", *body]
    return "\n".join(lines) + "\n"
