"""Generated sections of a Markdown file: text between ``<!-- section:NAME -->`` and
``<!-- /section:NAME -->`` is written by one generator (the studies' numbers in
docs/design.md and docs/validation.md, each benchmark script's part of docs/benchmarks.md);
writing one section leaves the rest of the file as it is.
"""

from __future__ import annotations

import re
from pathlib import Path

_BLOCK = re.compile(
    r"<!-- section:(?P<name>[\w-]+) -->\n(?P<body>.*?)<!-- /section:(?P=name) -->\n?", re.S
)


def _block(name: str, body: str) -> str:
    return f"<!-- section:{name} -->\n{body.rstrip()}\n<!-- /section:{name} -->\n"


def read_section(path: Path | str, name: str) -> str | None:
    """The text of section ``name`` (without its markers), or None when the file has none."""
    for m in _BLOCK.finditer(Path(path).read_text(encoding="utf-8")):
        if m.group("name") == name:
            return m.group("body")
    return None


def write_section(path: Path | str, name: str, body: str) -> bool:
    """Replace section ``name`` of the file with ``body`` in place (append it when the file
    has no such section, creating the file); True when the file changed."""
    path = Path(path)
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    found = next((m for m in _BLOCK.finditer(text) if m.group("name") == name), None)
    if found is None:
        new = (text.rstrip() + "\n\n" if text.strip() else "") + _block(name, body)
    else:
        new = text[: found.start()] + _block(name, body) + text[found.end() :]
    if new != text:
        path.write_text(new, encoding="utf-8")
    return new != text


def write_head(path: Path | str, body: str) -> None:
    """Replace the part of the file before its first section, keeping every section."""
    path = Path(path)
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    first = _BLOCK.search(text)
    tail = text[first.start() :] if first else ""
    path.write_text(body.rstrip() + "\n" + ("\n" + tail if tail else ""), encoding="utf-8")
