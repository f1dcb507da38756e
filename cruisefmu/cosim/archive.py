"""Zip archives from someone else (SSP packages, FMUs), opened so that nothing in them
can write outside the folder they are unpacked into (docs/security.md).

``SafeArchive(path, label)`` checks every member before anything is read: a name is
refused when it is empty, absolute, holds a backslash, a ``:`` (drive letter or device),
a control character, an empty, ``.`` or ``..`` component, or when it equals another
member's name up to case and Unicode normalization (a case-insensitive file system
would write both to one file), or names a file that is also another member's folder.
The archive is refused when its members add up to more than ``MAX_TOTAL_BYTES``
uncompressed or are more than ``MAX_MEMBERS`` (a zip bomb is refused, not unpacked).
Each refusal is a one-line ``UserError`` naming the archive and the member.

Extraction writes only files it creates (never through an existing file or link),
each inside the folder after resolving, and never more bytes than the member
declares (``zipfile`` checks the data against the declared size and CRC).
"""

from __future__ import annotations

import shutil
import unicodedata
import zipfile
import zlib
from pathlib import Path

from ..errors import UserError

MAX_TOTAL_BYTES = 2 * 1024**3  # 2 GiB uncompressed, all members together
MAX_MEMBERS = 20_000  # files and folders
_CHUNK = 1 << 20


def name_problem(name: str) -> str | None:
    """Why a member name is refused, or None when it is a plain relative path."""
    if not name:
        return "an empty name"
    if "\\" in name:
        return "a backslash (member names use '/')"
    if ":" in name:
        return "a ':' (a drive letter or device name)"
    if name.startswith("/"):
        return "an absolute path"
    if not all(c.isprintable() for c in name):
        return "a control character"
    parts = (name[:-1] if name.endswith("/") else name).split("/")
    if ".." in parts:
        return "a '..' component (it climbs out of the folder)"
    if "." in parts or "" in parts:
        return "an empty or '.' component"
    return None


def _key(name: str) -> str:
    """The name as a case-insensitive, normalizing file system sees it."""
    return unicodedata.normalize("NFC", name.rstrip("/")).casefold()


class SafeArchive:
    """A zip archive whose members are all checked (see the module docstring).

    ``label`` names the archive in messages (default: its path). ``members`` maps each
    file member's name to its ``ZipInfo``; folders are not listed."""

    def __init__(self, path: Path | str, label: str | None = None, what: str = "archive"):
        # what: "archive", "FMU", "SSP package" (in messages)
        self.path = Path(path)
        self.label = label or str(self.path)
        try:
            self.zip = zipfile.ZipFile(self.path)
        except FileNotFoundError:
            raise UserError(f"{self.label}: {what} not found") from None
        except (zipfile.BadZipFile, OSError, ValueError) as exc:
            raise UserError(
                f"{self.label}: not a readable {what} (expected a zip file: {exc})"
            ) from None
        try:
            self.members = self._check(self.zip.infolist())
        except UserError:
            self.zip.close()
            raise

    def _refuse(self, name: str, why: str) -> UserError:
        return UserError(f"{self.label}: member {name!r}: refused: {why} (docs/security.md)")

    def _check(self, infos: list) -> dict:
        if len(infos) > MAX_MEMBERS:
            raise UserError(
                f"{self.label}: refused: {len(infos)} members, more than the "
                f"{MAX_MEMBERS} an archive may hold (docs/security.md)"
            )
        total, files = 0, {}
        seen: dict[str, str] = {}  # folded name -> the member's name
        folders: dict[str, str] = {}  # folded folder -> a member in it
        for info in infos:
            name = info.filename
            why = name_problem(name)
            if why:
                raise self._refuse(name, f"its name has {why}")
            key = _key(name)
            if key in seen:
                raise self._refuse(name, f"a second member of the name {seen[key]!r}")
            seen[key] = name
            parts = key.split("/")
            for i in range(1, len(parts)):
                folders.setdefault("/".join(parts[:i]), name)
            if info.is_dir():
                folders.setdefault(key, name)
                continue
            total += info.file_size
            if total > MAX_TOTAL_BYTES:
                raise self._refuse(
                    name,
                    f"the members expand to more than {MAX_TOTAL_BYTES} bytes "
                    f"({_mib(MAX_TOTAL_BYTES)})",
                )
            files[name] = info
        for name in files:
            key = _key(name)
            if key in folders:
                raise self._refuse(name, f"a file, and also the folder of {folders[key]!r}")
        return files

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.zip.close()

    def _require(self, name: str) -> zipfile.ZipInfo:
        if name not in self.members:
            raise UserError(f"{self.label}: no member {name!r}")
        return self.members[name]

    def read(self, name: str) -> bytes:
        """The bytes of member ``name`` (checked against its declared size and CRC)."""
        info = self._require(name)
        with self._open(info) as src:
            data = self._copy(info, src, None)
        assert data is not None  # no destination: the bytes
        return data

    def extract(self, name: str, folder: Path | str) -> Path:
        """Write member ``name`` under ``folder`` (creating its sub-folders) and return its path."""
        return self._extract(name, Path(folder).resolve())

    def _extract(self, name: str, root: Path) -> Path:
        info = self._require(name)
        target = _inside(root, name, self._refuse)
        target.parent.mkdir(parents=True, exist_ok=True)
        _inside(root, name, self._refuse)  # again, now that the sub-folders exist
        with self._open(info) as src:
            try:
                with open(target, "xb") as dst:  # exclusive: never through an existing file or link
                    self._copy(info, src, dst)
            except UserError:
                target.unlink(missing_ok=True)
                raise
            except OSError as exc:  # e.g. a full disk: the error names the file
                target.unlink(missing_ok=True)
                if exc.filename is None:
                    raise OSError(exc.errno, exc.strerror, str(target)) from None
                raise
        return target

    def extract_all(self, folder: Path | str, leave: tuple[str, ...] = ()) -> Path:
        """Every member under ``folder`` (new or empty) but those ``leave`` names (a member,
        or a folder: every member under it); on a refusal the folder is emptied again."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        if any(folder.iterdir()):
            raise UserError(f"{self.label}: cannot unpack into {folder}: the folder is not empty")
        root = folder.resolve()
        under = tuple(p.rstrip("/") + "/" for p in leave)
        try:
            for name in self.members:
                if name not in leave and not name.startswith(under):
                    self._extract(name, root)
        except BaseException:
            for entry in folder.iterdir():
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
            raise
        return folder

    def _open(self, info):
        try:
            return self.zip.open(info)
        except (RuntimeError, NotImplementedError, zipfile.BadZipFile, ValueError) as exc:
            raise self._refuse(info.filename, f"cannot be read ({exc})") from None

    def _copy(self, info, src, dst) -> bytes | None:
        """Copy in chunks, never more than the declared size; bytes when ``dst`` is None."""
        out, written = [], 0
        try:
            while chunk := src.read(_CHUNK):
                written += len(chunk)
                if written > info.file_size:  # zipfile stops at the declared size; never trust it
                    raise self._refuse(info.filename, "its data is longer than it declares")
                if dst is None:
                    out.append(chunk)
                else:
                    dst.write(chunk)
        except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError) as exc:
            raise self._refuse(info.filename, f"its data is corrupt ({exc})") from None
        return b"".join(out) if dst is None else None


def _inside(root: Path, name: str, refuse) -> Path:
    """``root / name``, refused unless it resolves inside ``root`` (a resolved folder)."""
    target = root.joinpath(*name.split("/"))
    resolved = target.resolve()
    if resolved == root or not resolved.is_relative_to(root):
        raise refuse(name, "it resolves outside the folder it is unpacked into")
    return target


def _mib(n: int) -> str:
    return f"{n / 1024**2:g} MiB"


def _check_fmu(fmu: SafeArchive):
    """The parsed modelDescription.xml of a safe archive and safe XML."""
    from .xml_input import parse_xml

    if "modelDescription.xml" not in fmu.members:
        raise UserError(f"{fmu.label}: no modelDescription.xml in the FMU")
    return parse_xml(fmu.read("modelDescription.xml"), f"{fmu.label}: modelDescription.xml")


def check_fmu(path: Path | str, label: str | None = None) -> None:
    """Refuse an FMU whose archive or modelDescription.xml is unsafe, or of an FMI version
    cruisefmu does not read (``fmi_versions``; one line): the check before its model
    description is handed to fmpy (``cruisefmu.cosim.system.read_fmu``)."""
    from .fmi_versions import check_version

    with SafeArchive(path, label, "FMU") as fmu:
        check_version(_check_fmu(fmu), fmu.label)


def unpack_fmu(path: Path | str, folder: Path | str, label: str | None = None, leave=None) -> Path:
    """The FMU at ``path`` unpacked into ``folder`` (new or empty), after the safety checks
    of ``check_fmu`` (not its FMI version: every FMU a run unpacks went through
    ``read_fmu`` first); used instead of fmpy's ``extract``, which refuses backslashes, ':' and
    absolute names but unpacks ``..`` members (renamed by ``zipfile``), duplicates and
    archives of any size. ``leave(archive)``: the members (or folders) to leave packed."""
    with SafeArchive(path, label, "FMU") as fmu:
        _check_fmu(fmu)
        return fmu.extract_all(folder, tuple(leave(fmu)) if leave else ())
