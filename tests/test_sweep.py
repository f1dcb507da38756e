"""Sweeps: file checks, case generation, failed runs recorded, resume, plots, Dask workers.
The sweeps run on the session's one LocalCluster (``dask_client``, tests/conftest.py)."""
import csv
import shutil
import time
from pathlib import Path

import pytest

from cruisefmu.cli import main
from cruisefmu.errors import UserError
from cruisefmu.studies.sweep import cases
from cruisefmu.studies.sweep.cases import run_case
from cruisefmu.studies.sweep.executor import run_sweep
from cruisefmu.studies.sweep.plots import axis_label, write_plots
from cruisefmu.studies.sweep.spec import METRICS, case_id, load_sweep
from cruisefmu.studies.sweep.summary import columns

from helpers.dask_processes import dask_processes, free_port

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
    ('base = "velocity_step.toml"\n[[axes]]\ntarget = "trim.airspeed"\nvalues = [50.0]\n',
     "axes[0].target"),
    ('base = "velocity_step.toml"\n[[axes]]\ntarget = "airfram.mass_kg"\nvalues = [150.0]\n',
     "axes[0].target = 'airfram.mass_kg'"),
    ('base = "velocity_step.toml"\n' + ENGINES + '[[axes]]\ntarget = "airframe.no_such"\nvalues = [1.0]\n',
     "axes[1].target = 'airframe.no_such'"),
    ('base = "velocity_step.toml"\n[[axes]]\ntarget = "reference.autopilot.airspeed_ref_mps"\n'
     'values = [1.0]\n', "axes[0].target"),
])
def test_bad_sweep_files_give_one_line_errors_naming_file_and_key(base, text, key):
    path = _write(base / "bad.toml", text)
    with pytest.raises(UserError) as err:
        load_sweep(path)
    msg = str(err.value)
    assert "\n" not in msg and "bad.toml" in msg and key in msg
    assert "--set" not in msg    # no --set was given: the message is about the sweep file


def _speed_sweep(base, name: str, stop_time_s: float, speeds: list, head: str = "",
                 scenario: str = "velocity_step.toml") -> Path:
    """A sweep file of a scenario (the velocity step) over trim airspeeds only."""
    return _write(base / f"{name}.toml", f'''name = "{name}"
base = "{scenario}"
stop_time_s = {stop_time_s}
{head}
[[axes]]
name = "airspeed_mps"
target = "trim.airspeed_mps"
values = {speeds}
''')


def test_a_failing_run_is_recorded_with_its_error(base):
    sweep = load_sweep(_speed_sweep(base, "f", 1.0, [85.0]))
    row = run_case(sweep, sweep.cases()[0])
    assert row["status"] == "failed"
    assert "power is insufficient" in row["message"]


def test_sweep_on_two_workers_writes_summary_plots_and_resumes(base, tmp_path, dask_client):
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
    counts = run_sweep(sweep, out, dask_client, progress=False)
    assert counts["workers"] == 2
    assert counts["total"] == 6 and counts["completed"] == 4 and counts["failed"] == 2
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert len(rows) == 6
    ok = {(r["engine"], float(r["airspeed_mps"])): r for r in rows if r["status"] == "completed"}
    for v in (50.0, 56.0):  # the central finding holds across the sweep too
        assert float(ok[("simple", v)]["trim_throttle"]) < float(ok[("complex", v)]["trim_throttle"])
    assert (out / "summary_airspeed_mps.png").stat().st_size > 1000
    again = run_sweep(sweep, out, dask_client, progress=False)
    assert again["skipped"] == 6 and again["ran"] == 0 and again["failed"] == 2
    # drop one finished row (as after a crash): only that run is done again
    lines = (out / "summary.csv").read_text().splitlines()
    (out / "summary.csv").write_text("\n".join(lines[:-1]) + "\n")
    resumed = run_sweep(sweep, out, dask_client, progress=False)
    assert resumed["skipped"] == 5 and resumed["ran"] == 1
    assert resumed["completed"] == 4 and resumed["failed"] == 2
    assert len(list(csv.DictReader(open(out / "summary.csv")))) == 6


def test_warm_up_loads_every_fmu_file_of_the_sweep_once_and_the_runs_reuse_them(base):
    """A worker's pool holds one reset instance per FMU file and instance name after
    warm_up; a run takes them from there instead of instantiating."""
    from cruisefmu.cosim.instance import InstancePool
    path = _write(base / "w.toml", f'''name = "warm"
base = "velocity_step.toml"
stop_time_s = 0.5
metrics = ["trim_throttle"]
{ENGINES}
''')
    sweep = load_sweep(path)
    cases._POOL = InstancePool()
    try:
        assert cases.warm_up(sweep) > 0.0
        idle = cases._POOL._idle
        assert sorted(name for name, _ in idle) == ["airframe", "autopilot", "engine", "engine"]
        assert all(len(v) == 1 for v in idle.values())
        kept = {key: v[0] for key, v in idle.items()}
        rows = [run_case(sweep, case) for case in sweep.cases()]
        assert [r["status"] for r in rows] == ["completed", "completed"]
        assert all(cases._POOL._idle[key] == [inst] for key, inst in kept.items())
    finally:
        cases._POOL.close()
        cases._POOL = None


# ------------------------------------------------------------------ the envelope, statuses, exit
def _envelope(base, speeds, altitudes, name="env") -> Path:
    text = (base.parent / "scenarios" / "sweeps" / "envelope_trim.toml").read_text()
    text = text.replace('name = "envelope_trim"', f'name = "{name}"')
    text = text.replace("grid = { start = 45.0, stop = 62.0, num = 18 }", f"values = {speeds}")
    text = text.replace("grid = { start = 0.0, stop = 4000.0, num = 5 }", f"values = {altitudes}")
    return _write(base / "sweeps" / f"{name}.toml", text)


def test_envelope_trim_reduced_grid_completes_every_run_sea_level_included(base, tmp_path,
                                                                           dask_client):
    """The shipped envelope at its corners and sea level: no run fails (sea level used to
    die of round-off below 0 m), the trim throttle rises with altitude and speed."""
    sweep = load_sweep(_envelope(base, [45.0, 62.0], [0.0, 4000.0]))
    counts = run_sweep(sweep, tmp_path / "out", dask_client, progress=False)
    assert counts["total"] == 8 and counts["completed"] == 8 and counts["failed"] == 0
    rows = list(csv.DictReader(open(tmp_path / "out" / "summary.csv")))
    throttle = {(r["engine"], float(r["airspeed_mps"]), float(r["altitude_m"])): float(r["trim_throttle"])
                for r in rows}
    for e in ("complex", "simple"):
        assert throttle[(e, 45.0, 0.0)] < throttle[(e, 45.0, 4000.0)]
        assert throttle[(e, 45.0, 0.0)] < throttle[(e, 62.0, 0.0)]
        assert throttle[(e, 62.0, 0.0)] == pytest.approx(
            float(next(r for r in rows if r["engine"] == e and r["airspeed_mps"] == "62.0"
                       and r["altitude_m"] == "0.0")["steady_throttle"]), rel=1e-6)
    assert all(r["status"] == "completed" and r["message"] == "" for r in rows)


@pytest.mark.slow
def test_shipped_envelope_trim_completes_all_180_runs(base, tmp_path, dask_client):
    sweep = load_sweep(base / "sweeps" / "envelope_trim.toml")
    counts = run_sweep(sweep, tmp_path / "out", dask_client, progress=False)
    assert counts["total"] == 180 and counts["completed"] == 180


def test_retry_failed_reruns_only_the_failed_runs(base, tmp_path, dask_client):
    """A run fails because its FMU file is missing; with the file in place, a plain resume
    skips it, --retry-failed runs it (and only it) again, one row per run remains."""
    shutil.copy(base.parent / "fmus" / "EngineSimple.fmu", base.parent / "fmus" / "Later.fmu")
    path = _write(base / "r.toml", '''name = "retry"
base = "velocity_step.toml"
stop_time_s = 1.0
metrics = ["trim_throttle"]
[[axes]]
name = "engine"
target = "fmu:engine"
values = ["../fmus/EngineComplex.fmu", "../fmus/Later.fmu"]
labels = ["complex", "later"]
[[axes]]
name = "airspeed_mps"
target = "trim.airspeed_mps"
values = [50.0, 56.0]
''')
    sweep = load_sweep(path)
    (base.parent / "fmus" / "Later.fmu").unlink()
    out = tmp_path / "out"
    first = run_sweep(sweep, out, dask_client, progress=False)
    assert first["completed"] == 2 and first["failed"] == 2
    ids = {r["run_id"]: r for r in csv.DictReader(open(out / "summary.csv"))}
    failed = {i for i, r in ids.items() if r["status"] == "failed"}
    assert all("Later.fmu" in ids[i]["message"] for i in failed)
    shutil.copy(base.parent / "fmus" / "EngineSimple.fmu", base.parent / "fmus" / "Later.fmu")
    assert run_sweep(sweep, out, dask_client, progress=False)["ran"] == 0
    retried = run_sweep(sweep, out, dask_client, progress=False, retry_failed=True)
    assert retried["ran"] == 2 and retried["retried"] == 2 and retried["completed"] == 4
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert len(rows) == 4 and {r["run_id"] for r in rows} == set(ids)
    kept = {r["run_id"]: r for r in rows if r["run_id"] not in failed}
    assert kept == {i: r for i, r in ids.items() if i not in failed}   # not run again


@pytest.mark.parametrize("run_s, workers, cases, expected", [
    (0.09, 64, 100_000, 36),    # short runs, a large cluster: the scheduler sets the size
    (0.09, 2, 100_000, 3),      # short runs, two workers: 5 % of a task's time at most
    (30.0, 100, 100_000, 1),    # long runs travel alone
    (0.09, 64, 300, 1),         # too few cases for 4 tasks per worker: no batching
    (0.09, 2, 20, 2),           # balance first: 4 tasks per worker
    (float("nan"), 2, 100, 1),  # unknown run time
])
def test_cases_per_task_keeps_the_scheduler_a_small_share_of_short_runs(run_s, workers, cases,
                                                                         expected):
    from cruisefmu.studies.sweep.batching import (OVERHEAD_SHARE, SCHEDULER_SHARE, TASK_COST_S,
                                                  cases_per_task)
    size = cases_per_task(run_s, workers, cases)
    assert size == expected
    if cases == 100_000:  # not capped by the balance: the two shares hold
        task_s = size * run_s
        assert TASK_COST_S <= OVERHEAD_SHARE * task_s
        assert workers * TASK_COST_S <= SCHEDULER_SHARE * task_s


def test_a_batched_sweep_keeps_one_row_per_case_resume_and_retry(base, tmp_path, dask_client):
    """Tasks of 4 cases give the rows that one case per task gives (the runs are
    deterministic); a lost row is run again alone; --retry-failed runs the failed cases only."""
    path = _speed_sweep(base, "b", 1.0, [50.0, 52.0, 54.0, 56.0, 85.0, 90.0],
                        'metrics = ["trim_throttle", "steady_throttle"]')
    sweep = load_sweep(path)
    batched = run_sweep(sweep, tmp_path / "b4", dask_client, progress=False, batch=4)
    single = run_sweep(sweep, tmp_path / "b1", dask_client, progress=False, batch=1)
    assert batched["cases_per_task"] == 4 and single["cases_per_task"] == 1
    assert batched["completed"] == 4 and batched["failed"] == 2 and batched["ran"] == 6

    def rows(folder):
        with open(folder / "summary.csv") as f:
            return {r["run_id"]: {k: v for k, v in r.items() if k != "wall_time_s"}
                    for r in csv.DictReader(f)}
    assert rows(tmp_path / "b4") == rows(tmp_path / "b1") and len(rows(tmp_path / "b4")) == 6
    lines = (tmp_path / "b4" / "summary.csv").read_text().splitlines()
    (tmp_path / "b4" / "summary.csv").write_text("\n".join(lines[:-1]) + "\n")
    resumed = run_sweep(sweep, tmp_path / "b4", dask_client, progress=False, batch=4)
    assert resumed["skipped"] == 5 and resumed["ran"] == 1 and len(rows(tmp_path / "b4")) == 6
    retried = run_sweep(sweep, tmp_path / "b4", dask_client, progress=False, batch=4,
                        retry_failed=True)
    assert retried["ran"] == 2 and retried["retried"] == 2 and len(rows(tmp_path / "b4")) == 6
    auto = run_sweep(sweep, tmp_path / "auto", dask_client, progress=False)
    assert auto["cases_per_task"] >= 1 and rows(tmp_path / "auto") == rows(tmp_path / "b1")


@pytest.mark.parametrize("value", [0, True, 2.5])
def test_a_bad_batch_size_is_refused_before_any_run(base, tmp_path, value):
    sweep = load_sweep(_speed_sweep(base, "z", 1.0, [54.0]))
    with pytest.raises(UserError, match="batch="):
        run_sweep(sweep, tmp_path / "z", progress=False, batch=value)
    assert not (tmp_path / "z").exists()


def _cli(capsys, *argv):
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def test_a_sweep_with_failed_runs_exits_1_unless_allowed_and_says_where(base, tmp_path, capsys,
                                                                       dask_client):
    path = _speed_sweep(base, "x", 1.0, [54.0, 85.0], 'metrics = ["trim_throttle"]')
    out = tmp_path / "out"
    status, stdout, err = _cli(capsys, "sweep", path, "--scheduler", dask_client.scheduler.address,
                               "--out", out, "--quiet")
    assert status == 1
    line = [x for x in err.splitlines() if x.startswith("cruisefmu sweep:")]
    assert len(line) == 1 and "1 of 2 runs failed" in line[0] and str(out / "summary.csv") in line[0]
    assert "--retry-failed" in line[0] and "Traceback" not in err
    # all runs done: no cluster is started (none given, none needed)
    status, stdout, err = _cli(capsys, "sweep", path, "--out", out, "--quiet", "--allow-failures")
    assert status == 0 and "1 failed" in stdout and "2 already done" in stdout


def test_sweep_cli_refuses_a_batch_below_one_in_one_line(base, tmp_path, capsys):
    path = _speed_sweep(base, "y", 1.0, [54.0])
    status, stdout, err = _cli(capsys, "sweep", path, "--batch", "0", "--out", tmp_path / "o",
                               "--quiet")
    assert status == 2 and stdout == "" and len(err.strip().splitlines()) == 1
    assert "--batch 0" in err and not (tmp_path / "o").exists()


def test_terminated_runs_are_counted_apart_exit_1_and_marked_in_the_plots(base, tmp_path, capsys):
    """Rows with status terminated (ground contact, as the master reports an FMU's
    fmi2Terminated) are finished (not run again), counted apart from failures, and the
    figure marks them."""
    path = _speed_sweep(base, "t", 1.0, [50.0, 54.0, 58.0],
                        'metrics = ["trim_throttle", "steady_throttle"]', scenario="cruise.toml")
    sweep = load_sweep(path)
    out = tmp_path / "out"
    out.mkdir()
    with open(out / "summary.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["run_id", "airspeed_mps", "trim_throttle", "steady_throttle", "status", "message",
                    "wall_time_s"])
        for case, (st, msg) in zip(sweep.cases(), [("completed", ""), ("terminated",
                                   "ground contact at t=12.34 s (ground_altitude_m=0 m)"),
                                   ("failed", "boom")]):
            w.writerow([case_id(case), case["airspeed_mps"][1], 0.4 if st != "failed" else "",
                        0.4 if st == "completed" else "", st, msg, 0.1])
    status, stdout, err = _cli(capsys, "sweep", path, "--out", out, "--quiet")
    assert status == 1 and "1 completed, 1 failed, 0 crashed, 1 terminated" in stdout
    assert "1 terminated" in err and "3 already done" in stdout
    assert (out / "summary_airspeed_mps.png").stat().st_size > 1000


def test_every_empty_metric_cell_of_a_completed_run_is_explained(base):
    sweep = load_sweep(_speed_sweep(base, "m", 3.0, [54.0]))
    row = run_case(sweep, sweep.cases()[0])
    assert row["status"] == "completed"
    empty = [m for m in METRICS if row[m] is None]
    assert "speed_settling_time_s" in empty and "gamma_settling_time_s" in empty
    for m in empty:
        assert m in row["message"]
    assert "had not settled within 2 percent" in row["message"]
    assert "no flight-path angle step in this run" in row["message"]


def _summary_in_process(sweep, out: Path) -> list[dict]:
    """summary.csv as run_sweep writes it, the runs done in this process (no cluster)."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [run_case(sweep, case) for case in sweep.cases()]
    with open(out / "summary.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns(sweep), extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    return rows


def test_an_unknown_metric_is_named(base):
    path = _write(base / "m.toml", 'base = "velocity_step.toml"\nmetrics = ["trim_throttle", '
                  '"speed", "steady_throttle", "gamma"]\n[[axes]]\ntarget = "trim.airspeed_mps"\n'
                  'values = [50.0]\n')
    with pytest.raises(UserError) as err:
        load_sweep(path)
    assert str(err.value).startswith(f"{path}: metrics: 'speed', 'gamma' are not metrics")


def test_the_plot_title_is_clear_of_every_panel_and_its_labels(base, tmp_path, monkeypatch):
    """The shipped velocity-step envelope's seven metrics (three columns of panels), from a
    summary of made-up values: the layout is what is checked."""
    import random
    from matplotlib.figure import Figure
    figures = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **k: figures.append(fig))
    sweep = load_sweep(base / "sweeps" / "envelope_velocity_step.toml")
    rng = random.Random(1)
    out = tmp_path / "out"
    out.mkdir()
    with open(out / "summary.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns(sweep), extrasaction="ignore")
        writer.writeheader()
        for case in sweep.cases():
            writer.writerow({"run_id": case_id(case), **{k: v[1] for k, v in case.items()},
                             **{m: rng.uniform(-1.0, 1.0) for m in sweep.metrics},
                             "status": "completed", "message": "", "wall_time_s": 1.0})
    write_plots(sweep, out)
    assert figures
    for fig in figures:
        renderer = fig.canvas.get_renderer()
        title = fig._suptitle.get_window_extent(renderer)
        for ax in fig.axes:
            if ax.get_visible():
                assert not title.overlaps(ax.get_tightbbox(renderer)), ax.get_ylabel()


def test_plots_label_units_share_one_legend_and_skip_single_valued_axes(base, tmp_path):
    assert axis_label("speed_settling_time_s") == "speed settling time [s]"
    assert axis_label("trim_alpha_deg") == "trim alpha [deg]"
    assert axis_label("speed_overshoot_percent") == "speed overshoot [percent]"
    assert "fraction of full throttle" in axis_label("steady_throttle")
    assert axis_label("mass", "airframe.mass_kg") == "mass [kg]"
    sweep = load_sweep(_envelope(base, [50.0, 56.0], [0.0, 1000.0, 2000.0], name="p"))
    sweep = type(sweep)(**{**sweep.__dict__, "stop_time_s": 0.1})
    out = tmp_path / "out"
    _summary_in_process(sweep, out)
    names = sorted(p.name for p in write_plots(sweep, out))
    assert names == ["summary_airspeed_mps.png", "summary_altitude_m.png"]   # not engine
    single = type(sweep)(**{**sweep.__dict__, "axes": sweep.axes[:2] + (
        type(sweep.axes[2])("altitude_m", "trim.altitude_m", (0.0,), ("0.0",)),)})
    assert [p.name for p in write_plots(single, out)] == ["summary_airspeed_mps.png"]


# ------------------------------------------------------------------ real Dask scheduler
@pytest.fixture()
def dask_cluster(tmp_path):
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1, stopped afterwards."""
    with dask_processes(tmp_path, workers=2) as address:
        yield address


def test_a_real_scheduler_with_two_workers_gives_the_local_cluster_summary(base, tmp_path, dask_cluster):
    from dask.distributed import Client
    """The same rows as the runs made in this process (which a LocalCluster gives too,
    test_sweep_on_two_workers...): metrics equal to the last digit."""
    sweep = load_sweep(_envelope(base, [50.0, 58.0], [0.0, 3000.0], name="remote"))
    with Client(dask_cluster, timeout=30) as client:
        client.wait_for_workers(2, timeout=60)
    remote = run_sweep(sweep, tmp_path / "remote", scheduler=dask_cluster, progress=False)
    assert remote["completed"] == 8 and remote["workers"] == 2
    _summary_in_process(sweep, tmp_path / "local")

    def table(folder):
        keep = [c for c in csv.DictReader(open(folder / "summary.csv"))]
        return {r["run_id"]: {k: v for k, v in r.items() if k != "wall_time_s"} for r in keep}
    assert table(tmp_path / "remote") == table(tmp_path / "local")


def test_an_unreachable_scheduler_fails_within_the_connect_timeout_with_one_line(base, tmp_path,
                                                                                  capsys):
    address = f"tcp://127.0.0.1:{free_port()}"   # nothing listens there
    path = _envelope(base, [50.0], [0.0], name="u")
    started = time.monotonic()
    status, stdout, err = _cli(capsys, "sweep", path, "--scheduler", address, "--connect-timeout", 2,
                               "--out", tmp_path / "out", "--quiet")
    assert status == 2 and time.monotonic() - started < 15
    lines = err.strip().splitlines()
    assert len(lines) == 1 and address in lines[0] and "2 s" in lines[0] and "--connect-timeout" in lines[0]
    assert not (tmp_path / "out" / "summary.csv").exists()  # no empty summary left behind
