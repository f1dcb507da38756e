"""What this master, a process that already runs Python, leaves packed in an FMU.

An FMU built on cruisefmu's runtime (``cruisefmu/native``) carries a CPython for hosts
that have none: a libpython and a standard library, named in
``resources/cruisefmu_python.txt`` (lines ``libpython PATH`` and ``stdlib PATH``, relative
to ``resources/``). In a process where Python runs, the runtime joins that interpreter and
never opens them (``cruisefmu/native/embed.c``), so unpacking them is wasted: 8.3 of
the 8.8 MB an FMU holds, most of an instance's start-up (docs/decisions.md). Any other
FMU unpacks whole.
"""

from __future__ import annotations

from .archive import SafeArchive

RECORD_NAME = "cruisefmu_python.txt"  # in resources/; written by cruisefmu/fmu_build/build.py
RECORD = f"resources/{RECORD_NAME}"
INTERPRETER_KEYS = ("libpython", "stdlib")


def carried_interpreter(fmu: SafeArchive) -> list[str]:
    """The members (files or folders) of the CPython that ``fmu`` carries; [] for an FMU
    without the record. Only names under ``resources/``: the record cannot leave the
    binary or the model description packed."""
    if RECORD not in fmu.members:
        return []
    out = []
    for line in fmu.read(RECORD).decode("utf-8", "replace").splitlines():
        key, _, value = line.partition(" ")
        value = value.strip().strip("/")
        if key in INTERPRETER_KEYS and value and ".." not in value.split("/"):
            out.append("resources/" + value)
    return out
