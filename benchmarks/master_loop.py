"""The master's stepping loop of this checkout beside another commit's, side by side in
one run; writes its section of docs/benchmarks.md (not a test).

    .venv/bin/python benchmarks/master_loop.py --against main [--rounds 7] [--repeats 3]
        [--instructions]

The other commit's ``cruisefmu/`` is exported with ``git archive`` into a temporary folder;
both run the same FMU files (``fmus/``) and the same model code. Each round starts one child
process per tree, in turn (which goes first alternates), so a drift of the shared machine's
load hits both alike. A child times, for the 30 s velocity step (3000 steps) with each
method, ``--repeats`` times after one warm-up run: the stepping loop alone (``initialize``
excluded, ``simulate_until`` of the stop time) and the whole ``Master.run`` with every
output recorded in memory; it reports the best of its repeats (the load of other jobs only
ever adds time). The table gives the medians over the rounds (ranges min..max) and, per
round, this checkout's time over the other's. With ``--instructions`` (valgrind's callgrind),
also the instructions per step of each tree's stepping loop: the difference of two run
lengths (300 and 1500 steps), which the machine's load does not move.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from bench_env import load_average, machine  # noqa: E402

from cruisefmu.studies.docs_sections import write_section  # noqa: E402

DOC = ROOT / "docs" / "benchmarks.md"
SCENARIO = ROOT / "scenarios" / "velocity_step.toml"
METHODS = ("gauss-seidel", "jacobi")

CHILD = r"""
import json, sys, time
from dataclasses import replace
sys.path.insert(0, sys.argv[1])
from cruisefmu.api import load_scenario
from cruisefmu.cosim.master import Master
from cruisefmu.cosim.observers import MemoryRecorder
from cruisefmu.cosim.system import build_system
import cruisefmu
assert cruisefmu.__file__.startswith(sys.argv[1]), cruisefmu.__file__
repeats = int(sys.argv[3])
sc = load_scenario(sys.argv[2])
out = {}
for method in sys.argv[4:]:
    system = build_system(replace(sc, algorithm=replace(sc.algorithm, method=method)))
    Master(system).run([MemoryRecorder()])   # warm-up
    loop, whole = [], []
    for _ in range(repeats):
        m = Master(system)
        m.initialize()
        t = time.perf_counter()
        m.simulate_until(system.scenario.algorithm.stop_time_s)
        loop.append(time.perf_counter() - t)
        m.close()
        t = time.perf_counter()
        state = Master(system).run([MemoryRecorder()])
        whole.append(time.perf_counter() - t)
        assert state.status == "completed", state.message
    out[method] = {"loop": min(loop), "run": min(whole)}
print(json.dumps(out))
"""


COUNTED = r"""
import sys
from dataclasses import replace
sys.path.insert(0, sys.argv[1])
from cruisefmu.api import load_scenario
from cruisefmu.cosim.master import Master
from cruisefmu.cosim.system import build_system
sc = load_scenario(sys.argv[2])
sc = replace(sc, algorithm=replace(sc.algorithm, method=sys.argv[3]))
m = Master(build_system(sc))
m.initialize()
m.simulate_until(int(sys.argv[4]) * sc.algorithm.step_s)
m.close()
"""


def instructions(trees: dict, steps=(300, 1500)) -> dict:
    """{(tree name, method): instructions per step}, two valgrind runs at a time."""
    import os
    import re
    env = {**os.environ, "PYTHONHASHSEED": "0", "OPENBLAS_NUM_THREADS": "1"}
    jobs = [(name, method, n) for name in trees for method in METHODS for n in steps]
    counts = {}
    for k in range(0, len(jobs), 2):
        procs = {job: subprocess.Popen(
            ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable,
             "-c", COUNTED, str(trees[job[0]]), str(SCENARIO), job[1], str(job[2])],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
            for job in jobs[k:k + 2]}
        for job, proc in procs.items():
            err = proc.communicate()[1]
            found = re.search(r"Collected : (\d+)", err)
            if proc.returncode != 0 or not found:
                raise SystemExit(f"valgrind run {job} failed: {err[-800:]}")
            counts[job] = int(found.group(1))
    return {(name, method): (counts[(name, method, steps[1])] - counts[(name, method, steps[0])])
            / (steps[1] - steps[0]) for name in trees for method in METHODS}


def child(tree: Path, repeats: int) -> dict:
    res = subprocess.run([sys.executable, "-c", CHILD, str(tree), str(SCENARIO), str(repeats),
                          *METHODS], capture_output=True, text=True, cwd=ROOT)
    if res.returncode != 0:
        raise SystemExit(f"child for {tree} failed: {res.stderr[-800:]}")
    return json.loads(res.stdout.splitlines()[-1])


def export(rev: str, folder: Path) -> Path:
    archive = subprocess.run(["git", "archive", rev, "cruisefmu"], cwd=ROOT, capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def commit_of(rev: str) -> str:
    return subprocess.run(["git", "rev-parse", "--short", rev], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--against", default="main", help="the other commit (default: main)")
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--instructions", action="store_true",
                   help="also count the instructions per step under valgrind (a few minutes)")
    p.add_argument("--out", type=Path, default=DOC,
                   help="the Markdown file whose section master-loop is written (default "
                        "docs/benchmarks.md)")
    args = p.parse_args(argv)
    this = f"this checkout ({commit_of('HEAD')}{'+' if _dirty() else ''})"
    other = f"{args.against} ({commit_of(args.against)})"
    before = load_average()
    with tempfile.TemporaryDirectory(prefix="cruisefmu_against_") as tmp:
        trees = {this: ROOT, other: export(args.against, Path(tmp))}
        rounds = []
        for k in range(args.rounds):
            order = list(trees) if k % 2 == 0 else list(reversed(trees))
            rounds.append({name: child(trees[name], args.repeats) for name in order})
            print(f"round {k + 1}: " + ", ".join(
                f"{name.split(' ')[0]} {rounds[-1][name]['gauss-seidel']['loop']:.3f} s"
                for name in trees), file=sys.stderr)
        counted = instructions(trees) if args.instructions else None
    lines = [
        f"## The master's loop beside {args.against}'s (`benchmarks/master_loop.py`)", "",
        f"Measured on {time.strftime('%Y-%m-%d %H:%M')}; machine: {machine()}; load average "
        f"{before} before and {load_average()} after (the 2 cores are shared). The velocity "
        f"step, 30 s, 3000 steps, the same FMU files and model code for both trees; "
        f"{args.rounds} rounds of one child process per tree, in turn, the best of "
        f"{args.repeats} repeats in each child; medians over the rounds (ranges min..max), "
        f"ratios per round. Re-run: `.venv/bin/python benchmarks/master_loop.py --against "
        f"{args.against}{' --instructions' if counted else ''}`.", "",
        f"| method | what | {this} | {other} | this / {args.against}, per round |",
        "|---|---|---|---|---|"]
    for method in METHODS:
        for what, label in (("loop", "stepping loop"), ("run", "`Master.run`, every output "
                                                               "recorded")):
            a = [r[this][method][what] for r in rounds]
            b = [r[other][method][what] for r in rounds]
            ratios = [x / y for x, y in zip(a, b)]
            lines.append(f"| {method} | {label} | {_spread(a, 's')} | {_spread(b, 's')} | "
                         f"{statistics.median(ratios):.3f} ({min(ratios):.3f}..{max(ratios):.3f}) |")
        if counted:
            a, b = counted[(this, method)], counted[(other, method)]
            lines.append(f"| {method} | instructions per step (callgrind; 1500 - 300 steps) | "
                         f"{a / 1e3:.1f} k | {b / 1e3:.1f} k | {a / b:.4f} |")
    body = "\n".join(lines) + "\n"
    print(body)
    write_section(args.out, "master-loop", body)
    print(f"wrote the section master-loop of {args.out}", file=sys.stderr)


def _spread(values, unit: str) -> str:
    return f"{statistics.median(values):.3f} {unit} ({min(values):.3f}..{max(values):.3f})"


def _dirty() -> bool:
    return bool(subprocess.run(["git", "status", "--porcelain", "cruisefmu"], cwd=ROOT,
                               capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()
