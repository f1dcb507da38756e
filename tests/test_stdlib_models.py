"""The model code inside the FMUs (components/) needs only the standard library and runs
on every CPython from 3.9 on (CONTRACTS.md rule 5), giving the same numbers in each.

Two checks: the imports of every module under components/ (parsed, so an import inside
a function counts too), and tests/helpers/model_check.py, which runs every model function,
under each CPython on the machine with no site-packages and numpy hidden."""
from __future__ import annotations

import ast
import glob
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
COMPONENTS = ROOT / "components"
CHECK = Path(__file__).parent / "helpers" / "model_check.py"
# the slaves are pythonfmu classes: pythonfmu (pure Python) travels with the FMU
ALLOWED = {"components/slaves": {"pythonfmu"}}
VERSIONS = ("3.9", "3.10", "3.11", "3.12", "3.13")


def imported_top_levels(path: Path) -> set:
    """Top-level names of the absolute imports in a module."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_no_module_of_components_imports_outside_the_standard_library():
    modules = sorted(COMPONENTS.rglob("*.py"))
    assert len(modules) >= 10
    foreign = {}
    for path in modules:
        where = path.parent.relative_to(ROOT).as_posix()
        extra = imported_top_levels(path) - set(sys.stdlib_module_names) - {"__future__"}
        extra -= ALLOWED.get(where, set())
        if extra:
            foreign[path.relative_to(ROOT).as_posix()] = sorted(extra)
    assert not foreign, f"imports outside the standard library: {foreign}"


def test_the_import_check_sees_a_numpy_import(tmp_path):
    """The parser above catches an import inside a function."""
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from numpy.linalg import solve\n    import math\n")
    assert imported_top_levels(module) == {"numpy", "math"}


def interpreter(version: str) -> str | None:
    """A CPython of that version: pyenv's, else pythonX.Y on PATH."""
    found = sorted(glob.glob(f"/root/.pyenv/versions/{version}.*/bin/python{version}"))
    return found[-1] if found else shutil.which(f"python{version}")


def run_check(python: str) -> dict:
    r = subprocess.run([python, "-I", "-S", str(CHECK), str(ROOT)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def reference() -> dict:
    """The model outputs in this interpreter (the tool's), with no site-packages either."""
    return run_check(sys.executable)


@pytest.mark.parametrize("version", VERSIONS)
def test_the_models_run_with_the_standard_library_alone_and_give_the_same_bits(version, reference):
    """Importing components and running each model function under CPython <version>,
    isolated (-I -S) and with numpy, scipy and pythonfmu unimportable, gives exactly the
    outputs of the tool's Python (no sum() of floats, whose rounding changed in 3.12)."""
    python = interpreter(version)
    if python is None:
        pytest.skip(f"no CPython {version} on this machine (pyenv or python{version} on PATH)")
    result = run_check(python)
    assert result.pop("python")[:2] == [int(v) for v in version.split(".")]
    expected = dict(reference)
    expected.pop("python")
    assert result == expected
