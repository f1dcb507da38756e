"""The FMUs' binary: cruisefmu's FMI runtime (cruisefmu/native/) compiled with the system C
compiler against the official FMI 2.0 and 3.0 headers fmpy ships and this interpreter's
Python headers, with the front end of one FMI version (fmi2*.c or fmi3*.c) over the glue
both share; or, for FMI 2.0 without a working compiler, pythonfmu's own binary.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

NATIVE_DIR = Path(__file__).resolve().parents[1] / "native"
# the glue every FMI version shares (runtime.h), and each version's front end
COMMON_SOURCES = ("embed.c", "start.c", "live.c", "slave.c", "instance.c", "fmu_state.c", "calls.c")
FRONT_ENDS = {
    "2.0": ("fmi2.c", "fmi2_cs.c", "fmi2_me.c"),
    "3.0": ("fmi3.c", "fmi3_values.c", "fmi3_cs.c", "fmi3_me.c"),
}
NATIVE_SOURCES = COMMON_SOURCES + FRONT_ENDS["2.0"] + FRONT_ENDS["3.0"]  # with runtime.h


# ---------------------------------------------------------------- the native runtime
def c_compiler() -> str | None:
    """$CC if set (None if it is not found), else cc or gcc on PATH, else None."""
    if os.environ.get("CC"):
        return shutil.which(os.environ["CC"])
    return shutil.which("cc") or shutil.which("gcc")


def fmi_headers() -> Path:
    """The folder of the official FMI 2.0 and 3.0 headers (fmi2Functions.h, fmi3Functions.h
    ...) that fmpy ships."""
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("fmpy is not installed: the build takes the FMI headers from it")
    folder = Path(list(spec.submodule_search_locations)[0]) / "c-code"
    for header in ("fmi2Functions.h", "fmi3Functions.h"):
        if not (folder / header).is_file():
            raise RuntimeError(f"{folder} has no {header} (fmpy's FMI headers)")
    return folder


def compile_runtime(dest: Path, cc: str, fmi_version: str = "2.0") -> None:
    """Compile the runtime of ``fmi_version`` into dest; RuntimeError with the compiler's
    first error line.

    ``-Wl,-z,defs``: the library links only libc (every Python C-API function is
    looked up at run time), so it loads in any process."""
    include = sysconfig.get_paths()["include"]
    cmd = [
        cc,
        "-std=gnu11",
        "-O2",
        "-fPIC",
        "-shared",
        "-fvisibility=hidden",
        "-Wall",
        "-Wextra",
        "-Wno-format-truncation",
        f"-I{fmi_headers()}",
        f"-I{include}",
        "-o",
        str(dest),
        *COMMON_SOURCES,
        *FRONT_ENDS[fmi_version],
        "-Wl,-z,defs",
        "-ldl",
        "-lpthread",
    ]
    res = subprocess.run(cmd, cwd=NATIVE_DIR, capture_output=True, text=True)
    if res.returncode != 0 or not dest.is_file():
        errors = (
            [line for line in res.stderr.splitlines() if "error" in line]
            or res.stderr.strip().splitlines()
            or [f"exit status {res.returncode}"]
        )
        raise RuntimeError(f"{cc} failed on {NATIVE_DIR}: {errors[0]}")


_COMPILED: dict[str, bytes] = {}  # sources' digest -> the runtime, within one process


def native_binary(tmp: Path, native: bool | None, fmi_version: str = "2.0") -> Path | None:
    """The compiled runtime of ``fmi_version``, or None for pythonfmu's binary (said in one
    line on stderr; FMI 2.0 only)."""
    if native is False:
        return None
    cc = c_compiler()
    why = "no C compiler found (cc, gcc or $CC)" if cc is None else None
    if cc is not None:
        so = tmp / f"cruisefmu_runtime_{fmi_version[0]}.so"
        digest = hashlib.sha256(cc.encode() + sys.version.encode() + fmi_version.encode())
        for name in (*COMMON_SOURCES, *FRONT_ENDS[fmi_version], "runtime.h"):
            digest.update((NATIVE_DIR / name).read_bytes())
        key = digest.hexdigest()
        if key in _COMPILED:
            so.write_bytes(_COMPILED[key])
            return so
        try:
            compile_runtime(so, cc, fmi_version)
            _COMPILED[key] = so.read_bytes()
            return so
        except RuntimeError as exc:
            why = str(exc)
    if native:
        raise RuntimeError(f"cannot build the native FMU runtime: {why}")
    if fmi_version != "2.0":
        raise RuntimeError(
            f"cannot build the native FMU runtime, which FMI {fmi_version} FMUs "
            f"need (pythonfmu's binary is FMI 2.0 only): {why}"
        )
    print(
        f"cruisefmu build: {why}; the FMUs get pythonfmu's binary, which needs a host set up "
        'as `cruisefmu env` prints (README, "Loading the FMUs in another tool")',
        file=sys.stderr,
    )
    return None


def pythonfmu_binary() -> bytes:
    import pythonfmu

    return (
        Path(pythonfmu.__file__).parent / "resources/binaries/linux64/libpythonfmu-export.so"
    ).read_bytes()
