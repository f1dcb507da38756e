"""Start-up and API overhead, measured side by side in one run; writes its section of
docs/benchmarks.md (not a test).

    .venv/bin/cruisefmu build && .venv/bin/python benchmarks/startup.py [--rounds 7]

* ``cruisefmu --help`` and ``cruisefmu run scenarios/velocity_step.toml --no-plots``
  as fresh processes (wall time, what a user waits for);
* in one warm process: ``simulate()`` of the same run against the master's own
  initialization plus stepping loop (``Master.initialize`` + ``simulate_until``), so
  the ratio is the API's cost (recording every output in memory included);
* the imports of the run path, and whether python-control, matplotlib or the design
  stack are among them.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from run_benchmarks import machine  # noqa: E402

CLI = str(Path(sys.executable).with_name("cruisefmu"))
SCENARIO = str(ROOT / "scenarios" / "velocity_step.toml")


def wall(argv: list[str], rounds: int) -> tuple[float, list[float]]:
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        res = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT)
        times.append(time.perf_counter() - t)
        assert res.returncode == 0, res.stderr[-500:]
    return statistics.median(times), times


def warm(rounds: int) -> dict:
    from cruisefmu.api import simulate
    from cruisefmu.cosim.master import Master
    from cruisefmu.api import load_scenario as load
    from cruisefmu.cosim.system import build_system

    sc = load(SCENARIO)
    system = build_system(sc)
    simulate(sc)  # warm: FMU files read, bundles imported
    # connected outputs only: read after every step anyway, so recording them costs no FMI call
    few = ["airframe.airspeed_mps", "airframe.altitude_m", "engine.thrust_N"]
    api, api_few, master = [], [], []
    for _ in range(rounds):  # alternated, so a drift of the machine hits all three
        t = time.perf_counter()
        r = simulate(sc)
        api.append(time.perf_counter() - t)
        assert r.ok, r.message
        t = time.perf_counter()
        assert simulate(sc, record=few).ok
        api_few.append(time.perf_counter() - t)
        t = time.perf_counter()
        m = Master(system)
        m.initialize()
        m.simulate_until(sc.algorithm.stop_time_s)
        m.close()
        master.append(time.perf_counter() - t)
    return {"api": statistics.median(api), "api_few": statistics.median(api_few),
            "master": statistics.median(master),
            "ratio": statistics.median(a / b for a, b in zip(api, master)),
            "ratio_few": statistics.median(a / b for a, b in zip(api_few, master)),
            "samples": len(r.time_s), "variables": len(r.names), "few": len(few)}


def imports_of_a_run() -> tuple[int, list[str]]:
    code = ("import sys\nfrom cruisefmu.cli import main\nmain(['run', %r, '--no-plots', '--quiet', "
            "'--out', %r])\nheavy = [m for m in ('control', 'matplotlib', 'cruisefmu.studies.design', "
            "'cruisefmu.flight.plant', 'scipy.optimize') if m in sys.modules]\n"
            "print(len(sys.modules), ','.join(heavy))" % (SCENARIO, tempfile.mkdtemp()))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    count, _, heavy = res.stdout.strip().splitlines()[-1].partition(" ")
    return int(count), [h for h in heavy.split(",") if h]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--out", default=str(ROOT / "docs" / "benchmarks.md"))
    args = ap.parse_args(argv)
    out_dir = tempfile.mkdtemp()
    help_s, help_all = wall([CLI, "--help"], args.rounds)
    run_s, run_all = wall([CLI, "run", SCENARIO, "--no-plots", "--quiet", "--out", out_dir],
                          args.rounds)
    w = warm(args.rounds)
    modules, heavy = imports_of_a_run()

    def spread(values):
        return f"{min(values):.2f}..{max(values):.2f}"

    body = f"""## Start-up and the Python API

Measured by `benchmarks/startup.py` on {time.strftime('%Y-%m-%d')}; machine: {machine()};
medians of {args.rounds} rounds (ranges min..max). Re-run: `.venv/bin/python benchmarks/startup.py`.

| what | measured | target |
|---|---|---|
| `cruisefmu --help`, fresh process | {help_s:.3f} s ({spread(help_all)}) | near 0.1 s |
| `cruisefmu run scenarios/velocity_step.toml --no-plots`, fresh process (30 s simulated) | {run_s:.2f} s ({spread(run_all)}) | at most 0.9 s |
| `simulate()` of the same run in a warm process | {w['api']:.3f} s ({w['samples']} samples of {w['variables']} variables kept) | |
| the master alone: `initialize()` + `simulate_until(30)` | {w['master']:.3f} s | |
| `simulate()` / master alone | {w['ratio']:.3f} x | at most 1.1 x |
| `simulate(record=...)` of {w['few']} connected outputs | {w['api_few']:.3f} s | |
| `simulate(record=...)` / master alone (the API's own cost) | {w['ratio_few']:.3f} x | at most 1.1 x |

Recording every output at every step costs two more FMI calls per step (the outputs no
connection reads) and the samples kept in memory; recording only connected outputs shows what
the API itself adds. A run imports {modules} modules; of python-control, matplotlib, scipy.optimize and the
design stack (`cruisefmu.studies.design`, `cruisefmu.flight.plant`) it imports:
{', '.join(heavy) if heavy else 'none'}.
"""
    from cruisefmu.studies.docs_sections import write_section
    write_section(args.out, "startup", body)
    print(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
