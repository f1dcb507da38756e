"""The release as a user gets it. `make dist` writes an sdist and a wheel that `twine check`
passes (make dist runs it), with complete metadata and one version. The wheel, copied alone
into a temporary folder and installed into a fresh venv, with the repository hidden (a
tmpfs mounted over it in a private mount namespace, where the machine allows it), works
from an empty folder: `init`, `run` by name, `paper`, a shipped sweep, the Python API; its
top_level.txt names only this project's packages. One venv serves every check."""

from __future__ import annotations

import email.parser
import os
import shutil
import subprocess
import sys
import tarfile
import tomllib
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from cruisefmu.version import __version__

ROOT = Path(__file__).resolve().parents[1]
MAKE_VARIABLES = (
    "PYTHON",
    "VENV",
    "DIST",
    "MAKEFLAGS",
    "MFLAGS",
    "MAKELEVEL",
    "MAKEOVERRIDES",
)
HIDE = 'mount -t tmpfs tmpfs "$0" && exec "$@"'


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> Path:
    """`make dist` into a folder of its own (with this interpreter's venv)."""
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    out = tmp_path_factory.mktemp("dist")
    env = {k: v for k, v in os.environ.items() if k not in MAKE_VARIABLES}
    res = subprocess.run(
        ["make", f"VENV={Path(sys.prefix)}", f"DIST={out}", "dist"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert res.stdout.count("PASSED") == 2, res.stdout[-2000:]  # twine check, both files
    return out


def _wheel(dist: Path) -> Path:
    (wheel,) = dist.glob("cruisefmu-*.whl")
    return wheel


def _can_hide() -> bool:
    try:
        res = subprocess.run(
            ["unshare", "-m", "sh", "-c", HIDE, str(ROOT), "ls", "-A", str(ROOT)],
            capture_output=True,
            text=True,
            timeout=30,
        )
    except (OSError, subprocess.SubprocessError):
        return False
    return res.returncode == 0 and res.stdout == ""


@dataclass
class Installed:
    venv: Path
    empty: Path
    hidden: bool
    env: dict

    def run(
        self, *argv, cwd: Path | None = None, timeout: float = 600
    ) -> subprocess.CompletedProcess:
        """A command of the venv (``cruisefmu ...`` or ``python ...``), the repository hidden."""
        cmd = [str(self.venv / "bin" / argv[0]), *argv[1:]]
        if self.hidden:
            cmd = ["unshare", "-m", "sh", "-c", HIDE, str(ROOT), *cmd]
        return subprocess.run(
            cmd,
            cwd=cwd or self.empty,
            capture_output=True,
            text=True,
            timeout=timeout,
            env=self.env,
        )


@pytest.fixture(scope="module")
def installed(dist, tmp_path_factory) -> Installed:
    """The wheel alone in a temporary folder, installed into a fresh venv; an empty working
    folder and a per-user cache of its own."""
    base = tmp_path_factory.mktemp("installed")
    wheel = Path(shutil.copy(_wheel(dist), base))
    env = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith("PYTHON") and k not in ("VIRTUAL_ENV", *MAKE_VARIABLES)
    }
    env["PATH"] = f"{base / 'venv' / 'bin'}:{env.get('PATH', '/usr/bin:/bin')}"
    subprocess.run([sys.executable, "-m", "venv", str(base / "venv")], check=True, timeout=300)
    inst = Installed(base / "venv", base / "empty", _can_hide(), env)
    inst.empty.mkdir()
    res = inst.run("pip", "install", "--progress-bar", "off", str(wheel), timeout=900)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    env["XDG_CACHE_HOME"] = str(base / "cache")  # after pip: its own cache stays the user's
    return inst


def test_the_wheel_and_the_sdist_carry_complete_metadata_and_one_version(dist):
    wheel = _wheel(dist)
    assert wheel.name == f"cruisefmu-{__version__}-py3-none-any.whl"
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        meta = email.parser.Parser().parsestr(
            z.read(f"cruisefmu-{__version__}.dist-info/METADATA").decode()
        )
        top_level = z.read(f"cruisefmu-{__version__}.dist-info/top_level.txt").decode()
    assert meta["Version"] == __version__ and meta["Requires-Python"] == "<3.14,>=3.11"
    assert meta["License-Expression"] == "MIT" and meta["License-File"] == "LICENSE"
    assert f"cruisefmu-{__version__}.dist-info/licenses/LICENSE" in names
    assert "Typing :: Typed" in meta.get_all("Classifier")
    assert "Programming Language :: Python :: 3.13" in meta.get_all("Classifier")
    assert {u.split(",")[0] for u in meta.get_all("Project-URL")} >= {
        "Homepage",
        "Documentation",
    }
    assert meta.get_content_type() and meta["Description-Content-Type"] == "text/markdown"
    assert {"cruisefmu/py.typed", "cruisefmu_components/py.typed"} <= names
    shipped = {n for n in names if n.startswith("cruisefmu/_shipped/")}
    expected = {
        f"cruisefmu/_shipped/{p.relative_to(ROOT)}"
        for folder in ("scenarios", "examples")
        for p in (ROOT / folder).rglob("*")
        if p.suffix in (".toml", ".py")
    }
    assert shipped == expected
    assert sorted(top_level.split()) == ["cruisefmu", "cruisefmu_components"]
    assert not any(
        n.startswith(("components/", "scenarios/", "examples/", "tests/")) for n in names
    )
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "version" not in project and project["dynamic"] == ["version"]  # cruisefmu/version.py
    (sdist,) = dist.glob("cruisefmu-*.tar.gz")
    with tarfile.open(sdist) as tar:
        members = {m.name.split("/", 1)[1] for m in tar.getmembers() if "/" in m.name}
    assert {
        "LICENSE",
        "CHANGELOG.md",
        "README.md",
        "pyproject.toml",
        "scenarios/velocity_step.toml",
        "examples/swap_engine.py",
        "components/engines.py",
        "tests/conftest.py",
    } <= members


def test_the_installed_package_names_only_its_own_top_level_packages(installed):
    code = (
        "import importlib.metadata as m, cruisefmu, cruisefmu.shipped as s; "
        "print(m.distribution('cruisefmu').read_text('top_level.txt').split()); "
        "print(cruisefmu.__file__); print(s.root())"
    )
    res = installed.run("python", "-c", code)
    assert res.returncode == 0, res.stderr
    names, module, shipped = res.stdout.splitlines()
    assert sorted(eval(names)) == ["cruisefmu", "cruisefmu_components"]
    assert Path(module).is_relative_to(installed.venv) and Path(shipped).name == "_shipped"
    res = installed.run("cruisefmu", "--version")
    assert res.returncode == 0 and res.stdout == f"cruisefmu {__version__}\n", res.stderr
    if installed.hidden:  # what the commands see of the repository: nothing
        res = installed.run("python", "-c", f"import os; print(os.listdir({str(ROOT)!r}))")
        assert res.stdout == "[]\n", res.stdout + res.stderr


def test_from_an_empty_folder_init_run_by_name_and_paper_work(installed):
    if not installed.hidden:
        print(
            "the repository could not be hidden here (no private mount namespace); the venv "
            "still holds only the wheel"
        )
    res = installed.run("cruisefmu", "init", "demo")
    assert res.returncode == 0, res.stderr
    demo = installed.empty / "demo"
    assert (demo / "scenarios" / "velocity_step.toml").is_file() and (demo / "README.md").is_file()
    res = installed.run("cruisefmu", "run", "velocity_step", "--no-plots", "--quiet", cwd=demo)
    assert res.returncode == 0, res.stdout + res.stderr
    assert res.stderr.count("building them once") == 1, res.stderr
    assert "status: completed at t = 30 s" in res.stdout
    res = installed.run("cruisefmu", "paper", "--out", "paper", "--quiet", cwd=demo)
    assert res.returncode == 0, res.stdout + res.stderr
    assert (demo / "paper" / "report.md").is_file() and "building" not in res.stderr
    md = (demo / "paper" / "report.md").read_text()
    assert __version__ in md


def test_a_shipped_sweep_by_name_runs_from_an_empty_folder(installed):
    res = installed.run("cruisefmu", "sweep", "envelope_trim", "--workers", "1", "--quiet")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "180 runs: 180 completed" in res.stdout


def test_the_python_api_simulates_a_shipped_scenario_by_name(installed):
    code = (
        "import cruisefmu; r = cruisefmu.simulate(cruisefmu.load_scenario('velocity_step')); "
        "print(r.status, round(float(r['airframe.airspeed_mps'][-1]), 1))"
    )
    res = installed.run("python", "-c", code)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split()[0] == "completed" and 57.0 < float(res.stdout.split()[1]) < 59.0
    res = installed.run("cruisefmu", "scenarios")
    assert res.returncode == 0 and "velocity_step" in res.stdout and "envelope_trim" in res.stdout
