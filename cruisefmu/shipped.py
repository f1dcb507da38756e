"""The files shipped with cruisefmu: the scenarios, the autopilot designs, the sweep files and
the examples, found by name or by path (docs/decisions.md, "The package people install").

In the repository they are ``scenarios/`` and ``examples/``; an installed wheel carries the
same tree as package data in ``cruisefmu/_shipped/``. A name or a relative path is looked
up in the working folder first and among the shipped files second, so a file of the
working folder wins over a shipped one of the same name: ``velocity_step`` is
``./scenarios/velocity_step.toml``, else the shipped ``scenarios/velocity_step.toml``;
``scenarios/cruise.toml`` is that path here, else the shipped one.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from .errors import UserError
from .provenance import REPOSITORY_ROOT
from .version import __version__

#: the folder of each kind of file, relative to the root of a project (or of the shipped tree)
FOLDERS = {
    "scenario": Path("scenarios"),
    "sweep": Path("scenarios/sweeps"),
    "design": Path("scenarios/designs"),
}
#: what ``cruisefmu init`` writes besides its README: these folders' files ...
STARTER_FOLDERS = (Path("scenarios"), Path("scenarios/designs"), Path("examples"))
#: ... and the one sweep of the starter project (the quick one: 180 one-second runs)
STARTER_SWEEP = Path("scenarios/sweeps/envelope_trim.toml")


def is_file(path: Path) -> bool:
    """``path.is_file()``, False also where the path cannot be looked at (a name too long):
    its reader then says what is wrong with it."""
    try:
        return path.is_file()
    except OSError:
        return False


def root() -> Path:
    """The folder holding the shipped ``scenarios/`` and ``examples/``: the package data of
    an installed wheel, else the checkout the package runs from (an editable install)."""
    installed = Path(__file__).resolve().parent / "_shipped"
    return installed if installed.is_dir() else REPOSITORY_ROOT


@dataclass(frozen=True)
class Found:
    """A file found by ``find``: its path, and whether it is a shipped one."""

    path: Path
    shipped: bool

    def origin(self) -> str:
        return (
            f"shipped with cruisefmu {__version__}" if self.shipped else "from the working folder"
        )


def _is_name(path: Path) -> bool:
    return len(path.parts) == 1 and path.suffix in ("", ".toml")


def find(text: Path | str, kind: str = "scenario") -> Found:
    """The file a name or path of ``kind`` (scenario, sweep, design) means.

    An absolute path is itself. A relative one is looked up here, then in the shipped tree
    (only below its ``scenarios/``); a bare name (``velocity_step``, ``velocity_step.toml``)
    also as ``<folder>/<name>.toml`` of its kind. A name found nowhere is a ``UserError``
    naming the places; a path found nowhere is returned as it is (its reader says so)."""
    path = Path(text).expanduser()
    if path.is_absolute():
        return Found(path, False)
    named = _is_name(path)
    relative = [path] + ([FOLDERS[kind] / f"{path.stem}.toml"] if named else [])
    for candidate in relative:
        if is_file(candidate):
            return Found(candidate, False)
    shipped_scenarios = (root() / "scenarios").resolve()
    for candidate in relative:
        shipped = (root() / candidate).resolve()
        if is_file(shipped) and shipped.is_relative_to(shipped_scenarios):
            return Found(shipped, True)
    if not named:
        return Found(path, False)
    names = ", ".join(name for name, _ in available(kind)) or "none"
    raise UserError(
        f"{text}: no {kind} file of that name here ({relative[-1]}) nor shipped with "
        f"cruisefmu (its {kind}s: {names}; `cruisefmu scenarios` lists them)"
    )


def available(kind: str = "scenario") -> list[tuple[str, Found]]:
    """(name, file) of every ``kind`` file of the working folder and of the shipped tree, by
    name; a name in both is the working folder's file."""
    found: dict[str, Found] = {}
    for base, shipped in ((Path("."), False), (root(), True)):
        folder = base / FOLDERS[kind]
        for path in sorted(folder.glob("*.toml")) if folder.is_dir() else ():
            found.setdefault(path.stem, Found(path.resolve() if shipped else path, shipped))
    return sorted(found.items())


def summary(path: Path) -> str:
    """One line about a scenario or sweep file: its ``description``, else its first comment
    line, else ''."""
    try:
        text = path.read_text(encoding="utf-8")
        description = tomllib.loads(text).get("description")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return "(unreadable)"
    if isinstance(description, str) and description.strip():
        return " ".join(description.split())
    comments = [line.lstrip("#").strip() for line in text.splitlines() if line.startswith("#")]
    return comments[0].rstrip(":") if comments else ""


def starter_files() -> list[tuple[Path, Path]]:
    """(shipped file, path in a new project) of what ``cruisefmu init`` copies."""
    base = root()
    files = [
        (path, folder / path.name)
        for folder in STARTER_FOLDERS
        for pattern in ("*.toml", "*.py")
        for path in sorted((base / folder).glob(pattern))
    ]
    return files + [(base / STARTER_SWEEP, STARTER_SWEEP)]
