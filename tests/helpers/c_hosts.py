"""What the tests of the plain C hosts share (tests/c_host/: fmu_host.c for Co-Simulation,
me_host.c for Model Exchange, conformance_host.c): compiling one, an FMU unzipped for them,
and the runtime's record an FMU carries."""
from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path
from typing import Callable

import pytest

from cruisefmu.fmu_build.build import RECORD_NAME

from .hidden_python import no_python_available, run_without_python

C_HOST = Path(__file__).resolve().parents[1] / "c_host"


def compile_c(source: str, dest: Path) -> Path:
    """tests/c_host/<source> compiled into dest, warnings as errors."""
    res = subprocess.run(["gcc", "-std=c11", "-Wall", "-Wextra", "-Werror", "-O1", "-o", str(dest),
                          str(C_HOST / source), "-ldl", "-lpthread"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return dest


def unzip(fmu: Path, folder: Path) -> Path:
    """The FMU extracted into folder, its binaries and carried extension modules executable."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    for so in [*folder.glob("binaries/*/*"), *folder.glob("resources/python/**/*.so*")]:
        so.chmod(0o755)
    return folder


def record(folder: Path) -> dict[str, list[str]]:
    """resources/cruisefmu_python.txt of an unzipped FMU: key -> its values."""
    out: dict[str, list[str]] = {}
    for line in (folder / "resources" / RECORD_NAME).read_text().splitlines():
        if line and not line.startswith("#"):
            key, _, value = line.partition(" ")
            out.setdefault(key, []).append(value)
    return out


def run_hidden(host: Path, folders: list[Path], command: Callable[[Path], list[str]],
               work: Path) -> subprocess.CompletedProcess:
    """``command(host)`` with every Python of the machine hidden (skipped where that cannot
    be done), the host copied into ``work`` (outside every covered folder) and the build's
    paths for the FMUs' ``needs`` left visible; it must exit 0 with no error logged."""
    why = no_python_available()
    if why:
        pytest.skip(why)
    keep = sorted({p for folder in folders for p in record(folder).get("extra", [])})
    exe = Path(shutil.copy(host, work / host.name))
    res = run_without_python(command(exe), keep, work)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "log 3" not in res.stdout and "log 4" not in res.stdout, res.stdout[-3000:]
    return res


def fmpy_initialized(instance, md, sets: dict) -> dict:
    """An fmpy FMU2Slave or FMU2Model instantiated and initialized (start time 0) with the
    start values ``sets`` (name -> value); the model description's value references."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    instance.instantiate()
    instance.setupExperiment(startTime=0.0)
    instance.enterInitializationMode()
    instance.setReal([vr[k] for k in sets], list(sets.values()))
    instance.exitInitializationMode()
    return vr
