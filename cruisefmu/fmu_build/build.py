"""``cruisefmu build``: the four FMUs from the sources in components/.

What an FMU holds (``resources/``):

* ``cruisefmu_bundle_<hash>/``: the model code (components/, hash of its files).
  pythonfmu imports the slave module by name and keeps it in sys.modules, so
  the name is build-specific: an FMU always runs its own code, FMUs of
  different code versions coexist in one process, and an installed
  ``components`` package is never picked up.
* ``cruisefmu_pythonfmu_<hash>/``: pythonfmu's slave framework (``Fmi2Slave``
  and the modules it needs, not its builder), under a private name as well.
  The entry module maps ``pythonfmu`` to it only while the bundle is imported
  (``_entry_source``): a host without pythonfmu needs none, a host with
  another pythonfmu keeps it.
* ``<slave>_<hash>.py`` (named in ``slavemodule.txt``): the entry module.
* ``python/``: the CPython the FMU carries for hosts with no Python: the
  build interpreter's libpython (stripped), the standard-library modules the
  slaves load, compiled, in a zip with stored entries (read by zipimport, no
  zlib needed), and the extension modules among them (``lib-dynload/``). Which
  modules: ``carried_python.collect_modules`` imports the four slaves in a subprocess and runs
  one instance of each through its FMI calls, then lists what was loaded.
* ``cruisefmu_python.txt``: what the runtime reads (see cruisefmu/native/embed.c).

Binary: the FMUs' library is cruisefmu's FMI runtime (cruisefmu/native/) with the front
end of the FMI version built (``binaries/linux64`` for FMI 2.0, ``binaries/x86_64-linux``
for FMI 3.0), compiled here with the system C compiler against the official FMI headers
that fmpy ships and this interpreter's Python headers; each FMU then offers Co-Simulation
and Model Exchange. Without a working C compiler an FMI 2.0 build says so in one line and
ships pythonfmu's binary instead (the host must then be set up as ``cruisefmu env``
prints; ``needsExecutionTool="true"``; no Python carried; Co-Simulation only: the model
description declares no ModelExchange); an FMI 3.0 build fails (pythonfmu's binary is
FMI 2.0 only).

FMI 3.0 (``fmi_version="3.0"``, ``cruisefmu build --fmi-version 3``, into ``fmus/fmi3``):
the same resources, the model description in FMI 3.0's terms (the slave's ``to_xml3``),
``terminalsAndIcons/terminalsAndIcons.xml`` and ``documentation/`` (``fmi3_files``).

The zip is written with fixed timestamps and sorted entries, and
``generationDateAndTime`` is ``SOURCE_DATE_EPOCH``, else the commit's date in a checkout
without uncommitted changes (``provenance.build_time``), so two builds of one commit are
the same bytes (the same SHA-256 in run.json and the report).
"""

from __future__ import annotations

import hashlib
import importlib.util
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom.minidom import parseString

import cruisefmu_components

from ..cosim.python_host import (
    RECORD_NAME,  # in resources/: what the runtime needs (native/embed.c)
)
from ..provenance import build_time
from ..version import __version__
from .carried_python import (
    FIXED_DATE,
    PYTHON_DIR,
    Modules,
    carried_python,
    collect_modules,
    libpython_path,
)
from .entry_module import BYTECODE, PRIVATE_IMPORT, compiled_bundle
from .fmi3_files import fmi3_files
from .native import native_binary, pythonfmu_binary

COMPONENTS_DIR = Path(cruisefmu_components.__file__).parent
FMI_VERSIONS = ("2.0", "3.0")
OUT_DIRS = {"2.0": "fmus", "3.0": "fmus/fmi3"}  # each version's default folder
PLATFORMS = {"2.0": "linux64", "3.0": "x86_64-linux"}  # the binaries' folder (platform tuple)
FRAMEWORK_MODULES = (
    "_version",
    "enums",
    "logmsg",
    "default_experiment",
    "variables",
    "fmi2slave",
)  # pythonfmu's modules a slave needs at run time


@dataclass(frozen=True)
class FmuSpec:
    model: str  # modelIdentifier and class name
    module: str  # module in components/slaves


FMUS = (
    FmuSpec("EngineSimple", "engine_simple"),
    FmuSpec("EngineComplex", "engine_complex"),
    FmuSpec("Airframe", "airframe"),
    FmuSpec("Autopilot", "autopilot"),
)


def _bundled_files(components_dir: Path = COMPONENTS_DIR) -> list[Path]:
    return sorted(
        p
        for p in components_dir.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and p.suffix in (".py", ".csv", ".json")
    )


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


# ---------------------------------------------------------------- pythonfmu's slave framework
def _framework_files() -> dict[str, bytes]:
    """file name -> content of the private copy of pythonfmu's slave framework: its
    run-time modules as installed, and an ``__init__`` of our own that exports what
    pythonfmu's does except the builder (which imports argparse, logging, tempfile...)."""
    spec = importlib.util.find_spec("pythonfmu")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("pythonfmu is not installed: the build needs it (pip install -e .)")
    root = Path(list(spec.submodule_search_locations)[0])
    files = {f"{name}.py": (root / f"{name}.py").read_bytes() for name in FRAMEWORK_MODULES}
    files["__init__.py"] = (
        b'"""pythonfmu\'s slave framework as carried by a cruisefmu FMU '
        b'(cruisefmu/fmu_build/build.py)."""\n'
        b"from ._version import __version__  # noqa: F401\n"
        b"from .default_experiment import DefaultExperiment  # noqa: F401\n"
        b"from .enums import Fmi2Causality, Fmi2Initial, Fmi2Variability  # noqa: F401\n"
        b"from .fmi2slave import Fmi2Slave  # noqa: F401\n"
        b"from .variables import Boolean, Integer, Real, String  # noqa: F401\n"
    )
    return files


def _framework_name(files: dict[str, bytes]) -> str:
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode())
        h.update(files[name])
    return f"cruisefmu_pythonfmu_{h.hexdigest()[:12]}"


# ---------------------------------------------------------------- entry module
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
REFCOUNT_PIN = (
    "if locals() is not globals():  # re-executed by pythonfmu, see cruisefmu.fmu_build.build\n"
    "    import ctypes\n"
    "    ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))"
)

# In a host that is not Python (a C/C++ FMI tool) pythonfmu starts the
# interpreter itself and finalizes it from a C++ static destructor at process
# exit, after the C++ statics of scipy's _uarray extension are destroyed; the
# module's free function then corrupts the heap (an intermittent SIGSEGV as the
# host exits). Keeping that module alive (one extra reference) skips its free.
EXIT_PIN = (
    "if locals() is globals():  # first import, see cruisefmu.fmu_build.build.EXIT_PIN\n"
    "    import ctypes as _ctypes, sys as _sys\n"
    '    for _name in ("scipy._lib._uarray._uarray",):\n'
    "        if _name in _sys.modules:\n"
    "            _ctypes.pythonapi.Py_IncRef(_ctypes.py_object(_sys.modules[_name]))"
)


def _entry_source(spec: FmuSpec, bundle: str, framework: str | None, pins: bool = False) -> str:
    """The entry module: imports this FMU's slave and exposes its class. ``framework``:
    the private pythonfmu (native runtime); None imports the host's pythonfmu and the
    whole bundle at once (pythonfmu's binary, with ``pins``: its workarounds)."""
    head = (
        f'"""{spec.model} FMU entry point generated by cruisefmu build.\n\n'
        f'Loads the model code bundled in this FMU as package {bundle}."""\n'
    )
    if framework is None:
        lines = [f"import {bundle}.slaves.{s.module}  # noqa: F401" for s in FMUS]
        lines.append(f"from {bundle}.slaves.{spec.module} import {spec.model}  # noqa: F401")
        return head + "\n".join(lines) + "\n" + (f"\n{REFCOUNT_PIN}\n{EXIT_PIN}\n" if pins else "")
    return head + PRIVATE_IMPORT.format(
        bundle=bundle,
        framework=framework,
        bytecode=BYTECODE,
        slave=f"{bundle}.slaves.{spec.module}",
        model=spec.model,
    )


def _record_text(spec: FmuSpec, module: str, guid: str, mods: Modules) -> bytes:
    ver = f"{sys.version_info[0]}.{sys.version_info[1]}"
    record = {
        "version": [ver],
        "libpython": [f"{PYTHON_DIR}/{libpython_path().name}"],
        "stdlib": [f"{PYTHON_DIR}/python{ver.replace('.', '')}.zip", f"{PYTHON_DIR}/lib-dynload"],
        "module": [module],
        "class": [spec.model],
        "guid": [guid],
        "needs": mods.needs,
        "extra": mods.extra_paths,
        "preload": mods.order,
    }
    lines = [
        "# cruisefmu runtime: what this FMU's binary reads (cruisefmu/native/embed.c).",
        "# libpython and stdlib are relative to resources/; extra paths (the build machine's,",
        "# for the packages named by needs) are used only where they exist.",
        "# Overrides: CRUISEFMU_LIBPYTHON, CRUISEFMU_PYTHONPATH (README).",
    ]
    for key, values in record.items():
        for v in values:
            if "\n" in v or "\r" in v:
                raise RuntimeError(f"{key} {v!r} holds a line break: it cannot be recorded")
            lines.append(f"{key} {v}")
    return ("\n".join(lines) + "\n").encode()


# ---------------------------------------------------------------- assembling the FMU
def _pretty(xml: ET.Element) -> bytes:
    return parseString(ET.tostring(xml, "UTF-8")).toprettyxml(encoding="UTF-8")


def _model_description(
    stage: Path, module: str, cls: str, native: bool, built: str, fmi_version: str = "2.0"
) -> tuple[dict[str, bytes], ET.Element]:
    """modelDescription.xml from the slave's own ``to_xml`` or ``to_xml3`` (imported from the
    stage), with ``built`` as its generationDateAndTime (pythonfmu writes the time of the
    call); FMI 3.0 adds terminalsAndIcons/ and documentation/ (``fmi3_files``). The files
    and the model description's root."""
    sys.path.insert(0, str(stage))
    try:
        slave = getattr(importlib.import_module(module), cls)(
            instance_name="build", resources=str(stage), fmi_version=fmi_version
        )
    finally:
        sys.path.remove(str(stage))
    if fmi_version == "3.0":
        xml = slave.to_xml3()
    else:
        xml = slave.to_xml(model_exchange=native)  # pythonfmu's binary has Co-Simulation only
        cosimulation = xml.find("CoSimulation")
        cosimulation.set("needsExecutionTool", "false" if native else "true")
        if not native:  # pythonfmu's binary refuses fmi2SetRealInputDerivatives
            cosimulation.set("canInterpolateInputs", "false")
    xml.set("generationTool", f"cruisefmu {__version__} ({xml.get('generationTool')})")
    xml.set("generationDateAndTime", built)
    files = {"modelDescription.xml": _pretty(xml)}
    if fmi_version == "3.0":
        files.update(fmi3_files(slave, xml, _pretty(slave.terminals_xml())))
    return files, xml


def _tree(folder: Path, prefix: str) -> dict[str, bytes]:
    return {
        f"{prefix}/{p.relative_to(folder).as_posix()}": p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and "__pycache__" not in p.parts
    }


def _write_fmu(entries: dict[str, bytes], dest: Path) -> None:
    """The zip sorted, with fixed timestamps and permissions."""
    tmp = dest.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as out:
        for name, data in sorted(entries.items()):
            info = zipfile.ZipInfo(name, FIXED_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            executable = name.startswith("binaries/") or name.endswith(".so") or ".so." in name
            info.external_attr = (0o755 if executable else 0o644) << 16
            out.writestr(info, data)
    tmp.replace(dest)


def _forget(prefixes: tuple[str, ...]) -> None:
    """Drop build-time imports so a later load runs the FMU's own copy."""
    for name in list(sys.modules):
        if name.startswith(prefixes):
            del sys.modules[name]


def build(
    out_dir: Path | str | None = None,
    only: tuple[str, ...] = (),
    components_dir: Path | str | None = None,
    native: bool | None = None,
    fmi_version: str = "2.0",
) -> list[Path]:
    """Build the FMUs (all, or those named in ``only``) into out_dir; return their paths.

    ``out_dir`` defaults to ``fmus`` (FMI 2.0) or ``fmus/fmi3`` (FMI 3.0, ``OUT_DIRS``).
    ``components_dir`` is the model package to bundle (default: the installed
    ``components``); another version of it, e.g. a modified copy, gives FMUs
    with their own bundle name and GUIDs. ``native``: None uses the C runtime
    when it compiles (else pythonfmu's binary, said on stderr; FMI 2.0 only), True
    requires it (RuntimeError otherwise), False takes pythonfmu's binary (FMI 2.0 only).
    ``fmi_version``: "2.0" or "3.0" (``FMI_VERSIONS``)."""
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version={fmi_version!r}: expected one of {', '.join(FMI_VERSIONS)}")
    if fmi_version != "2.0" and native is False:
        raise ValueError(
            f"FMI {fmi_version} FMUs need the native runtime (native=False asks "
            "for pythonfmu's binary, which is FMI 2.0 only)"
        )
    out_dir = Path(OUT_DIRS[fmi_version] if out_dir is None else out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    root = Path(components_dir) if components_dir is not None else COMPONENTS_DIR
    digest = code_hash(root)
    bundle = f"cruisefmu_bundle_{digest}"
    specs = [s for s in FMUS if not only or s.model in only]
    built = build_time()
    written = []
    with tempfile.TemporaryDirectory(prefix="cruisefmu_build_") as tmp_name:
        tmp = Path(tmp_name)
        stage = tmp / "stage"
        package = _stage(stage, bundle, root)
        binary = native_binary(tmp, native, fmi_version)
        platform = PLATFORMS[fmi_version]
        framework: str | None = None
        common = _tree(package, f"resources/{bundle}")
        if binary is not None:
            files = _framework_files()
            framework = _framework_name(files)
            for name, data in files.items():
                (stage / framework).mkdir(exist_ok=True)
                (stage / framework / name).write_bytes(data)
            common.update(_tree(stage / framework, f"resources/{framework}"))
            common[f"binaries/{platform}/{{model}}.so"] = binary.read_bytes()
        else:
            common[f"binaries/{platform}/{{model}}.so"] = pythonfmu_binary()
        modules = {s: f"{s.module}_{digest}" for s in FMUS}
        for spec in FMUS:
            (stage / f"{modules[spec]}.py").write_text(
                _entry_source(spec, bundle, framework, pins=binary is None)
            )
        mods = None
        if binary is not None:
            assert framework is not None  # set with the binary above
            mods = collect_modules(stage, [(modules[s], s.model) for s in FMUS])
            common.update({f"resources/{k}": v for k, v in carried_python(mods, tmp).items()})
            common[f"resources{BYTECODE}"] = compiled_bundle(stage, [bundle, framework])
        try:
            for spec in specs:
                module = modules[spec]
                entries = {n.replace("{model}", spec.model): d for n, d in common.items()}
                entries[f"resources/{module}.py"] = (stage / f"{module}.py").read_bytes()
                entries["resources/slavemodule.txt"] = module.encode()
                files, xml = _model_description(
                    stage, module, spec.model, binary is not None, built, fmi_version
                )
                entries.update(files)
                if binary is not None:
                    guid = xml.get("guid") or xml.get("instantiationToken")
                    # the slave's model description has one; mods: collected with the binary
                    assert guid is not None and mods is not None
                    entries[f"resources/{RECORD_NAME}"] = _record_text(spec, module, guid, mods)
                dest = out_dir / f"{spec.model}.fmu"
                _write_fmu(entries, dest)
                written.append(dest)
        finally:
            _forget((bundle, *modules.values(), *((framework,) if framework else ())))
    return written
