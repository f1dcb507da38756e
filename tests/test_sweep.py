"""Sweeps: file checks, case generation, failed runs recorded, resume, plots, Dask workers."""
import csv
import shutil
from pathlib import Path

import pytest

from cruisefmu.errors import UserError
from cruisefmu.studies.sweep import case_id, load_sweep, run_case, run_sweep

SCENARIOS = Path(__file__).parents[1] / "scenarios"


@pytest.fixture()
def base(tmp_path, fmu_dir):
    """The shipped scenarios copied next to a fmus/ folder holding the fresh FMUs."""
    shutil.copytree(SCENARIOS, tmp_path / "scenarios")
    shutil.copytree(fmu_dir, tmp_path / "fmus")
    return tmp_path / "scenarios"


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


ENGINES = '''
[[axes]]
name = "engine"
target = "fmu:engine"
values = ["../fmus/EngineComplex.fmu", "../fmus/EngineSimple.fmu"]
labels = ["complex", "simple"]
'''


def test_grid_axes_multiply_and_random_axes_are_drawn_jointly_with_a_seed(base):
    text = f'''base = "velocity_step.toml"
{ENGINES}
[[axes]]
name = "airspeed_mps"
target = "trim.airspeed_mps"
grid = {{ start = 50.0, stop = 60.0, num = 3 }}
[[axes]]
name = "mass_kg"
target = "airframe.mass_kg"
random = {{ distribution = "normal", mean = 182.0, std = 4.0, samples = 5, seed = 7 }}
[[axes]]
name = "cg"
target = "airframe.integration_step_s"
random = {{ distribution = "uniform", low = 0.004, high = 0.006, samples = 5, seed = 8 }}
'''
    s1 = load_sweep(_write(base / "a.toml", text))
    s2 = load_sweep(_write(base / "b.toml", text))
    cases = s1.cases()
    assert len(cases) == 2 * 3 * 5
    assert [case_id(c) for c in cases] == [case_id(c) for c in s2.cases()]
    assert len({case_id(c) for c in cases}) == len(cases)
    masses = {c["mass_kg"][0] for c in cases}
    assert len(masses) == 5 and all(160 < m < 205 for m in masses)


@pytest.mark.parametrize("text, key", [
    ('base = "velocity_step.toml"\nspeed = 3\n' + ENGINES, "speed"),
    ('base = "nope.toml"\n' + ENGINES, "nope.toml"),
    ('base = "velocity_step.toml"\n[[axes]]\ntarget = "trim.airspeed_mps"\n', "axes[0]"),
    ('base = "velocity_step.toml"\n[[axes]]\ntarget = "trim.airspeed_mps"\nvalues = ["a"]\n', "axes[0].values"),
    ('base = "velocity_step.toml"\n[[axes]]\ntarget = "airframe.no_such"\nvalues = [1.0]\n', "no_such"),
    ('base = "velocity_step.toml"\n[[axes]]\ntarget = "trim.airspeed_mps"\nvalues = [50.0]\n'
     'metrics = ["speed"]\n', "metrics"),
    ('base = "velocity_step.toml"\n[[axes]]\ntarget = "x"\nrandom = { samples = 2 }\n'
     '[[axes]]\ntarget = "y"\nrandom = { samples = 3 }\n', "axes"),
    ('base = "velocity_step.toml"\naxes = [\n', "not valid TOML"),
])
def test_bad_sweep_files_give_one_line_errors_naming_file_and_key(base, text, key):
    path = _write(base / "bad.toml", text)
    with pytest.raises(UserError) as err:
        load_sweep(path)
    msg = str(err.value)
    assert "\n" not in msg and "bad.toml" in msg and key in msg


def test_a_failing_run_is_recorded_with_its_error(base):
    path = _write(base / "f.toml", f'''base = "velocity_step.toml"
stop_time_s = 1.0
[[axes]]
name = "airspeed_mps"
target = "trim.airspeed_mps"
values = [85.0]
''')
    sweep = load_sweep(path)
    row = run_case(sweep, sweep.cases()[0])
    assert row["status"] == "failed"
    assert "power is insufficient" in row["message"]


def test_sweep_on_two_workers_writes_summary_plots_and_resumes(base, tmp_path):
    path = _write(base / "s.toml", f'''name = "small"
base = "velocity_step.toml"
stop_time_s = 3.0
metrics = ["trim_throttle", "steady_throttle", "time_at_full_throttle_s"]
{ENGINES}
[[axes]]
name = "airspeed_mps"
target = "trim.airspeed_mps"
values = [50.0, 56.0, 85.0]
''')
    sweep = load_sweep(path)
    out = tmp_path / "out"
    counts = run_sweep(sweep, out, workers=2, progress=False)
    assert counts["total"] == 6 and counts["completed"] == 4 and counts["failed"] == 2
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert len(rows) == 6
    ok = {(r["engine"], float(r["airspeed_mps"])): r for r in rows if r["status"] == "completed"}
    for v in (50.0, 56.0):  # the central finding holds across the sweep too
        assert float(ok[("simple", v)]["trim_throttle"]) < float(ok[("complex", v)]["trim_throttle"])
    assert (out / "summary_airspeed_mps.png").stat().st_size > 1000
    again = run_sweep(sweep, out, workers=1, progress=False)
    assert again["skipped"] == 6 and again["completed"] == 0
    # drop one finished row (as after a crash): only that run is done again
    lines = (out / "summary.csv").read_text().splitlines()
    (out / "summary.csv").write_text("\n".join(lines[:-1]) + "\n")
    resumed = run_sweep(sweep, out, workers=1, progress=False)
    assert resumed["skipped"] == 5 and resumed["completed"] + resumed["failed"] == 1
    assert len(list(csv.DictReader(open(out / "summary.csv")))) == 6


def test_warm_up_loads_every_fmu_file_of_the_sweep_once_and_the_runs_reuse_them(base):
    """A worker's pool holds one reset instance per FMU file and instance name after
    warm_up; a run takes them from there instead of instantiating."""
    from cruisefmu.studies import sweep as sweep_module
    from cruisefmu.cosim.master import InstancePool
    path = _write(base / "w.toml", f'''name = "warm"
base = "velocity_step.toml"
stop_time_s = 0.5
metrics = ["trim_throttle"]
{ENGINES}
''')
    sweep = load_sweep(path)
    sweep_module._POOL = InstancePool()
    try:
        assert sweep_module.warm_up(sweep) > 0.0
        idle = sweep_module._POOL._idle
        assert sorted(name for name, _ in idle) == ["airframe", "autopilot", "engine", "engine"]
        assert all(len(v) == 1 for v in idle.values())
        kept = {key: v[0] for key, v in idle.items()}
        rows = [run_case(sweep, case) for case in sweep.cases()]
        assert [r["status"] for r in rows] == ["completed", "completed"]
        assert all(sweep_module._POOL._idle[key] == [inst] for key, inst in kept.items())
    finally:
        sweep_module._POOL.close()
        sweep_module._POOL = None
