"""The install path and the README's fmpy snippet as a new user meets them: `make` with a
wrong PYTHON leaves no .venv (nor a half-made one), and the snippet gives rows every 0.01 s
and, without scipy, names the missing package once logging is on."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def project(tmp_path) -> Path:
    """The Makefile and pyproject.toml alone in a temporary folder."""
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    for name in ("Makefile", "pyproject.toml"):
        shutil.copy(ROOT / name, tmp_path / name)
    return tmp_path


def _make(folder: Path, python: str, target: str = "venv") -> subprocess.CompletedProcess:
    return subprocess.run(["make", f"PYTHON={python}", target], cwd=folder, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize("python", ["/nonexistent/python3", "false", "python2"])
def test_a_wrong_python_is_refused_before_any_venv_exists(project, python):
    result = _make(project, python)
    assert result.returncode != 0
    assert f"PYTHON={python} is not a Python 3.11 interpreter" in result.stderr
    assert "make PYTHON=python3.11" in result.stderr
    assert not (project / ".venv").exists()


def test_a_broken_venv_is_removed_not_reused(project):
    (project / ".venv" / "bin").mkdir(parents=True)       # e.g. left by an interrupted make
    result = _make(project, "/nonexistent/python3")
    assert "removing .venv" in result.stdout and result.returncode != 0
    assert not (project / ".venv").exists()


def test_a_venv_that_fails_half_way_is_removed(project):
    """An interpreter that passes the version check but whose `-m venv` dies after creating
    the folder (a full disk, say): no .venv remains for the next make to trust."""
    fake = project / "fakepy"
    fake.write_text(textwrap.dedent(f"""\
        #!/bin/sh
        if [ "$1" = "-m" ] && [ "$2" = "venv" ]; then mkdir -p "$3/bin"; exit 1; fi
        exec {sys.executable} "$@"
        """))
    fake.chmod(0o755)
    result = _make(project, str(fake))
    assert result.returncode != 0 and "creating .venv" in result.stdout
    assert not (project / ".venv").exists()


@pytest.mark.slow
def test_a_venv_whose_install_fails_is_removed(project):
    (project / "pyproject.toml").write_text("this is [not toml\n")
    result = _make(project, sys.executable)
    assert result.returncode != 0 and "removed the new .venv" in result.stderr
    assert not (project / ".venv").exists()


def _snippet() -> str:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    return next(b for b in blocks if "simulate_fmu" in b)


def test_readme_fmpy_snippet_gives_a_row_every_0p01_s(fmu_dir):
    code = _snippet().replace('"fmus/', f'"{fmu_dir.as_posix()}/')
    space: dict = {}
    exec(compile(code, "README.md", "exec"), space)
    result = space["result"]
    assert np.allclose(np.diff(result["time"]), 0.01) and result["time"][-1] == pytest.approx(2.0)
    assert result["throttle_position_norm"][-1] == pytest.approx(0.47, abs=1e-6)


def test_the_readme_snippet_needs_no_scipy(fmu_dir, tmp_path):
    """The FMUs import numpy only: the snippet runs in an interpreter that cannot import
    scipy."""
    block = _blocker(tmp_path, "scipy")
    code = _snippet().replace('"fmus/', f'"{fmu_dir.as_posix()}/') + "\nprint(len(result))\n"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(block)})
    assert run.returncode == 0, run.stderr[-1500:]
    assert run.stdout.strip().splitlines()[-1] == "201"


def test_with_the_logging_the_readme_advises_the_failure_names_the_missing_module(fmu_dir,
                                                                                   tmp_path):
    """`Failed to instantiate model` alone says nothing; with debug_logging=True (README) the
    FMU's fatal message names what could not be imported (here its own model code)."""
    block = _blocker(tmp_path, "cruisefmu_bundle_")
    code = _snippet().replace('"fmus/', f'"{fmu_dir.as_posix()}/')
    code = code.replace("output=[", "debug_logging=True, output=[")
    assert "debug_logging=True" in code
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(block)})
    assert run.returncode != 0
    assert "Failed to instantiate model" in run.stderr
    assert "No module named 'cruisefmu_bundle_" in run.stdout + run.stderr


def _blocker(tmp_path, prefix: str):
    """A folder whose sitecustomize makes every module named ``prefix``... unimportable."""
    block = tmp_path / f"block_{prefix.strip('_')}"
    block.mkdir()
    (block / "sitecustomize.py").write_text(textwrap.dedent(f"""\
        import sys
        class _Blocked:
            def find_spec(self, name, path=None, target=None):
                if name.startswith({prefix!r}):
                    raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        sys.meta_path.insert(0, _Blocked())
        """))
    return block