"""TOML input read with one-line errors that name the file and the key (the counterpart
of ``xml_input``): a file's text (``read_text``: not a folder, a zip or other than UTF-8)
and document (``read_toml``), the line of each ``[[table]]`` block (``block_lines``), typed
access to a table (``TableReader``, which an initializer's ``parse`` is given for
``[initial]``), a file a key names (``require_file``) and a parameter file
(``load_parameter_file``). The scenario file's reader (``scenario_file``) is built on it.
"""

from __future__ import annotations

import hashlib
import math
import re
import tomllib
from pathlib import Path

from ..errors import UserError, os_reason
from .records import show_key


class TableReader:
    """Typed access to a TOML table with errors that name the file and key."""

    def __init__(self, path: Path, table: dict, key: str = ""):
        self.path, self.table, self.key = path, table, key

    def _where(self, name: str) -> str:
        if self.key.startswith("[["):  # a block label: "[[connections]] 2 (line 9): to"
            return f"{self.path}: {self.key}: {show_key(name)}"
        return f"{self.path}: {self.key + '.' if self.key else ''}{show_key(name)}"

    def fail(self, name: str, expected: str, got=None) -> UserError:
        tail = f", got {got!r}" if got is not None else ""
        return UserError(f"{self._where(name)}: expected {expected}{tail}")

    def sub(self, name: str, required: bool = False) -> TableReader:
        value = self.table.get(name, None)
        if value is None:
            if required:
                raise self.fail(name, "a table")
            value = {}
        if not isinstance(value, dict):
            raise self.fail(name, "a table", value)
        return TableReader(
            self.path, value, f"{self.key + '.' if self.key else ''}{show_key(name)}"
        )

    def number(self, name: str, default=None, positive=False, finite=True) -> float:
        value = self.table.get(name, default)
        if value is None:
            raise self.fail(name, "a number")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(name, "a number", value)
        try:
            value = float(value)
        except OverflowError:  # an integer beyond the float range
            raise self.fail(name, "a finite number", value) from None
        if finite and not math.isfinite(value):
            raise self.fail(name, "a finite number", value)
        if positive and value <= 0:
            raise self.fail(name, "a number > 0", value)
        return value

    def string(self, name: str, default=None, choices=None) -> str:
        value = self.table.get(name, default)
        if not isinstance(value, str):
            raise self.fail(
                name, "a string" if choices is None else f"one of {', '.join(choices)}", value
            )
        if choices is not None and value not in choices:
            raise self.fail(name, f"one of {', '.join(choices)}", value)
        return value

    def unknown(self, allowed) -> None:
        for name in self.table:
            if name not in allowed:
                raise UserError(
                    f"{self._where(name)}: expected one of "
                    f"{', '.join(sorted(allowed))} (unknown key)"
                )  # as a sweep file's


def read_text(path: Path, what: str) -> str:
    """A TOML file's text; a one-line UserError naming the file otherwise (a folder, a zip
    such as an FMU, not UTF-8)."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise UserError(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a folder, expected a {what} (TOML)") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read {what} ({os_reason(exc)})") from None
    if data.startswith(b"PK\x03\x04"):
        kind = {".fmu": "an FMU", ".ssp": "an SSP package"}.get(path.suffix.lower(), "a zip file")
        raise UserError(f"{path}: is {kind}, expected a {what} (TOML)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UserError(f"{path}: cannot read {what}: not UTF-8 text (byte {exc.start})") from None


def read_toml(path: Path, what: str, text: str | None = None) -> dict:
    """A TOML file as a dict; a one-line UserError naming the file otherwise (arrays or
    tables nested deeper than the parser's recursion can follow included)."""
    text = read_text(path, what) if text is None else text
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise UserError(
            f"{path}: not a {what} cruisefmu reads: its arrays or tables are "
            f"nested too deeply for the TOML parser (a {what} nests a few "
            "levels)"
        ) from None


def block_lines(text: str, table: str) -> list[int]:
    """The 1-based line of each ``[[table]]`` header in the TOML text (tomllib gives no
    positions)."""
    header = re.compile(rf"^\s*\[\[\s*{re.escape(table)}\s*\]\]\s*(#.*)?$")
    return [n for n, line in enumerate(text.splitlines(), 1) if header.match(line)]


def require_file(path: Path, where: str, what: str, hint: str = "") -> None:
    """A one-line UserError unless ``path`` is a readable file; ``hint`` ends the not-found
    message. ``where`` (the key that named the file) starts it, unless empty."""
    lead = f"{where}: " if where else ""
    try:
        found, folder = path.is_file(), path.is_dir()
    except OSError as exc:  # e.g. a file name too long
        raise UserError(f"{lead}cannot read {what} {path} ({exc.strerror})") from None
    if folder:
        article = "an" if what.startswith(("FMU", "SSP", "a", "e", "i", "o", "u")) else "a"
        raise UserError(f"{lead}{path} is a folder, expected {article} {what}")
    if not found:
        raise UserError(f"{lead}{what} {path} not found" + hint)


def load_parameter_file(path: Path, where: str) -> tuple[dict, str]:
    """A parameter file: TOML with a ``[parameters]`` table name -> number.
    Other top-level tables (e.g. the design tool's ``[design]`` record) are
    ignored. Returns (parameters, sha256 of the file)."""
    require_file(
        path,
        where,
        "parameter file",
        " (written by 'cruisefmu design')" if path.parent.name == "designs" else "",
    )
    data = read_toml(path, "parameter file")
    table = data.get("parameters")
    if not isinstance(table, dict):
        raise UserError(f"{path}: parameters: expected a [parameters] table of name = number")
    r = TableReader(path, table, "parameters")
    values = {name: r.number(name) for name in table}
    return values, hashlib.sha256(path.read_bytes()).hexdigest()
