"""docs/benchmarks.md is written by several benchmark scripts: each owns one section
between ``<!-- section:NAME -->`` and ``<!-- /section:NAME -->``; run_benchmarks.py owns
the part before the first section. Writing one never drops another's."""
from __future__ import annotations

import re
from pathlib import Path

_BLOCK = re.compile(r"<!-- section:(?P<name>[\w-]+) -->\n.*?<!-- /section:(?P=name) -->\n", re.S)


def _split(text: str) -> tuple[str, list[tuple[str, str]]]:
    blocks = [(m.group("name"), m.group(0)) for m in _BLOCK.finditer(text)]
    first = _BLOCK.search(text)
    return (text[:first.start()] if first else text), blocks


def write_section(path: Path | str, name: str, body: str) -> None:
    """Replace (or append) section ``name`` of the file with ``body``."""
    path = Path(path)
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    head, blocks = _split(text)
    block = f"<!-- section:{name} -->\n{body.rstrip()}\n<!-- /section:{name} -->\n"
    names = [n for n, _ in blocks]
    if name in names:
        blocks[names.index(name)] = (name, block)
    else:
        blocks.append((name, block))
    path.write_text(head.rstrip() + "\n\n" + "\n".join(b for _, b in blocks), encoding="utf-8")


def write_head(path: Path | str, body: str) -> None:
    """Replace the part before the sections, keeping every section."""
    path = Path(path)
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    _, blocks = _split(text)
    tail = "\n".join(b for _, b in blocks)
    path.write_text(body.rstrip() + "\n" + ("\n" + tail if tail else ""), encoding="utf-8")
