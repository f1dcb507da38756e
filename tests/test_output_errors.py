"""Every output path that cannot be written is one line naming the path and the cause, exit 2,
before any work is done: run/compare --out, export-ssp OUT.ssp, build --out, sweep --out,
design --out, paper --out."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from cruisefmu.cli import main
from helpers.scenario_files import SCENARIOS, copy_scenario



def _sweep(tmp_path: Path, fmu_dir: Path) -> Path:
    """The shipped envelope_trim.toml next to a fmus/ folder with the session's FMUs."""
    shutil.copytree(SCENARIOS, tmp_path / "copy" / "scenarios")
    shutil.copytree(fmu_dir, tmp_path / "copy" / "fmus")
    return tmp_path / "copy" / "scenarios" / "sweeps" / "envelope_trim.toml"


def _unwritable(tmp_path: Path) -> Path:
    """A folder no file can be created in: read-only by mode, or (as root, whom modes do not
    stop) a folder of /sys, where the kernel refuses new files."""
    if os.geteuid() != 0:
        folder = tmp_path / "read_only"
        folder.mkdir()
        folder.chmod(0o500)
        return folder / "sub"
    if not Path("/sys/kernel").is_dir():
        pytest.skip("running as root without /sys: no unwritable folder to test with")
    return Path("/sys/kernel/cruisefmu_test_out")


def _cases(tmp_path: Path):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    a_folder = tmp_path / "a_folder"
    a_folder.mkdir()
    return {"is a file": (a_file, "is a file, expected a folder"),
            "under a file": (a_file / "sub", f"{a_file} is a file, expected a folder"),
            "unwritable": (_unwritable(tmp_path), "cannot write there"),
            "a folder": (a_folder, "is a folder, expected a file name")}


def _check(capsys, argv, path, cause):
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert status == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert str(path) in lines[0] and cause in lines[0], lines[0]


@pytest.mark.parametrize("case", ["is a file", "under a file", "unwritable"])
@pytest.mark.parametrize("command", ["run", "compare", "build", "sweep"])
def test_an_output_folder_that_cannot_be_written_is_one_line_and_exit_2(tmp_path, fmu_dir, capsys,
                                                                      command, case):
    path, cause = _cases(tmp_path)[case]
    scenario = copy_scenario("cruise", tmp_path / "s", fmu_dir)
    argv = {"run": ["run", scenario, "--quiet", "--out", path],
            "compare": ["compare", scenario, "--swap-each",
                        f"engine={fmu_dir / 'EngineSimple.fmu'},{fmu_dir / 'EngineComplex.fmu'}",
                        "--quiet", "--out", path],
            "build": ["build", "--out", path],
            "sweep": ["sweep", _sweep(tmp_path, fmu_dir) if command == "sweep" else "", "--quiet",
                      "--out", path]}[command]
    _check(capsys, argv, path, cause)


@pytest.mark.parametrize("case", ["a folder", "under a file", "unwritable"])
def test_export_ssp_to_a_path_that_cannot_be_a_file_is_one_line_and_exit_2(tmp_path, fmu_dir, capsys,
                                                                           case):
    path, cause = _cases(tmp_path)[case]
    target = path if case == "a folder" else path / "x.ssp"
    scenario = copy_scenario("cruise", tmp_path / "s", fmu_dir)
    _check(capsys, ["export-ssp", scenario, target], target, cause)


def test_sweep_summary_that_is_a_folder_is_one_line_and_exit_2(tmp_path, fmu_dir, capsys):
    (tmp_path / "out" / "summary.csv").mkdir(parents=True)
    _check(capsys, ["sweep", _sweep(tmp_path, fmu_dir), "--quiet", "--out", tmp_path / "out"],
           tmp_path / "out" / "summary.csv", "is a folder, expected the summary file")


@pytest.fixture
def no_study_work(monkeypatch):
    """The design's optimization and the paper's study replaced by a failure: a test that
    passes with it has refused the output path before any of that work."""
    import cruisefmu.studies.design.optimizer as optimizer
    import cruisefmu.studies.paper.study as study

    def work(*args, **kwargs):
        raise AssertionError("the work started before the output path was checked")
    monkeypatch.setattr(optimizer, "design", work)
    monkeypatch.setattr(study, "run_study", work)


@pytest.mark.parametrize("case", ["a folder", "under a file", "unwritable"])
def test_design_to_a_path_that_cannot_be_a_file_is_refused_before_the_optimization(
        tmp_path, capsys, no_study_work, case):
    path, cause = _cases(tmp_path)[case]
    target = path if case == "a folder" else path / "d.toml"
    _check(capsys, ["design", "--engine", "simple", "--out", target], target, cause)


@pytest.mark.parametrize("case", ["is a file", "under a file", "unwritable"])
def test_paper_into_a_folder_that_cannot_be_written_is_refused_before_the_study(
        tmp_path, capsys, no_study_work, case):
    path, cause = _cases(tmp_path)[case]
    _check(capsys, ["paper", "--out", path], path, cause)
