"""The shipped files as a user meets them (cruisefmu.shipped, `cruisefmu scenarios`,
`cruisefmu init`): a scenario or sweep by its name or by a path, from any folder; a file
of the working folder wins over the shipped one of the same name and `inspect` says which
was read; `scenarios` lists each once; `init` writes a starter project and never
overwrites a file."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from helpers.scenario_files import ROOT, SCENARIOS
from helpers.scenario_files import run_cli as run

from cruisefmu import load_scenario
from cruisefmu.errors import UserError
from cruisefmu.shipped import FOLDERS, find, root, starter_files

SHIPPED_NAMES = sorted(p.stem for p in SCENARIOS.glob("*.toml"))
SWEEP_NAMES = sorted(p.stem for p in (SCENARIOS / "sweeps").glob("*.toml"))


@pytest.fixture()
def elsewhere(tmp_path, monkeypatch) -> Path:
    """An empty working folder."""
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    monkeypatch.chdir(folder)
    return folder


def test_in_a_checkout_the_shipped_files_are_the_repositorys():
    assert root() == ROOT and (root() / FOLDERS["design"] / "autopilot_complex.toml").is_file()


@pytest.mark.parametrize(
    "text", ["velocity_step", "velocity_step.toml", "scenarios/velocity_step.toml"]
)
def test_a_name_or_a_relative_path_finds_the_shipped_scenario_from_any_folder(elsewhere, text):
    found = find(text)
    assert found.shipped and found.path == SCENARIOS / "velocity_step.toml"
    assert "shipped with cruisefmu" in found.origin()
    assert load_scenario(text, fmu_dir=elsewhere).name == "velocity_step"


def test_a_sweep_name_finds_the_shipped_sweep(elsewhere):
    found = find("envelope_trim", "sweep")
    assert found.shipped and found.path == SCENARIOS / "sweeps" / "envelope_trim.toml"


def test_a_file_of_the_working_folder_wins_over_the_shipped_one(elsewhere, fmu_dir, capsys):
    own = elsewhere / "scenarios" / "cruise.toml"
    own.parent.mkdir()
    text = (SCENARIOS / "cruise.toml").read_text(encoding="utf-8")
    own.write_text(
        text.replace('name = "cruise"', 'name = "my_cruise"').replace(
            'parameter_file = "designs/', f'parameter_file = "{SCENARIOS}/designs/'
        ),
        encoding="utf-8",
    )
    for text in ("cruise", "scenarios/cruise.toml"):
        found = find(text)
        assert not found.shipped and found.path.resolve() == own
    status, out, err = run(capsys, "inspect", "cruise", "--fmu-dir", fmu_dir)
    assert status == 0 and out.splitlines()[0].split()[0] == "port"
    assert f"scenario my_cruise: {Path('scenarios/cruise.toml')} (from the working folder)" in err
    status, _, err = run(capsys, "inspect", "velocity_step", "--fmu-dir", fmu_dir, "--json")
    assert status == 0
    assert f"{SCENARIOS / 'velocity_step.toml'} (shipped with cruisefmu" in err
    assert f"FMUs from {fmu_dir}" in err


def test_a_path_outside_the_shipped_scenarios_is_never_taken_from_the_package(
    elsewhere,
):
    """A relative path that is not here is looked up only below the shipped scenarios/:
    it stays as it is (its reader says it is not found); a name is one of its kind."""
    for text in ("scenarios/../pyproject.toml", "README.md", "docs/api.md"):
        found = find(text)
        assert not found.shipped and found.path == Path(text)
    with pytest.raises(UserError, match="pyproject.toml: no scenario file of that name"):
        find("pyproject.toml")


def test_an_unknown_name_is_one_line_naming_the_places_and_the_shipped_names(elsewhere, capsys):
    status, out, err = run(capsys, "run", "velocity_stp")
    assert status == 2 and len(err.splitlines()) == 1, err
    assert "velocity_stp: no scenario file of that name here" in err
    assert all(name in err for name in SHIPPED_NAMES) and "cruisefmu scenarios" in err
    status, _, err = run(capsys, "sweep", "envelope", "--workers", "1")
    assert status == 2 and "no sweep file of that name" in err and "envelope_trim" in err


def test_scenarios_lists_every_scenario_and_sweep_once_with_its_description(elsewhere, capsys):
    status, out, _ = run(capsys, "scenarios")
    lines = out.splitlines()
    assert status == 0
    assert [line.split()[0] for line in lines] == SHIPPED_NAMES + SWEEP_NAMES
    by_name = {line.split()[0]: line.split(None, 3) for line in lines}
    assert all(by_name[n][1:3] == ["scenario", "shipped"] for n in SHIPPED_NAMES)
    assert all(by_name[n][1:3] == ["sweep", "shipped"] for n in SWEEP_NAMES)
    described = tomllib.loads((SCENARIOS / "velocity_step.toml").read_text())["description"]
    assert by_name["velocity_step"][3] == described
    assert by_name["envelope_trim"][3].startswith("Trim throttle of both engines")
    mine = elsewhere / "scenarios" / "mine.toml"
    mine.parent.mkdir()
    mine.write_text('description = "my own"\n')
    status, out, _ = run(capsys, "scenarios")
    line = next(line for line in out.splitlines() if line.startswith("mine "))
    assert line.split() == [
        "mine",
        "scenario",
        str(Path("scenarios/mine.toml")),
        "my",
        "own",
    ]


def test_init_writes_the_starter_project_and_it_runs_by_name(elsewhere, fmu_dir, capsys):
    status, out, _ = run(capsys, "init", "demo")
    assert status == 0 and f"demo: {len(starter_files()) + 1} files written\n" in out
    written = sorted(
        str(p.relative_to(elsewhere / "demo"))
        for p in (elsewhere / "demo").rglob("*")
        if p.is_file()
    )
    assert written == sorted([str(rel) for _, rel in starter_files()] + ["README.md"])
    assert {
        "scenarios/velocity_step.toml",
        "scenarios/designs/autopilot_complex.toml",
        "scenarios/sweeps/envelope_trim.toml",
        "examples/swap_engine.py",
        "examples/_common.py",
    } <= set(written)
    assert len(list((elsewhere / "demo" / "scenarios" / "sweeps").iterdir())) == 1
    for source, rel in starter_files():
        assert (elsewhere / "demo" / rel).read_bytes() == source.read_bytes()
    assert "cruisefmu run velocity_step" in (elsewhere / "demo" / "README.md").read_text()
    (elsewhere / "demo" / "fmus").symlink_to(fmu_dir, target_is_directory=True)
    status, _, err = run(capsys, "inspect", "demo/scenarios/velocity_step.toml")
    assert status == 0, err
    # the project's own build (demo/fmus, a link to the session's FMUs), nothing built
    assert f"FMUs from {fmu_dir}" in err and "building" not in err


def test_init_never_overwrites_a_file(elsewhere, capsys):
    assert run(capsys, "init", "demo")[0] == 0
    edited = elsewhere / "demo" / "scenarios" / "cruise.toml"
    edited.write_text("# mine\n")
    (elsewhere / "demo" / "README.md").unlink()
    status, out, _ = run(capsys, "init", "demo")
    assert status == 0 and f"demo: 1 files written, {len(starter_files())} kept as they were" in out
    assert edited.read_text() == "# mine\n" and (elsewhere / "demo" / "README.md").is_file()
    status, out, _ = run(capsys, "init", "demo")
    assert f"is there already ({len(starter_files()) + 1} kept" in out


def test_init_into_a_file_is_one_line_and_writes_nothing(elsewhere, capsys):
    (elsewhere / "taken").write_text("x")
    status, _, err = run(capsys, "init", "taken")
    assert status == 2 and len(err.splitlines()) == 1 and "taken: is a file" in err
    (elsewhere / "half").mkdir()
    (elsewhere / "half" / "scenarios").write_text("x")
    status, _, err = run(capsys, "init", "half")
    assert status == 2 and "half/scenarios: is a file, expected a folder" in err
    assert sorted(p.name for p in (elsewhere / "half").iterdir()) == ["scenarios"]
