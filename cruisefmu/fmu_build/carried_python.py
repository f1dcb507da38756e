"""What an FMU carries for a host with no Python: the modules the slaves load (found by
running them in a subprocess, ``collect_modules``) and the CPython itself
(``carried_python``: the build interpreter's libpython stripped, the standard-library
modules compiled into a zip of stored entries, the extension modules among them).
"""

from __future__ import annotations

import io
import os
import py_compile
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from dataclasses import dataclass
from pathlib import Path

PYTHON_DIR = "python"  # in resources/: the carried CPython
FIXED_DATE = (2020, 1, 1, 0, 0, 0)  # every zip entry's time: builds are reproducible


# ---------------------------------------------------------------- what the slaves load
# Run in a subprocess of the building interpreter, isolated (-I -S -X utf8, as the
# carried interpreter starts): imports the entry modules and takes one instance of
# each slave, each interface of each FMI version, through the FMI calls (refused ones
# included), then prints every loaded module with its origin.
COLLECTOR = r"""
import sys
sys.path[:0] = STAGE
ENTRIES = ENTRY_LIST


def attempt(s, name, *args):
    try:
        return getattr(s, name)(*args)
    except Exception:
        return None


def co_simulation(s, version):
    vrs = list(s.vars)
    attempt(s, "_get_log_queue")
    attempt(s, "check_call", "fmi2GetStatus" if version == "2.0" else "fmi3GetOutputDerivatives")
    attempt(s, "check_call", "fmi3GetClock")
    if version == "2.0":
        attempt(s, "setup_experiment", 0.0, None, None)
        attempt(s, "enter_initialization_mode")
    else:
        attempt(s, "get_real", vrs + list(attempt(s, "fmi3_variables") or ()))
        attempt(s, "enter_initialization_mode", 0.0, None, None)
    attempt(s, "get_real", [vr for vr in vrs if type(s.vars[vr]).__name__ == "Real"])
    attempt(s, "exit_initialization_mode")
    attempt(s, "do_step" if version == "2.0" else "do_step3", 0.0, 0.01)
    attempt(s, "get_real", vrs)
    for kind in ("integer", "boolean", "string"):
        attempt(s, "get_" + kind, [])
        attempt(s, "set_" + kind, [], [])
    attempt(s, "other_type", "fmi3GetInt32", "Int32", vrs[:1])
    attempt(s, "set_real", vrs[-1:], [0.0])
    state = attempt(s, "_get_fmu_state")
    data = attempt(s, "_fmu_state_to_bytes", state)
    attempt(s, "_set_fmu_state", attempt(s, "_fmu_state_from_bytes", data))
    attempt(s, "do_step" if version == "2.0" else "do_step3", 0.01, 0.01)
    attempt(s, "terminate")
    attempt(s, "do_step", 0.02, 0.01)


def model_exchange(s, version):
    start = ("setup_experiment", 0.0, None, None), ("enter_initialization_mode",)
    if version != "2.0":
        start = (("enter_initialization_mode", 0.0, None, None),)
    for name, *args in (*start, ("exit_initialization_mode",), ("new_discrete_states",),
                        ("enter_continuous_time_mode",), ("set_time", 0.01)):
        attempt(s, name, *args)
    n = len(getattr(s, "states", ()))
    for name in ("get_continuous_states", "get_derivatives", "get_nominals_of_continuous_states"):
        attempt(s, name, n)
    attempt(s, "set_continuous_states", attempt(s, "get_continuous_states", n) or [])
    attempt(s, "get_event_indicators", len(getattr(s, "indicator_names", ())))
    attempt(s, "get_number_of_continuous_states")
    attempt(s, "completed_integrator_step", True)
    attempt(s, "_set_fmu_state", attempt(s, "_fmu_state_from_bytes",
                                         attempt(s, "_fmu_state_to_bytes",
                                                 attempt(s, "_get_fmu_state"))))
    attempt(s, "enter_event_mode")
    attempt(s, "set_time", 0.02)
    attempt(s, "terminate")


for module, cls in ENTRIES:
    slave_cls = getattr(__import__(module), cls)
    for version in ("2.0", "3.0"):  # each interface of each FMI version
        for kind, run in (("coSimulation", co_simulation), ("modelExchange", model_exchange)):
            try:
                s = slave_cls(instance_name="collect", resources=STAGE[0], visible=False,
                              fmu_type=kind, fmi_version=version)
            except Exception:
                continue
            run(s, version)
for name in ("encodings.utf_8", "encodings.aliases", "encodings.latin_1", "encodings.ascii",
             "warnings"):
    __import__(name)
loaded = list(sys.modules.items())
import importlib.machinery
out = []
for name, module in loaded:
    spec = getattr(module, "__spec__", None)
    if spec is not None and spec.name != name:  # a module that put another in its place
        parent = name.rpartition(".")[0]
        path = getattr(sys.modules.get(parent), "__path__", None) if parent else None
        spec = importlib.machinery.PathFinder.find_spec(name, path) or spec
    origin = getattr(spec, "origin", None) or getattr(module, "__file__", None) or ""
    is_package = bool(getattr(spec, "submodule_search_locations", None))
    out.append("%s\t%s\t%d" % (name, origin, is_package))
sys.stdout.write("\n".join(out) + "\n")
"""


@dataclass
class Modules:
    """What the slaves loaded, by where it comes from."""

    stdlib: dict[str, tuple[Path, bool]]  # module -> (source file, is a package)
    extensions: dict[str, Path]  # module -> extension module file (.so)
    needs: list[str]  # top-level packages outside the standard library
    extra_paths: list[str]  # the build's sys.path entries those come from
    order: list[str]  # standard-library modules in the order loaded


def collect_modules(stage: Path, entries: list[tuple[str, str]]) -> Modules:
    """Import the entry modules in a subprocess and list what they loaded."""
    stdlib_dir = Path(sysconfig.get_paths()["stdlib"]).resolve()
    search = [
        p
        for p in sys.path
        if p
        and Path(p).resolve() != Path.cwd().resolve()
        and Path(p).is_dir()
        and not str(Path(p).resolve()).startswith(str(stdlib_dir))
    ]
    code = (
        f"STAGE = [{str(stage)!r}]\nENTRY_LIST = {entries!r}\nEXTRA = {search!r}\n"
        "import sys\nsys.path.extend(EXTRA)\n" + COLLECTOR
    )
    res = subprocess.run(
        [sys.executable, "-I", "-S", "-X", "utf8", "-c", code],
        capture_output=True,
        text=True,
        cwd=stage,
    )
    if res.returncode != 0:
        tail = (res.stderr.strip().splitlines() or [f"exit status {res.returncode}"])[-1]
        raise RuntimeError(f"cannot import the slaves to see what they need: {tail}")
    mods = Modules({}, {}, [], [], [])
    stage_dir = stage.resolve()
    for line in res.stdout.splitlines():
        name, origin, package = line.split("\t")
        if name == "__main__" or origin in ("", "built-in", "frozen") or not os.path.isabs(origin):
            continue
        path = Path(origin).resolve()
        if path.is_relative_to(stage_dir):
            continue
        if path.is_relative_to(stdlib_dir) and "site-packages" not in path.parts:
            if path.suffix == ".py":
                mods.stdlib[name] = (path, package == "1")
                mods.order.append(name)
            elif path.suffix == ".so":
                mods.extensions[name] = path
            continue
        top = name.split(".")[0]
        if top not in mods.needs:
            mods.needs.append(top)
        root = next((p for p in search if path.is_relative_to(Path(p).resolve())), None)
        if root and root not in mods.extra_paths:
            mods.extra_paths.append(root)
    return mods


# ---------------------------------------------------------------- the carried CPython
def _strip(path: Path, dest: Path) -> None:
    """dest = path without symbols not needed at run time (a plain copy without strip)."""
    strip = shutil.which("strip")
    if (
        strip
        and subprocess.run(
            [strip, "--strip-unneeded", "-o", str(dest), str(path)], capture_output=True
        ).returncode
        == 0
    ):
        return
    shutil.copyfile(path, dest)


def libpython_path() -> Path:
    """This interpreter's shared libpython; RuntimeError for a static build."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    name = sysconfig.get_config_var("INSTSONAME") or ""
    path = Path(libdir) / name
    if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not path.is_file():
        raise RuntimeError(
            f"{sys.executable} has no shared libpython ({path or 'INSTSONAME unset'}): "
            "the FMUs carry one; build with a CPython configured --enable-shared"
        )
    return path


def _stdlib_zip(mods: Modules, tmp: Path) -> bytes:
    """The standard-library modules compiled (unchecked-hash .pyc, so the bytes do
    not depend on file times) in a zip of stored entries."""
    stdlib_dir = Path(sysconfig.get_paths()["stdlib"]).resolve()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        for name in sorted(mods.stdlib):
            source, package = mods.stdlib[name]
            rel = source.relative_to(stdlib_dir).with_suffix(".pyc")
            pyc = tmp / "pyc" / rel
            pyc.parent.mkdir(parents=True, exist_ok=True)
            py_compile.compile(
                str(source),
                cfile=str(pyc),
                dfile=str(rel.with_suffix(".py")),
                doraise=True,
                invalidation_mode=py_compile.PycInvalidationMode.UNCHECKED_HASH,
            )
            info = zipfile.ZipInfo(str(rel), FIXED_DATE)
            info.external_attr = 0o644 << 16
            z.writestr(info, pyc.read_bytes())
    return buf.getvalue()


# Extension modules a carried module falls back to when one it loaded cannot be
# loaded on another machine: hashlib's _hashlib needs OpenSSL's libcrypto; without
# it hashlib uses CPython's own hash modules, so they travel with it.
FALLBACKS = {"hashlib": ("_md5", "_sha1", "_sha2", "_sha256", "_sha512", "_sha3", "_blake2")}


def _fallback_extensions(mods: Modules) -> dict[str, Path]:
    dynload = next((p.parent for p in mods.extensions.values()), None)
    out = {}
    for module, names in FALLBACKS.items():
        if module in mods.stdlib and dynload is not None:
            for name in names:
                for so in dynload.glob(f"{name}.*.so"):  # the last one found, as before
                    out[name] = so
    return out


def carried_python(mods: Modules, tmp: Path) -> dict[str, bytes]:
    """name under resources/ -> content of the CPython the FMU carries."""
    ver = f"{sys.version_info[0]}{sys.version_info[1]}"
    lib = libpython_path()
    out = {}
    stripped = tmp / lib.name
    _strip(lib, stripped)
    out[f"{PYTHON_DIR}/{lib.name}"] = stripped.read_bytes()
    out[f"{PYTHON_DIR}/python{ver}.zip"] = _stdlib_zip(mods, tmp)
    for _name, so in sorted({**_fallback_extensions(mods), **mods.extensions}.items()):
        dest = tmp / so.name
        _strip(so, dest)
        out[f"{PYTHON_DIR}/lib-dynload/{so.name}"] = dest.read_bytes()
    return out
