"""What the tests of the plain C hosts share (tests/c_host/: fmu_host.c for Co-Simulation,
me_host.c for Model Exchange, conformance_host.c): compiling one, an FMU unzipped for them,
and the runtime's record an FMU carries."""
from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

from cruisefmu.fmu_build.build import RECORD_NAME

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
