"""Start-up: what a user waits for, beside the work it does; writes its section of
docs/benchmarks.md (not a test).

    .venv/bin/cruisefmu build && .venv/bin/python benchmarks/startup.py [--rounds 7]

Each round runs every item once, in turn, so a drift of the machine's load hits all alike:

* fresh processes: ``cruisefmu --help``, ``trim``, ``table4``, ``run
  scenarios/velocity_step.toml --no-plots`` and the same run with its figures;
* in this (warm) process: ``simulate()`` of the same scenario, the master alone
  (``initialize`` + ``simulate_until``) and ``simulate(record=...)`` of the connected
  outputs only, so the ratio of the ``run`` process to ``simulate()`` is measured in rounds
  made seconds apart.

Then, once: where the time of a fresh ``run`` process goes (a child process timing its
own phases), the imports of a run (none of scipy, python-control, matplotlib or the design
stack; the largest by ``python -X importtime``) and the load average before and after.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from bench_env import fmus_missing, load_average, machine  # noqa: E402

CLI = str(Path(sys.executable).with_name("cruisefmu"))
SCENARIO = str(ROOT / "scenarios" / "velocity_step.toml")
HEAVY = ("scipy", "control", "matplotlib", "cruisefmu.studies.design", "cruisefmu.flight.plant",
         "cruisefmu.flight.linearize")
BUNDLE = re.compile(r"_[0-9a-f]{12}$")
FEW = ["airframe.airspeed_mps", "airframe.altitude_m", "engine.thrust_N"]   # connected outputs
STEPS = "3000 steps, every output recorded in memory"  # a phase of the run


def wall(argv: list[str]) -> float:
    t = time.perf_counter()
    res = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT)
    elapsed = time.perf_counter() - t
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed: {res.stderr[-500:]}")
    return elapsed


def commands(out_dir: str) -> dict[str, list[str]]:
    return {
        "help": [CLI, "--help"],
        "trim": [CLI, "trim"],
        "table4": [CLI, "table4"],
        "run": [CLI, "run", SCENARIO, "--no-plots", "--quiet", "--out", out_dir + "/np"],
        "run_figures": [CLI, "run", SCENARIO, "--quiet", "--out", out_dir + "/fig"],
    }


def rounds(n: int) -> dict[str, list[float]]:
    """Every process and every warm measurement once per round, n rounds."""
    from cruisefmu.api import load_scenario, simulate
    from cruisefmu.cosim.master import Master
    from cruisefmu.cosim.system import build_system
    from run_benchmarks import floor_case
    sc = load_scenario(SCENARIO)
    system = build_system(sc)
    assert simulate(sc).ok  # warm: FMU files read, bundles imported, tables built
    run_floor = floor_case()
    run_floor(0.02)
    out = {k: [] for k in ("help", "trim", "table4", "run", "run_figures", "simulate",
                           "simulate_few", "master", "floor")}
    samples = variables = 0
    with tempfile.TemporaryDirectory() as tmp:
        cmds = commands(tmp)
        for _ in range(n):
            for name, argv in cmds.items():
                out[name].append(wall(argv))
            t = time.perf_counter()
            r = simulate(sc)
            out["simulate"].append(time.perf_counter() - t)
            assert r.ok, r.message
            samples, variables = len(r.time_s), len(r.names)
            t = time.perf_counter()
            assert simulate(sc, record=FEW).ok
            out["simulate_few"].append(time.perf_counter() - t)
            t = time.perf_counter()
            m = Master(system)
            m.initialize()
            m.simulate_until(sc.algorithm.stop_time_s)
            m.close()
            out["master"].append(time.perf_counter() - t)
            t = time.perf_counter()
            run_floor(sc.algorithm.stop_time_s)
            out["floor"].append(time.perf_counter() - t)
    out["samples"], out["variables"] = samples, variables
    return out


# ------------------------------------------------------------------ a run's own phases
def phases_child(out_dir: str, figures: bool) -> None:
    """In a fresh process: ``cruisefmu run`` step by step, each phase timed (printed as JSON)."""
    clock = time.perf_counter
    marks = [("start", clock())]
    from cruisefmu.cli.parser import build_parser
    from cruisefmu.cli.scenarios import _checked_system, _scenario_from_args
    from cruisefmu.cosim.master import Master, record_ports, units
    from cruisefmu.cosim.observers import CsvRecorder, MemoryRecorder, Observer
    from cruisefmu.cosim.results import Result
    from cruisefmu.cosim.run_folder import run_record, write_json
    marks.append(("imports (numpy, fmpy, cruisefmu)", clock()))
    args = build_parser().parse_args(["run", SCENARIO, "--quiet", "--out", out_dir])
    system = _checked_system(_scenario_from_args(args), args, "run")
    marks.append(("scenario read and system checked", clock()))
    master = Master(system)
    master.instantiate()
    marks.append(("FMUs instantiated (unpack, load, runtime, bundle import)", clock()))
    ports = record_ports(system)
    csv = CsvRecorder(Path(out_dir) / "results.csv", ports, units(system, ports))
    csv_time = [0.0]
    plain = csv.sample

    def timed(t, values):
        t0 = clock()
        plain(t, values)
        csv_time[0] += clock() - t0
    csv.sample = timed

    class Started(Observer):
        def started(self, ports, units):
            marks.append(("initialized (trim, start values, the FMUs' first outputs)", clock()))

    memory = MemoryRecorder()
    state = master.run([csv, memory, Started()])
    end = clock()
    write_json(Path(out_dir) / "run.json", run_record(system, state))
    result = Result.of_run(system, state, memory)
    marks.append((STEPS, end - csv_time[0]))
    marks.append(("results.csv written", end))
    marks.append(("run.json and the result", clock()))
    if figures:
        from cruisefmu.runs import draw_run
        import matplotlib  # noqa: F401
        from cruisefmu.flight import figures  # noqa: F401
        marks.append(("matplotlib imported", clock()))
        draw_run(result, Path(out_dir), "velocity_step")
        marks.append(("outputs.png and commands.png drawn", clock()))
    print(json.dumps([(name, b - a) for (_, a), (name, b) in zip(marks, marks[1:])]))
    import gc
    gc.freeze()  # as the command does before its process exits (cruisefmu.cli.main)


def phases(figures: bool, tries: int = 3) -> tuple[list, float]:
    """(the phases of the fastest of ``tries`` child runs, that child's whole wall time)."""
    best = None
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(tries):
            argv = [sys.executable, __file__, "--phases-child", tmp] + (["--figures"] if figures else [])
            t = time.perf_counter()
            res = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT)
            total = time.perf_counter() - t
            if res.returncode != 0:
                raise SystemExit(f"phases child failed: {res.stderr[-800:]}")
            if best is None or total < best[1]:
                best = (json.loads(res.stdout.strip().splitlines()[-1]), total)
    return best


def imports_of_a_run() -> tuple[int, list[str], list[tuple[str, float]]]:
    """(modules a run imports, the HEAVY ones among them, the packages taking the most
    import time: the sum of their modules' own times, ms, by ``python -X importtime``)."""
    with tempfile.TemporaryDirectory() as tmp:
        code = ("import sys\nfrom cruisefmu.cli import main\nmain(['run', %r, '--no-plots', "
                "'--quiet', '--out', %r])\nprint(len(sys.modules), ','.join(m for m in %r "
                "if m in sys.modules))" % (SCENARIO, tmp, HEAVY))
        res = subprocess.run([sys.executable, "-X", "importtime", "-c", code], capture_output=True,
                             text=True, cwd=ROOT)
    count, _, heavy = res.stdout.strip().splitlines()[-1].partition(" ")
    stdlib = set(sys.stdlib_module_names)
    own = {}
    for line in res.stderr.splitlines():  # "import time: self | cumulative | name"
        parts = line.split("|")
        self_us = parts[0].rpartition(":")[2].strip() if len(parts) == 3 else ""
        if not self_us.isdigit():
            continue
        package = parts[2].strip().split(".")[0]
        if BUNDLE.search(package):  # <slave>_<hash>, cruisefmu_bundle_<hash>: inside the FMUs
            package = "the FMUs' own modules"
        elif package in stdlib or package.startswith("_"):
            package = "the standard library"
        own[package] = own.get(package, 0.0) + int(self_us) / 1000
    largest = sorted(own.items(), key=lambda kv: -kv[1])[:8]
    return int(count), [h for h in heavy.split(",") if h], largest


# ------------------------------------------------------------------ report
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--out", default=str(ROOT / "docs" / "benchmarks.md"))
    ap.add_argument("--phases-child", metavar="DIR", help=argparse.SUPPRESS)
    ap.add_argument("--figures", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.phases_child:
        phases_child(args.phases_child, args.figures)
        return 0
    if fmus_missing():
        return 2
    load_before = load_average()
    r = rounds(args.rounds)
    run_phases, run_total = phases(figures=False)
    fig_phases, fig_total = phases(figures=True)
    modules, heavy, largest = imports_of_a_run()
    load_after = load_average()

    med = {k: statistics.median(v) for k, v in r.items() if isinstance(v, list)}
    ratio = [a / b for a, b in zip(r["run"], r["simulate"])]
    api_ratio = [a / b for a, b in zip(r["simulate"], r["master"])]
    few_ratio = [a / b for a, b in zip(r["simulate_few"], r["master"])]

    def spread(values, fmt="{:.2f}"):
        return f"{fmt.format(min(values))}..{fmt.format(max(values))}"

    def ok(cond):
        return "met" if cond else "**not met**"

    def row(name, label, target=None, limit=None):
        cells = f"| {label} | {med[name]:.3f} s ({spread(r[name])}) |"
        return cells + (f" {target} | {ok(med[name] <= limit)} |" if target else " | |")

    pyc = os.environ.get("PYTHONDONTWRITEBYTECODE")
    phase_rows = "\n".join(f"| {name} | {seconds * 1e3:.0f} ms |" for name, seconds in run_phases)
    fig_extra = "\n".join(f"| {name} | {seconds * 1e3:.0f} ms |" for name, seconds in fig_phases
                          if "matplotlib" in name or "drawn" in name)
    own = sum(s for _, s in run_phases)
    steps = dict(run_phases)[STEPS]
    body = f"""## Start-up and the Python API (`benchmarks/startup.py`)

Measured on {time.strftime('%Y-%m-%d %H:%M')}; machine: {machine()}; load average (1/5/15 min)
{load_before} before and {load_after} after (the 2 cores are shared: absolute times move with the
load, the ratios much less). {args.rounds} rounds, each running every item once in turn; medians
(ranges min..max). Re-run: `.venv/bin/python benchmarks/startup.py`.

| what | measured | target (quiet machine) | |
|---|---|---|---|
{row("help", "`cruisefmu --help`, fresh process", "near 0.1 s", 0.15)}
{row("trim", "`cruisefmu trim`, fresh process", "at most 0.3 s", 0.3)}
{row("table4", "`cruisefmu table4`, fresh process", "at most 0.3 s", 0.3)}
{row("run", "`cruisefmu run scenarios/velocity_step.toml --no-plots`, fresh process", "at most 0.5 s", 0.5)}
{row("run_figures", "the same run with its figures, fresh process", "at most 1.2 s", 1.2)}
{row("simulate", f"`simulate()` of the same run, warm process ({r['samples']} samples of {r['variables']} variables kept)")}
| **`run --no-plots` process / warm `simulate()`**, per round | {statistics.median(ratio):.2f} x ({spread(ratio)}) | at most 2 x | {ok(statistics.median(ratio) <= 2.0)} |
{row("master", "the master alone: `initialize()` + `simulate_until(30)`")}
| `simulate()` / master alone | {statistics.median(api_ratio):.3f} x ({spread(api_ratio, '{:.3f}')}) | at most 1.1 x | {ok(statistics.median(api_ratio) <= 1.1)} |
{row("simulate_few", f"`simulate(record=...)` of {len(FEW)} connected outputs")}
| `simulate(record=...)` / master alone (the API's own cost) | {statistics.median(few_ratio):.3f} x | at most 1.1 x | {ok(statistics.median(few_ratio) <= 1.1)} |
{row("floor", "the models alone: the monolithic floor's 3000 steps (the same models in one Python loop, no FMI)")}

**What bounds a run from below.** The models' own cost, the monolithic floor's 3000 steps in
this process, is {med['floor']:.3f} s (median). In the fastest `run --no-plots` child below, the 3000
co-simulation steps alone took {steps * 1e3:.0f} ms: {steps / 0.5:.0%} of the 0.5 s target for the whole process.

**A run imports {modules} modules; of scipy, python-control, matplotlib and the design stack
(`cruisefmu.studies.design`, `cruisefmu.flight.plant`, `cruisefmu.flight.linearize`) it imports:
{', '.join(heavy) if heavy else 'none'}.** Import time of a run by package (`python -X importtime`,
the modules' own times summed): {', '.join(f'{name} {ms:.0f} ms' for name, ms in largest)}.

**Where a fresh `run --no-plots` process spends its time** (the fastest of 3 children timing
their own phases; whole process {run_total:.3f} s, of which the interpreter's own start and
exit {max(0.0, run_total - own) * 1e3:.0f} ms):

| phase | wall time |
|---|---|
{phase_rows}
{fig_extra}

What the process adds to the warm `simulate()` is the interpreter, the imports, the FMUs'
start-up (unpacking each FMU but the CPython it carries, loading its binary, the runtime importing the model bundle, and
the bundles' first computations in initialization, such as the complex engine's P_av(V)
coefficient table, which a warm process has cached) and writing results.csv; the FMU start-up
is the FMU runtime's and the models' (`benchmarks/native_runtime.py`).
{"PYTHONDONTWRITEBYTECODE was set: modules without a bytecode cache were compiled at every start." if pyc else ""}
"""
    from cruisefmu.studies.docs_sections import write_section
    write_section(args.out, "startup", body)
    print(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
