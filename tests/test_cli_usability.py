"""The CLI as a new user meets it: --version, defaults in every --help, a mistake in the
arguments, inspect, a swap that does not fit, output folders per variant, stale figures,
unconnected inputs."""
import argparse
import re
import subprocess
import sys

import pytest

from cruisefmu.cli import build_parser, main

from helpers.scenario_files import ROOT, copy_scenario


def run(capsys, *argv):
    status = main([str(a) for a in argv])
    out = capsys.readouterr()
    return status, out.out, out.err


def test_version_names_the_commit_in_a_checkout():
    res = subprocess.run([sys.executable, "-m", "cruisefmu", "--version"], capture_output=True,
                         text=True, cwd=ROOT)
    assert res.returncode == 0
    assert re.fullmatch(r"cruisefmu \d+\.\d+\.\d+( \(commit [0-9a-f]{7,}(-dirty)?\))?\n", res.stdout)
    if (ROOT / ".git").exists():
        assert "commit" in res.stdout


def test_every_help_shows_the_defaults():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.choices and isinstance(a.choices, dict))
    for name, p in sub.choices.items():
        text = " ".join(p.format_help().split())
        formatter = p._get_formatter()
        for action in p._actions:
            if action.option_strings and not any(action.default is v for v in
                                                 (None, False, True, argparse.SUPPRESS)):
                shown = formatter._get_help_string(action) % {"default": action.default}
                assert "default" in shown and " ".join(shown.split()) in text, (name, action.dest)
    top = parser.format_help()
    assert "``" not in top and "Typical use" in top


def test_every_command_and_option_has_a_help_text():
    """--help of each command says what it does and what each option is (design --speed,
    paper --out, table4 and env had none); export-ssp --swap runs nothing."""
    parser = build_parser()
    sub = next(a for a in parser._actions if a.choices and isinstance(a.choices, dict))
    for name, p in sub.choices.items():
        assert p.description and len(p.description) > 10, name
        for action in p._actions:
            if action.option_strings and action.dest != "help":
                text = (action.help or "").replace("(default: %(default)s)", "").strip()
                assert text, (name, action.option_strings)
    for name in ("export-ssp", "export-fmu"):
        swap = next(a for a in sub.choices[name]._actions if "--swap" in a.option_strings)
        assert "run" not in swap.help, name


@pytest.mark.parametrize("argv, said", [
    (["run", "scenarios/cruise.toml", "--stop-time", "abc"],
     "cruisefmu run: error: argument --stop-time: invalid float value: 'abc'"),
    (["design", "--engine", "complx", "--out", "d.toml"],
     "cruisefmu design: error: argument --engine: invalid choice: 'complx'"),
    (["run"], "cruisefmu run: error: the following arguments are required: SCENARIO"),
    (["runn"], "cruisefmu: error: argument COMMAND: invalid choice: 'runn'"),
])
def test_a_mistake_on_the_command_line_is_one_line_pointing_to_the_help(capsys, argv, said):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert len(err.splitlines()) == 1 and err.startswith(said), err
    command = said.split(": error")[0]
    assert err.rstrip().endswith(f"(see {command} --help)"), err


def test_inspect_lists_variables_with_units(fmu_dir, capsys):
    status, out, _ = run(capsys, "inspect", fmu_dir / "EngineComplex.fmu")
    assert status == 0
    lines = {line.split()[0]: line.split() for line in out.splitlines()[1:]}
    assert lines["thrust_N"][1:4] == ["output", "continuous", "N"]
    assert lines["throttle_norm"][1] == "input" and lines["altitude_m"][3] == "m"
    status, _, err = run(capsys, "inspect", fmu_dir / "missing.fmu")
    assert status == 2 and "missing.fmu" in err and len(err.splitlines()) == 1
    bad = fmu_dir.parent / "inspect-bad.fmu"
    bad.write_text("not a zip\n")
    status, _, err = run(capsys, "inspect", bad)
    assert status == 2 and err.count(str(bad)) == 1, err   # the path once, not twice
    assert err.startswith(f"cruisefmu inspect: error: {bad}: not a readable FMU")


def test_start_values_are_numbers_in_inspect_json_and_inspect_fmu(fmu_dir, capsys):
    """A Real's start is a number (it was the XML's text, "0.5"), as the FMU reads it back."""
    import json
    from cruisefmu.api import inspect_fmu
    rows = {r["name"]: r for r in inspect_fmu(fmu_dir / "EngineSimple.fmu")}
    assert rows["throttle_norm"]["start"] == 0.5 and rows["altitude_m"]["start"] == 2438.0
    assert all(isinstance(r["start"], float) for r in rows.values() if r["type"] == "Real"
               and r["start"] is not None)
    status, out, _ = run(capsys, "inspect", fmu_dir / "EngineSimple.fmu", "--json")
    assert status == 0
    assert {r["name"]: r["start"] for r in json.loads(out)}["throttle_norm"] == 0.5


def test_a_swap_that_does_not_fit_names_the_swap_and_the_ports(tmp_path, fmu_dir, capsys):
    scenario = copy_scenario("velocity_step", tmp_path, fmu_dir)
    status, _, err = run(capsys, "run", scenario, "--swap", f"engine={fmu_dir / 'Autopilot.fmu'}",
                         "--quiet")
    assert status == 2 and len(err.strip().splitlines()) == 1
    assert "--swap engine=" in err and "does not fit instance 'engine'" in err
    for port in ("throttle_norm (input)", "altitude_m (input)", "thrust_N (output)"):
        assert port in err


def test_variants_run_without_out_do_not_overwrite_each_other(tmp_path, fmu_dir, capsys,
                                                               monkeypatch):
    scenario = copy_scenario("cruise", tmp_path, fmu_dir)
    monkeypatch.chdir(tmp_path)
    assert run(capsys, "run", scenario, "--stop-time", "0.2", "--quiet", "--no-plots")[0] == 0
    assert run(capsys, "run", scenario, "--stop-time", "0.2", "--quiet", "--no-plots", "--swap",
               f"engine={fmu_dir / 'EngineSimple.fmu'}")[0] == 0
    assert run(capsys, "run", scenario, "--stop-time", "0.2", "--quiet", "--no-plots", "--set",
               "airframe.mass_kg=190")[0] == 0
    folders = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert folders[0] == "cruise.engine-EngineSimple.stop-0.2s" and "cruise.stop-0.2s" in folders
    assert any(f.startswith("cruise.set-") and f.endswith(".stop-0.2s") for f in folders)
    assert len(folders) == 3


def test_no_plots_removes_an_earlier_runs_figures(tmp_path, fmu_dir, capsys):
    scenario = copy_scenario("cruise", tmp_path, fmu_dir)
    out = tmp_path / "run"
    assert run(capsys, "run", scenario, "--stop-time", "0.2", "--quiet", "--out", out)[0] == 0
    assert (out / "outputs.png").exists()
    assert run(capsys, "run", scenario, "--stop-time", "0.3", "--quiet", "--no-plots",
               "--out", out)[0] == 0
    assert not (out / "outputs.png").exists() and not (out / "commands.png").exists()


def _without_theta(tmp_path, fmu_dir):
    path = copy_scenario("cruise", tmp_path, fmu_dir)
    text = path.read_text()
    cut = '[[connections]]\nfrom = "airframe.theta_rad"\nto = "autopilot.theta_rad"\n'
    assert cut in text
    path.write_text(text.replace(cut, ""))
    return path


def test_a_deleted_connection_is_a_warning_naming_the_input(tmp_path, fmu_dir, capsys):
    status, _, err = run(capsys, "run", _without_theta(tmp_path, fmu_dir), "--stop-time", "0.1",
                         "--quiet", "--no-plots", "--out", tmp_path / "o")
    assert status == 0
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "autopilot.theta_rad" in warnings[0]
    assert "start value 0" in warnings[0]


def test_strict_refuses_an_input_nobody_connects_sets_or_drives(tmp_path, fmu_dir, capsys):
    status, _, err = run(capsys, "run", _without_theta(tmp_path, fmu_dir), "--strict", "--quiet",
                         "--out", tmp_path / "o")
    assert status == 2 and "--strict" in err and "autopilot.theta_rad" in err
    assert not (tmp_path / "o").exists()


def test_the_shipped_scenarios_leave_no_input_unset(tmp_path, fmu_dir):
    from cruisefmu.api import load_scenario as load
    from cruisefmu.cosim.system import build_system
    for name in ("cruise", "open_loop", "velocity_step", "flight_path_step", "combined_step", "dive"):
        system = build_system(load(copy_scenario(name, tmp_path / name, fmu_dir)))
        assert system.unset_inputs == (), (name, system.unset_inputs)


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"]])
def test_help_does_not_import_the_numerical_stack(argv):
    code = ("import sys\nfrom cruisefmu.cli import main\ntry:\n    main(%r)\nexcept SystemExit:\n"
            "    pass\nprint(sorted(m for m in ('numpy', 'scipy', 'control', 'matplotlib', 'fmpy') "
            "if m in sys.modules))" % argv)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert res.stdout.strip().splitlines()[-1] == "[]"


HEAVY = ("scipy", "control", "matplotlib", "cruisefmu.studies.design", "cruisefmu.flight.plant",
         "cruisefmu.flight.linearize")


def _heavy_imports(argv, heavy=HEAVY) -> str:
    """'<exit status> [the heavy modules imported]' of main(argv) in a fresh interpreter."""
    code = ("import sys\nfrom cruisefmu.cli import main\nstatus = main(%r)\nprint(status, "
            "sorted(m for m in %r if m in sys.modules))" % (list(argv), heavy))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-1500:]
    return res.stdout.strip().splitlines()[-1]


def test_a_run_imports_neither_scipy_nor_control_nor_the_design_stack(tmp_path, fmu_dir):
    """The trim is numpy only (cruisefmu.flight.solve): a run starts without scipy."""
    scenario = copy_scenario("velocity_step", tmp_path, fmu_dir)
    argv = ["run", str(scenario), "--stop-time", "0.1", "--quiet", "--no-plots",
            "--out", str(tmp_path / "o")]
    assert _heavy_imports(argv) == "0 []"


@pytest.mark.parametrize("argv", [["trim"], ["table4"]])
def test_trim_and_table4_import_neither_scipy_nor_control(argv):
    assert _heavy_imports(argv, ("scipy", "control", "matplotlib")) == "0 []"
