"""``cruisefmu build``: the four FMUs from the sources in components/.

Isolation: pythonfmu imports the slave module by name and keeps it in
sys.modules, and puts each FMU's resources folder first on sys.path. So the
model code is bundled as a package named ``cruisefmu_bundle_<hash>`` (hash of
every bundled file) and the slave module as ``<slave>_<hash>``: an FMU always
runs its own code, FMUs of different code versions coexist in one process,
and an installed ``components`` package is never picked up. The zip is
rewritten with fixed timestamps, so builds are identical apart from
``generationDateAndTime``.

Binary: the FMUs' linux64 library is cruisefmu's own FMI 2.0 runtime
(cruisefmu/native/cruisefmu_runtime.c), compiled here with the system C
compiler against this interpreter's headers. It loads the libpython recorded
in ``resources/cruisefmu_python.txt`` (with the home and search path that find
this environment's numpy and scipy) or uses the Python already running in the
host, so any FMI host loads the FMU with no environment settings
(``needsExecutionTool="false"``). Without a working C compiler the build says
so in one line and ships pythonfmu's binary instead (the host must then be set
up as ``cruisefmu env`` prints; ``needsExecutionTool="true"``).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

import components

COMPONENTS_DIR = Path(components.__file__).parent
NATIVE_SOURCE = Path(__file__).with_name("native") / "cruisefmu_runtime.c"
RECORD_NAME = "cruisefmu_python.txt"  # in resources/: what the runtime needs (see the C source)


@dataclass(frozen=True)
class FmuSpec:
    model: str        # modelIdentifier and class name
    module: str       # module in components/slaves


FMUS = (FmuSpec("EngineSimple", "engine_simple"), FmuSpec("EngineComplex", "engine_complex"),
        FmuSpec("Airframe", "airframe"), FmuSpec("Autopilot", "autopilot"))
FIXED_DATE = (2020, 1, 1, 0, 0, 0)


def _bundled_files(components_dir: Path = COMPONENTS_DIR) -> list[Path]:
    return sorted(p for p in components_dir.rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts and p.suffix in (".py", ".csv", ".json"))


def code_hash(components_dir: Path | str | None = None) -> str:
    """12 hex digits of SHA-256 over the bundled files' paths (relative to the
    components folder, so a copy hashes the same) and contents."""
    root = Path(components_dir) if components_dir is not None else COMPONENTS_DIR
    h = hashlib.sha256()
    for path in _bundled_files(root):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:12]


def _stage(stage: Path, bundle: str, components_dir: Path = COMPONENTS_DIR) -> Path:
    target = stage / bundle
    for path in _bundled_files(components_dir):
        dest = target / path.relative_to(components_dir)
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, dest)
    return target


# ---------------------------------------------------------------- the native runtime
def c_compiler() -> str | None:
    """$CC if set (None if it is not found), else cc or gcc on PATH, else None."""
    if os.environ.get("CC"):
        return shutil.which(os.environ["CC"])
    return shutil.which("cc") or shutil.which("gcc")


def compile_runtime(dest: Path, cc: str) -> None:
    """Compile the runtime into dest; RuntimeError with the compiler's first error line.

    ``-Wl,-z,defs``: the library links only libc (every Python C-API function is
    looked up at run time), so it loads in any process."""
    include = sysconfig.get_paths()["include"]
    cmd = [cc, "-std=gnu11", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra",
           "-Wno-format-truncation", f"-I{include}", "-o", str(dest), NATIVE_SOURCE.name,
           "-Wl,-z,defs", "-ldl", "-lpthread"]
    res = subprocess.run(cmd, cwd=NATIVE_SOURCE.parent, capture_output=True, text=True)
    if res.returncode != 0 or not dest.is_file():
        errors = [line for line in res.stderr.splitlines() if "error" in line] or \
            res.stderr.strip().splitlines() or [f"exit status {res.returncode}"]
        raise RuntimeError(f"{cc} failed on {NATIVE_SOURCE}: {errors[0]}")


def _package_dir(name: str) -> str | None:
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        return None
    return str(Path(list(spec.submodule_search_locations)[0]).parent)


def python_record() -> dict[str, list[str]]:
    """What the runtime needs to start this interpreter in a host that is not
    Python: key -> values (``stdlib`` and ``site`` in search order)."""
    paths = sysconfig.get_paths()
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    soname = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    stdlib = [paths["stdlib"]]  # the extension modules of the standard library next:
    stdlib += [p for p in sys.path if os.path.basename(p) == "lib-dynload" and os.path.isdir(p)][:1]
    site = []
    for p in (paths["purelib"], paths["platlib"], _package_dir("numpy"), _package_dir("scipy")):
        if p and os.path.isdir(p) and p not in site:
            site.append(p)
    record = {"version": [f"{sys.version_info[0]}.{sys.version_info[1]}"],
              "libpython": [os.path.join(libdir, soname)], "home": [sys.base_prefix],
              "stdlib": stdlib, "site": site}
    for key, values in record.items():
        for v in values:
            if "\n" in v or "\r" in v:
                raise RuntimeError(f"{key} path {v!r} holds a line break: it cannot be recorded")
    return record


def _record_text(module: str, cls: str, guid: str) -> bytes:
    lines = ["# cruisefmu runtime: the Python this FMU was built with (see cruisefmu/build.py).",
             "# Overrides: CRUISEFMU_LIBPYTHON, PYTHONHOME, PYTHONPATH (README)."]
    record = {**python_record(), "module": [module], "class": [cls], "guid": [guid]}
    lines += [f"{key} {value}" for key, values in record.items() for value in values]
    return ("\n".join(lines) + "\n").encode()


def _native_binary(tmp: Path, native: bool | None) -> Path | None:
    """The compiled runtime, or None for pythonfmu's binary (said in one line on stderr)."""
    if native is False:
        return None
    cc = c_compiler()
    why = "no C compiler found (cc, gcc or $CC)" if cc is None else None
    if cc is not None:
        so = tmp / "cruisefmu_runtime.so"
        try:
            compile_runtime(so, cc)
            return so
        except RuntimeError as exc:
            why = str(exc)
    if native:
        raise RuntimeError(f"cannot build the native FMU runtime: {why}")
    print(f"cruisefmu build: {why}; the FMUs get pythonfmu's binary, which needs a host set up "
          "as `cruisefmu env` prints (README, \"Loading the FMUs in another tool\")",
          file=sys.stderr)
    return None


# ---------------------------------------------------------------- pythonfmu's binary
# Workarounds needed only with pythonfmu's binary (the fallback without a C compiler).
# pythonfmu 0.7's findClass re-executes this file in the module's namespace at
# every fmi2Instantiate (with a separate locals dict) and then calls Py_DECREF
# on the borrowed module dict: one reference lost per instance, until the dict
# is freed and the next instantiation fails or crashes. The lines below give
# back exactly that reference on each re-execution (not on the import itself).
# It must be a bare reference count, not a stored reference: a stored one (e.g.
# the dict appended to a list in itself) keeps the count short by one per
# instance and the dict is freed too early, and then released again, when the
# interpreter is finalized.
REFCOUNT_PIN = ('if locals() is not globals():  # re-executed by pythonfmu, see cruisefmu.build\n'
                '    import ctypes\n'
                '    ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))')

# In a host that is not Python (a C/C++ FMI tool) pythonfmu starts the
# interpreter itself and finalizes it from a C++ static destructor at process
# exit, after the C++ statics of scipy's _uarray extension are destroyed; the
# module's free function then corrupts the heap (an intermittent SIGSEGV as the
# host exits). Keeping that module alive (one extra reference) skips its free.
EXIT_PIN = ('if locals() is globals():  # first import, see cruisefmu.build.EXIT_PIN\n'
            '    import ctypes as _ctypes, sys as _sys\n'
            '    for _name in ("scipy._lib._uarray._uarray",):\n'
            '        if _name in _sys.modules:\n'
            '            _ctypes.pythonapi.Py_IncRef(_ctypes.py_object(_sys.modules[_name]))')


def _loader_source(spec: FmuSpec, bundle: str, pins: bool = False) -> str:
    """The slave module: imports the whole bundle at once (code and data then
    live in memory, so a later FMU of the same build needs no files), and
    exposes only this FMU's class. ``pins``: the workarounds for pythonfmu's binary."""
    others = "".join(f"import {bundle}.slaves.{s.module}  # noqa: F401\n" for s in FMUS)
    return (f'"""{spec.model} FMU entry point generated by cruisefmu build.\n\n'
            f'Loads the model code bundled in this FMU as package {bundle}."""\n'
            f"{others}from {bundle}.slaves.{spec.module} import {spec.model}  # noqa: F401\n"
            + (f"\n{REFCOUNT_PIN}\n{EXIT_PIN}\n" if pins else ""))


def _normalize(raw: Path, dest: Path, native: Path | None = None, spec: FmuSpec | None = None,
               module: str = "") -> None:
    """Rewrite the zip sorted, with fixed timestamps and permissions; with
    ``native``, its binary replaces pythonfmu's (linux64 only) and the record
    of this Python is added."""
    with zipfile.ZipFile(raw) as src:
        entries = dict((info.filename, src.read(info)) for info in src.infolist()
                       if not info.is_dir())
    if native is not None:
        entries = {n: d for n, d in entries.items() if not n.startswith("binaries/")}
        entries[f"binaries/linux64/{spec.model}.so"] = native.read_bytes()
        guid = ET.fromstring(entries["modelDescription.xml"]).get("guid")
        entries[f"resources/{RECORD_NAME}"] = _record_text(module, spec.model, guid)
    entries = sorted(entries.items())
    tmp = dest.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as out:
        for name, data in entries:
            info = zipfile.ZipInfo(name, FIXED_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.startswith("binaries/") else 0o644) << 16
            out.writestr(info, data)
    tmp.replace(dest)


def _forget(prefixes: tuple[str, ...], paths: list[str]) -> None:
    """Drop build-time imports so a later load runs the FMU's own copy."""
    for name in list(sys.modules):
        if name.startswith(prefixes):
            del sys.modules[name]
    for p in paths:
        while p in sys.path:
            sys.path.remove(p)


def build(out_dir: Path | str = "fmus", only: tuple[str, ...] = (),
          components_dir: Path | str | None = None, native: bool | None = None) -> list[Path]:
    """Build the FMUs (all, or those named in ``only``) into out_dir; return their paths.

    ``components_dir`` is the model package to bundle (default: the installed
    ``components``); another version of it, e.g. a modified copy, gives FMUs
    with their own bundle name and GUIDs. ``native``: None uses the C runtime
    when it compiles (else pythonfmu's binary, said on stderr), True requires
    it (RuntimeError otherwise), False takes pythonfmu's binary."""
    from pythonfmu import FmuBuilder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    root = Path(components_dir) if components_dir is not None else COMPONENTS_DIR
    digest = code_hash(root)
    bundle = f"cruisefmu_bundle_{digest}"
    written = []
    with tempfile.TemporaryDirectory(prefix="cruisefmu_build_") as tmp:
        stage = Path(tmp) / "stage"
        package = _stage(stage, bundle, root)
        binary = _native_binary(Path(tmp), native)
        for spec in FMUS:
            if only and spec.model not in only:
                continue
            module = f"{spec.module}_{digest}"
            script = stage / f"{module}.py"
            script.write_text(_loader_source(spec, bundle, pins=binary is None))
            raw = Path(tmp) / f"{spec.model}.raw.fmu"
            try:
                FmuBuilder.build_FMU(script, dest=raw, project_files=[package],
                                     needsExecutionTool=binary is None)
            finally:
                _forget((bundle, module), [str(stage)])
            dest = out_dir / f"{spec.model}.fmu"
            _normalize(raw, dest, binary, spec, module)
            written.append(dest)
    return written
