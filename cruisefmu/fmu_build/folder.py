"""Where the project's own FMUs come from when a command needs them (docs/decisions.md, "The
FMUs of an installed package").

A scenario names its FMU files by path; the shipped scenarios, and those ``cruisefmu init``
writes, name ours as ``../fmus/<Model>.fmu``. Such a reference is used where the file
exists. One to one of the four FMUs this package builds, in a folder ``fmus`` that does not
hold it (an installed package, a project not built yet), is taken from the FMU folder:
``./fmus`` (what ``cruisefmu build`` writes) where it holds the file, else the per-user
cache, where the FMUs are built once, the first time a command needs them, with one line
saying so. The FMI 3.0 builds the same way: ``fmus/fmi3/<Model>.fmu``, from ``./fmus/fmi3``
(``cruisefmu build --fmi-version 3``) or the cache's ``fmi3`` folder. ``--fmu-dir``
(``fmu_dir=``) instead takes every instance's FMU from one folder.
"""

from __future__ import annotations

import fcntl
import hashlib
import shutil
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from ..errors import UserError, os_reason
from ..shipped import is_file
from ..version import __version__

#: ``cruisefmu build``'s default folder, the one the shipped scenarios name
FMU_FOLDER = "fmus"
#: where ``cruisefmu build --fmi-version 3`` writes, inside it
FMI3_FOLDER = "fmi3"


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def model_files() -> tuple[str, ...]:
    """The file names of the FMUs this package builds."""
    from .build import FMUS

    return tuple(f"{spec.model}.fmu" for spec in FMUS)


def cache_root() -> Path:
    """The per-user cache's folder of built FMUs (platformdirs: ``$XDG_CACHE_HOME/cruisefmu``
    or ``~/.cache/cruisefmu`` on Linux)."""
    import platformdirs

    return platformdirs.user_cache_path("cruisefmu") / "fmus"


def cache_key() -> str:
    """The cache folder's name: the version, the Python and a digest of what the FMUs are
    made of (the model code, the runtime's C sources, this build and the C compiler), so a
    changed model or another interpreter gets FMUs of its own."""
    from .build import code_hash
    from .native import NATIVE_DIR, c_compiler

    digest = hashlib.sha256(f"{__version__}\n{sys.version}\n{c_compiler()}\n{code_hash()}".encode())
    for path in sorted([*NATIVE_DIR.glob("*.[ch]"), *Path(__file__).parent.glob("*.py")]):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return f"{__version__}-py{sys.version_info[0]}.{sys.version_info[1]}-{digest.hexdigest()[:12]}"


def _holds(folder: Path, names) -> bool:
    return all((folder / name).is_file() for name in names)


def cached(log: Callable[[str], None] = _stderr, fmi_version: str = "2.0") -> Path:
    """The per-user cache's FMUs of this version (FMI 3.0: its ``fmi3`` folder), built there
    the first time (one process builds, under a lock; a build cut short leaves no folder
    that looks complete)."""
    top = cache_root() / cache_key()
    folder = top / FMI3_FOLDER if fmi_version == "3.0" else top
    if _holds(folder, model_files()):
        return folder
    try:
        top.parent.mkdir(parents=True, exist_ok=True)
        with open(top.parent / ".lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not _holds(folder, model_files()):
                which = "FMI 3.0 FMUs" if fmi_version == "3.0" else "FMUs"
                log(f"cruisefmu: the {which} are not built yet: building them once into {folder}")
                from .build import build

                part = folder.with_name(folder.name + ".part")
                shutil.rmtree(part, ignore_errors=True)
                if fmi_version == "3.0":
                    top.mkdir(parents=True, exist_ok=True)
                    shutil.rmtree(folder, ignore_errors=True)
                    build(part, fmi_version=fmi_version)
                else:  # the FMI 2.0 build is the cache folder itself: keep its fmi3 folder
                    keep = top / FMI3_FOLDER
                    build(part)
                    if keep.is_dir():
                        keep.rename(part / FMI3_FOLDER)
                    shutil.rmtree(folder, ignore_errors=True)
                part.rename(folder)
    except OSError as exc:
        raise UserError(
            f"cannot build the FMUs into {folder}: {os_reason(exc)} (build them with "
            f"'cruisefmu build --out DIR' and give --fmu-dir DIR)"
        ) from None
    return folder


def default_folder(
    names=None, log: Callable[[str], None] = _stderr, fmi_version: str = "2.0"
) -> Path:
    """The FMU folder for the FMUs named (default: all four): ``./fmus`` (FMI 3.0:
    ``./fmus/fmi3``) where it holds them, else the per-user cache."""
    here = Path(FMU_FOLDER) / FMI3_FOLDER if fmi_version == "3.0" else Path(FMU_FOLDER)
    if _holds(here, names or model_files()):
        return here.resolve()
    return cached(log, fmi_version)


def version_of_folder(path: Path) -> str | None:
    """The FMI version of ours a reference's folder names: "2.0" for ``.../fmus``, "3.0" for
    ``.../fmus/fmi3``, else None."""
    if path.parent.name == FMU_FOLDER:
        return "2.0"
    if path.parent.name == FMI3_FOLDER and path.parent.parent.name == FMU_FOLDER:
        return "3.0"
    return None


def stand_in(path: Path | str, log: Callable[[str], None] = _stderr) -> Path:
    """The FMU file a reference means: itself where it exists, and for one of ours in a
    folder ``fmus`` (or ``fmus/fmi3``) that does not hold it, the FMU folder's."""
    path = Path(path)
    version = version_of_folder(path)
    if is_file(path) or version is None or path.name not in model_files():
        return path
    return default_folder((path.name,), log, version) / path.name


def located(scenario, fmu_dir: Path | str | None = None, log: Callable[[str], None] = _stderr):
    """The scenario with every instance's FMU file where it is: with ``fmu_dir``, that
    folder's file of the same name; otherwise ``stand_in`` of the reference."""
    if fmu_dir is not None:
        folder = Path(fmu_dir).resolve()
        paths = {n: folder / s.fmu.name for n, s in scenario.instances.items()}
    else:
        paths = {n: stand_in(s.fmu, log) for n, s in scenario.instances.items()}
    if all(paths[n] == s.fmu for n, s in scenario.instances.items()):
        return scenario
    return replace(
        scenario, instances={n: replace(s, fmu=paths[n]) for n, s in scenario.instances.items()}
    )
