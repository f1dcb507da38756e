"""Where a command's FMUs come from (cruisefmu.fmu_build.folder): a scenario's reference where
the file exists; our FMUs in a fmus/ folder that does not hold them from ./fmus, else from
the per-user cache, built there once with one line saying so (two commands at once build
once); --fmu-dir instead of all that; any other missing FMU stays an error naming it."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from helpers.scenario_files import SCENARIOS
from helpers.scenario_files import run_cli as run

from cruisefmu.fmu_build.folder import cache_key, cache_root, model_files
from cruisefmu.version import __version__


@pytest.fixture()
def empty_cache(tmp_path, monkeypatch) -> Path:
    """An empty per-user cache of this test's own; the working folder a project not built
    yet: the shipped scenarios/ (naming ../fmus/) and no fmus/ (in a checkout the shipped
    scenarios name the repository's fmus/, which `make demo` fills)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    work = tmp_path / "work"
    shutil.copytree(SCENARIOS, work / "scenarios")
    monkeypatch.chdir(work)
    return tmp_path / "cache"


@pytest.fixture()
def filled_cache(empty_cache, fmu_dir) -> Path:
    """The cache holding the session's FMUs, as a first build would leave it."""
    folder = cache_root() / cache_key()
    shutil.copytree(fmu_dir, folder)
    return folder


def _fmus_used(out_dir: Path) -> dict:
    record = json.loads((out_dir / "run.json").read_text())
    return {name: Path(i["fmu"]) for name, i in record["instances"].items()}


def _run_short(capsys, *argv):
    return run(capsys, "run", *argv, "--stop-time", "0.1", "--no-plots", "--quiet")


def test_fmus_not_built_are_built_once_into_the_user_cache_with_one_line(empty_cache, capsys):
    status, _, err = _run_short(capsys, "velocity_step", "--out", "a")
    folder = cache_root() / cache_key()
    assert status == 0, err
    assert err.count("building") == 1
    assert f"cruisefmu: the FMUs are not built yet: building them once into {folder}\n" in err
    assert folder.is_relative_to(empty_cache / "cruisefmu")
    assert sorted(p.name for p in folder.iterdir()) == sorted(model_files())
    assert set(_fmus_used(Path("a")).values()) == {
        folder / "Airframe.fmu",
        folder / "EngineComplex.fmu",
        folder / "Autopilot.fmu",
    }
    status, _, err = _run_short(
        capsys, "velocity_step", "--out", "b", "--swap", "engine=fmus/EngineSimple.fmu"
    )
    assert status == 0 and "building" not in err, err
    assert _fmus_used(Path("b"))["engine"] == folder / "EngineSimple.fmu"
    md = subprocess.run(
        ["unzip", "-p", str(folder / "Airframe.fmu"), "modelDescription.xml"],
        capture_output=True,
        text=True,
    ).stdout
    assert f'generationTool="cruisefmu {__version__} (PythonFMU 0.7.0)"' in md


def test_two_commands_at_once_build_the_cache_once(empty_cache):
    env = {**os.environ, "XDG_CACHE_HOME": str(empty_cache)}
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "cruisefmu", "inspect", "fmus/Airframe.fmu"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for _ in range(2)
    ]
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errs
    assert sum(e.count("building them once") for e in errs) == 1, errs
    assert [p.name for p in (cache_root()).iterdir() if not p.name.startswith(".")] == [cache_key()]


def test_a_built_fmus_folder_here_wins_over_the_cache(empty_cache, fmu_dir, capsys):
    """A scenario elsewhere whose fmus/ is not built takes ./fmus, `cruisefmu build`'s."""
    shutil.copytree(fmu_dir, "fmus")
    shutil.copytree("scenarios", "other/scenarios")
    status, _, err = _run_short(capsys, "other/scenarios/velocity_step.toml", "--out", "a")
    assert status == 0 and "building" not in err, err
    assert set(_fmus_used(Path("a")).values()) <= {
        Path("fmus").resolve() / n for n in model_files()
    }
    assert not empty_cache.exists()


def test_fmu_dir_takes_every_fmu_from_that_folder(filled_cache, fmu_dir, capsys):
    status, _, err = _run_short(capsys, "velocity_step", "--out", "a", "--fmu-dir", fmu_dir)
    assert status == 0, err
    assert {p.parent for p in _fmus_used(Path("a")).values()} == {fmu_dir}


def test_the_scenarios_own_fmus_are_used_where_they_exist(filled_cache, fmu_dir, tmp_path, capsys):
    own = tmp_path / "project"
    shutil.copytree(SCENARIOS, own / "scenarios")
    shutil.copytree(fmu_dir, own / "fmus")
    status, _, err = _run_short(capsys, own / "scenarios" / "cruise.toml", "--out", "a")
    assert status == 0, err
    assert {p.parent for p in _fmus_used(Path("a")).values()} == {own / "fmus"}


@pytest.mark.parametrize("fmu", ["fmus/Other.fmu", "models/Airframe.fmu"])
def test_any_other_missing_fmu_is_one_line_and_builds_nothing(empty_cache, capsys, fmu):
    scenario = Path("s.toml")
    scenario.write_text(f'[instances.airframe]\nfmu = "{fmu}"\n')
    status, _, err = _run_short(capsys, scenario)
    assert status == 2 and len(err.splitlines()) == 1, err
    assert f"instances.airframe.fmu: FMU file {Path(fmu).resolve()} not found" in err
    assert not empty_cache.exists()


def test_a_cache_that_cannot_be_written_is_one_line_naming_it(empty_cache, monkeypatch, capsys):
    blocker = empty_cache.parent / "not_a_folder"
    blocker.write_text("x")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    status, _, err = _run_short(capsys, "velocity_step")
    assert status == 2 and len(err.splitlines()) == 1, err
    assert f"cannot build the FMUs into {blocker}/cruisefmu/fmus/" in err and "--fmu-dir" in err


def test_compare_and_a_bare_fmu_path_take_our_fmus_from_the_cache_too(filled_cache, capsys):
    """The README's `compare --swap-each engine=fmus/...`, and a path (`design --engine-fmu`)
    in a project whose fmus/ is not built."""
    status, out, err = run(
        capsys,
        "compare",
        "velocity_step",
        "--stop-time",
        "0.1",
        "--quiet",
        "--swap-each",
        "engine=fmus/EngineComplex.fmu,fmus/EngineSimple.fmu",
        "--out",
        "c",
    )
    assert status == 0, err
    used = {_fmus_used(r.parent)["engine"] for r in Path("c").glob("*/run.json")}
    assert used == {filled_cache / "EngineComplex.fmu", filled_cache / "EngineSimple.fmu"}
    from cruisefmu.fmu_build.folder import stand_in

    assert stand_in("fmus/EngineSimple.fmu") == filled_cache / "EngineSimple.fmu"


def test_our_fmi3_fmus_come_from_fmus_fmi3_here_else_the_caches_fmi3_folder(filled_cache, fmu3_dir,
                                                                          capsys):
    """A reference to fmus/fmi3/<Model>.fmu not built there: ./fmus/fmi3 where it holds it
    (`cruisefmu build --fmi-version 3`), else the cache's fmi3 folder."""
    from cruisefmu.fmu_build.folder import stand_in

    shutil.copytree(fmu3_dir, filled_cache / "fmi3")
    assert stand_in("elsewhere/fmus/fmi3/Airframe.fmu") == filled_cache / "fmi3" / "Airframe.fmu"
    assert stand_in("fmus/Airframe.fmu") == filled_cache / "Airframe.fmu"
    status, _, err = _run_short(capsys, "velocity_step", "--swap",
                                "engine=fmus/fmi3/EngineComplex.fmu", "--out", "a")
    assert status == 0 and "building" not in err, err
    assert _fmus_used(Path("a"))["engine"] == filled_cache / "fmi3" / "EngineComplex.fmu"
    shutil.copytree(fmu3_dir, Path("fmus/fmi3"))
    assert stand_in("elsewhere/fmus/fmi3/Airframe.fmu") == Path("fmus/fmi3/Airframe.fmu").resolve()


def test_the_fmi3_fmus_are_built_once_into_the_caches_fmi3_folder(filled_cache, fmu3_dir,
                                                                 monkeypatch, capsys):
    from cruisefmu.fmu_build import build as build_module
    from cruisefmu.fmu_build.folder import stand_in

    built = []

    def fake_build(out, fmi_version="2.0", **_):   # the session's build, copied
        built.append(fmi_version)
        shutil.copytree(fmu3_dir, out)
    monkeypatch.setattr(build_module, "build", fake_build)
    assert stand_in("fmus/fmi3/Autopilot.fmu") == filled_cache / "fmi3" / "Autopilot.fmu"
    assert stand_in("fmus/fmi3/Airframe.fmu") == filled_cache / "fmi3" / "Airframe.fmu"
    assert built == ["3.0"]
    err = capsys.readouterr().err
    assert err == ("cruisefmu: the FMI 3.0 FMUs are not built yet: building them once into "
                   f"{filled_cache / 'fmi3'}\n")
    assert sorted(p.name for p in filled_cache.glob("*.fmu")) == sorted(model_files())
