"""The install path and the README's fmpy snippet as a new user meets them: `make` accepts
CPython 3.11 to 3.13, refuses any other PYTHON in one line and leaves no .venv (nor a
half-made one), recreates a .venv of another version than PYTHON's, and the snippet gives
rows every 0.01 s and, without scipy, names the missing package once logging is on."""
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


def _make(folder: Path, python: str | None, target: str = "venv") -> subprocess.CompletedProcess:
    """make [PYTHON=python] target (no PYTHON at all for None)."""
    # nothing from an outer make (`make PYTHON=... test` passes PYTHON down in MAKEFLAGS)
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHON", "VENV", "MAKEFLAGS", "MFLAGS", "MAKELEVEL", "MAKEOVERRIDES")}
    return subprocess.run(["make"] + ([f"PYTHON={python}"] if python else []) + [target],
                          cwd=folder, capture_output=True, text=True, timeout=300, env=env)


def _fake_python(folder: Path, version: str, name: str = "fakepy", venv_fails: bool = True) -> Path:
    """An interpreter that says it is CPython <version>; its `-m venv` creates the folder
    and fails (so no test installs anything)."""
    fake = folder / name
    fake.parent.mkdir(parents=True, exist_ok=True)
    fake.write_text(textwrap.dedent(f"""\
        #!/bin/sh
        if [ "$1" = "--version" ]; then echo "Python {version}.0"; exit 0; fi
        if [ "$1" = "-m" ] && [ "$2" = "venv" ]; then mkdir -p "$3/bin"; exit {int(venv_fails)}; fi
        echo {version}
        """))
    fake.chmod(0o755)
    return fake


def test_a_pyenv_shim_of_an_unselected_version_falls_back_to_pyenvs_interpreter(project):
    """PYTHON=python3.13 where that name does not run (pyenv's shim when pyenv has selected
    another version): make takes PYENV_ROOT/versions/3.13.*/bin/python3.13."""
    shim_dir = project / "shims"
    shim = shim_dir / "python3.13"
    shim_dir.mkdir()
    shim.write_text("#!/bin/sh\necho 'pyenv: python3.13: command not found' >&2\nexit 127\n")
    shim.chmod(0o755)
    pyenv_root = project / "pyenv"
    _fake_python(pyenv_root / "versions" / "3.13.5" / "bin", "3.13", name="python3.13")
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHON", "VENV", "MAKEFLAGS", "MFLAGS", "MAKELEVEL", "MAKEOVERRIDES")}
    env.update(PATH=f"{shim_dir}:{env['PATH']}", PYENV_ROOT=str(pyenv_root))
    result = subprocess.run(["make", "PYTHON=python3.13", "venv"], cwd=project,
                            capture_output=True, text=True, timeout=300, env=env)
    assert f"using {pyenv_root}/versions/3.13.5/bin/python3.13" in result.stdout, result.stderr
    assert "creating .venv with Python 3.13.0" in result.stdout, result.stderr


@pytest.mark.parametrize("python", ["/nonexistent/python3", "false", "python2"])
def test_a_wrong_python_is_refused_before_any_venv_exists(project, python):
    result = _make(project, python)
    assert result.returncode != 0
    assert f"PYTHON={python} is not Python 3.11, 3.12 or 3.13" in result.stderr
    assert "make PYTHON=python3.12" in result.stderr
    assert len(result.stderr.splitlines()) <= 2   # the line, and make's own "Error 1"
    assert not (project / ".venv").exists()


@pytest.mark.parametrize("version", ["3.10", "3.14"])
def test_a_python_outside_3_11_to_3_13_is_refused_naming_the_range(project, version):
    fake = _fake_python(project, version)
    result = _make(project, str(fake))
    assert result.returncode != 0
    assert f"is not Python 3.11, 3.12 or 3.13 (Python {version}.0)" in result.stderr
    assert not (project / ".venv").exists()


@pytest.mark.parametrize("version", ["3.11", "3.12", "3.13"])
def test_each_supported_python_gets_a_venv(project, version):
    """The version check lets 3.11, 3.12 and 3.13 through to `-m venv` (which fails here)."""
    result = _make(project, str(_fake_python(project, version)))
    assert f"creating .venv with Python {version}.0" in result.stdout, result.stderr


def test_a_venv_of_another_version_than_python_is_recreated(project):
    """.venv made with 3.13, then make PYTHON=<a 3.12>: the old .venv goes, a new one is made."""
    _fake_python(project / ".venv" / "bin", "3.13", name="python")
    (project / ".venv" / "bin" / ".installed-3.13").touch()
    result = _make(project, str(_fake_python(project, "3.12")))
    assert "removing .venv: its python is missing or not Python 3.12" in result.stdout
    assert "creating .venv with Python 3.12.0" in result.stdout
    assert not (project / ".venv" / "bin" / "python").exists()


def test_without_python_an_existing_venv_of_a_supported_version_is_kept(project):
    _fake_python(project / ".venv" / "bin", "3.13", name="python")
    stamp = project / ".venv" / "bin" / ".installed-3.13"
    stamp.touch()
    os.utime(project / "pyproject.toml", (1, 1))   # older than the stamp: nothing to do
    result = _make(project, None)
    assert result.returncode == 0, result.stderr
    assert "removing" not in result.stdout and "creating" not in result.stdout
    assert stamp.exists()


def test_a_broken_venv_is_removed_not_reused(project):
    (project / ".venv" / "bin").mkdir(parents=True)       # e.g. left by an interrupted make
    result = _make(project, "/nonexistent/python3")
    assert "removing .venv" in result.stdout and result.returncode != 0
    assert not (project / ".venv").exists()


def test_a_venv_that_fails_half_way_is_removed(project):
    """An interpreter that passes the version check but whose `-m venv` dies after creating
    the folder (a full disk, say): no .venv remains for the next make to trust."""
    fake = _fake_python(project, f"{sys.version_info[0]}.{sys.version_info[1]}")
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
    """The FMUs import neither numpy nor scipy (fmpy itself needs numpy): the snippet runs
    in an interpreter that cannot import scipy."""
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

def test_every_package_folder_is_listed_in_pyproject():
    """pyproject.toml lists the packages by name (components/ is installed as
    cruisefmu_components, scenarios/ and examples/ as the data of cruisefmu._shipped): a
    new folder left out would be missing from the wheel."""
    import tomllib
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(setuptools["packages"])
    data = {name for name, folder in setuptools["package-dir"].items()
            if not (ROOT / folder / "__init__.py").exists()}
    folders = {"cruisefmu": "cruisefmu", "components": "cruisefmu_components"}
    found = {".".join([name, *init.parent.relative_to(ROOT / folder).parts])
             for folder, name in folders.items() for init in (ROOT / folder).rglob("__init__.py")}
    assert found == listed - data
    assert data == {"cruisefmu._shipped.scenarios", "cruisefmu._shipped.examples"}
