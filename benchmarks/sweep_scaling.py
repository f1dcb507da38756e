"""Sweep scaling on Dask: per-task overhead, throughput at 1 and 2 workers, and beyond the
machine's cores with simulated runs, one case per task and batched; writes its section of
docs/benchmarks.md (not a test).

    .venv/bin/python benchmarks/sweep_scaling.py [--runs 40] [--out docs/benchmarks.md]

1. Per-task overhead: tasks that do nothing but return a summary row (about 0.3 kB), and
   rows padded to 100 kB and 1 MB, on a LocalCluster of one single-threaded worker; the time
   per task is the scheduler's, the transport's and the client's share of every run.
2. Real sweep throughput: ``--runs`` trimmed 1 s cruise runs (envelope_trim's cases, both
   engines) with 1 and 2 workers as ``cruisefmu sweep`` runs them (cases per task chosen
   from the first runs), cluster start and warm-up excluded; the median run time.
3. More workers than cores, simulated: tasks that sleep for the measured run time per case
   they carry, on N worker threads (N = 1, 2, 4, ..., 128): what the scheduler sustains when
   the runs themselves cost no CPU of this machine, with one case per task and with the cases
   per task the sweep chooses for N workers (``studies.sweep.batching.cases_per_task``),
   against the ideal N / run time. The tasks return their rows, as the sweep's do.
"""
from __future__ import annotations

import argparse
import csv
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from bench_env import load_average, machine  # noqa: E402


def _row(size_bytes: int) -> dict:
    """A summary row as run_case returns it, padded to about size_bytes."""
    row = {"run_id": "0123456789ab", "engine": "complex", "airspeed_mps": "54.0",
           "trim_throttle": 0.47, "status": "completed", "message": "", "wall_time_s": 0.3}
    row["pad"] = "x" * max(0, size_bytes - 300)
    return row


def _sleep_rows(run_s: float, cases: int, size_bytes: int) -> list[dict]:
    """A simulated task of ``cases`` runs of ``run_s`` each: their rows."""
    time.sleep(run_s * cases)
    return [_row(size_bytes) for _ in range(cases)]


def per_task_overhead(n_tasks: int, sizes=(300, 100_000, 1_000_000)) -> dict:
    """{row size: seconds per task} for tasks that only return a row."""
    from dask.distributed import Client, LocalCluster, as_completed
    out = {}
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as client:
        client.submit(_row, 300).result()  # warm
        for size in sizes:
            n = n_tasks if size < 500_000 else max(50, n_tasks // 10)
            started = time.perf_counter()
            for f in as_completed(client.map(_row, [size] * n, pure=False)):
                f.result()
            out[size] = (time.perf_counter() - started) / n
    return out


def sweep_throughput(n_runs: int) -> dict:
    """{workers: (runs, running seconds, cases per task, median run time s)} for real runs."""
    from cruisefmu.studies.sweep.executor import run_sweep
    from cruisefmu.studies.sweep.spec import load_sweep
    text = (ROOT / "scenarios" / "sweeps" / "envelope_trim.toml").read_text()
    speeds = ", ".join(f"{45.0 + 17.0 * i / max(1, n_runs // 2 - 1):.3f}" for i in range(n_runs // 2))
    text = text.replace('base = "../cruise.toml"', f'base = "{(ROOT / "scenarios" / "cruise.toml").as_posix()}"')
    text = text.replace('"../../fmus/', f'"{(ROOT / "fmus").as_posix()}/')
    text = re.sub(r"grid = \{ start = 45.0.*\}", f"values = [{speeds}]", text)
    text = re.sub(r"grid = \{ start = 0.0.*\}", "values = [0.0]", text)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scaling.toml"
        path.write_text(text)
        sweep = load_sweep(path)
        for workers in (1, 2):
            counts = run_sweep(sweep, Path(tmp) / f"w{workers}", workers=workers, progress=False)
            running = counts["wall_time_s"] - counts.get("cluster_start_s", 0.0)
            with open(Path(tmp) / f"w{workers}" / "summary.csv", newline="") as f:
                run_s = statistics.median(float(r["wall_time_s"]) for r in csv.DictReader(f))
            out[workers] = (counts["completed"], running, counts["cases_per_task"], run_s)
    return out


THREADS = (1, 2, 4, 8, 16, 32, 64, 128)


def simulated_workers(min_cases: int, run_s: float, task_cost_s: float, threads=THREADS) -> dict:
    """{worker threads: (runs/s with one case per task, runs/s batched, cases per task)};
    the batch as the sweep chooses it, from the run time and the task cost measured here."""
    from dask.distributed import Client, LocalCluster, as_completed
    from cruisefmu.studies.sweep.batching import (TASK_COST_S, TASKS_PER_WORKER, batches,
                                                  cases_per_task)
    cost = max(TASK_COST_S, task_cost_s)

    def rate(client, sizes: list) -> float:
        started = time.perf_counter()
        for f in as_completed(client.map(_sleep_rows, [run_s] * len(sizes), sizes,
                                         [300] * len(sizes), pure=False)):
            f.result()
        return sum(sizes) / (time.perf_counter() - started)

    out = {}
    for n in threads:
        with LocalCluster(n_workers=1, threads_per_worker=n, processes=True,
                          dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as client:
            client.submit(_row, 300).result()
            one = rate(client, [1] * max(min_cases, TASKS_PER_WORKER * n))
            # enough cases for the size the sweep would choose on n workers, 4 tasks each
            cases = max(min_cases, TASKS_PER_WORKER * n * cases_per_task(run_s, n, 10 ** 9, cost))
            size = cases_per_task(run_s, n, cases, cost)
            batched = rate(client, [len(b) for b in batches(list(range(cases)), size)])
            out[n] = (one, batched, size)
    return out


def section(overhead: dict, real: dict, simulated: dict, run_s: float, load_before: str) -> str:
    one_rate = real[1][0] / real[1][1]
    per_task = overhead[min(overhead)]
    lines = ["## Sweep scaling (`benchmarks/sweep_scaling.py`)", "",
             f"Measured on {time.strftime('%Y-%m-%d %H:%M')}; machine: {machine()}, shared with "
             f"other jobs; load average (1/5/15 min) {load_before} before and {load_average()} "
             "after.", "",
             "**Per-task overhead** (tasks that only return a row; one worker process, one thread; "
             "scheduler, transport and client, per task):", "",
             "| row returned | time per task |", "|---|---|"]
    lines += [f"| {size / 1000:g} kB | {t * 1000:.2f} ms |" for size, t in overhead.items()]
    lines += ["", f"**Real runs** ({real[1][0]} trimmed 1 s cruise runs of envelope_trim's cases, "
              "as `cruisefmu sweep` runs them; cluster start and warm-up excluded):", "",
              "| workers | runs | running | runs/s | cases per task | median run time |",
              "|---|---|---|---|---|---|"]
    lines += [f"| {w} | {n} | {t:.1f} s | {n / t:.2f} | {k} | {r:.3f} s |"
              for w, (n, t, k, r) in real.items()]
    lines += ["", f"**Simulated workers** (tasks sleeping {run_s:.3f} s, the median run time above, "
              "per case they carry, on N worker threads of one worker process: the scheduler's "
              "part of a sweep without the CPU of the runs; ideal: N / run time; cases per task "
              f"as the sweep chooses them, for a task cost of {max(0.01, per_task) * 1000:.0f} ms, "
              "the overhead above):", "",
              "| worker threads | ideal runs/s | one case per task: runs/s | of ideal | "
              "batched: cases per task | runs/s | of ideal |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {n} | {n / run_s:.0f} | {a:.1f} | {a * run_s / n:.0%} | {k} | {b:.1f} | "
              f"{b * run_s / n:.0%} |" for n, (a, b, k) in simulated.items()]
    ceiling = max(a for a, _, _ in simulated.values())
    two = real[2][0] / real[2][1] if 2 in real else float("nan")
    at64 = simulated.get(64)
    lines += ["", "**Reading.** "
              f"One run costs a worker {run_s:.3f} s; the per-task overhead ({per_task * 1000:.1f} ms "
              f"with a row of 0.3 kB) is {per_task / run_s:.0%} of that. Real runs: "
              f"{one_rate:.2f} runs/s on 1 worker, {two:.2f} on 2 ({two / one_rate:.2f} x): the two "
              "worker processes share the two cores with the scheduler, the client writing the "
              "summary and any other job (see the load above). With one case per task the scheduler "
              f"and one worker process sustain at most {ceiling:.0f} runs/s, whatever the number of "
              "workers: beyond about "
              f"{ceiling * run_s:.0f} workers' worth of runs this short the scheduler's per-task "
              "path, not the workers, bounds a sweep. A task therefore carries several cases when "
              "the runs are short (`cruisefmu sweep` times the first two runs of each worker; "
              "`--batch N` sets it): enough that the per-task overhead stays below 5 % of a task "
              "and the scheduler, with every worker busy, below a fifth of its time "
              "(docs/sweeps.md)" + (f"; at 64 workers that is {at64[2]} cases per task and "
              f"{at64[1] * run_s / 64:.0%} of the ideal throughput, against "
              f"{at64[0] * run_s / 64:.0%} one case per task" if at64 else "") + ". "
              "The result size is the other bound: a summary row is a few hundred bytes "
              f"({per_task * 1000:.0f} ms per task), a 100 kB row costs "
              f"{overhead.get(100_000, per_task) * 1000:.0f} ms and a 1 MB row "
              f"{overhead.get(1_000_000, per_task) * 1000:.0f} ms per task here; a run's time "
              "series (3000 samples x 20 variables, about 0.5 MB) returned to the client, which "
              "writes summary.csv alone, would make the client the bottleneck long before the "
              "workers, so sweeps return rows only. Each worker also loads the FMUs once "
              "(warm_up, 1-2 s) and needs the project installed and the FMU files at the same "
              "paths."]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--tasks", type=int, default=500)
    ap.add_argument("--out", default=str(ROOT / "docs" / "benchmarks.md"))
    args = ap.parse_args()
    load_before = load_average()
    overhead = per_task_overhead(args.tasks)
    print("per task:", {k: f"{v * 1000:.2f} ms" for k, v in overhead.items()})
    real = sweep_throughput(args.runs)
    print("real:", real)
    run_s = real[1][3]
    simulated = simulated_workers(args.runs * 2, run_s, overhead[300])
    print("simulated:", simulated)
    text = section(overhead, real, simulated, run_s, load_before)
    from cruisefmu.studies.docs_sections import write_section
    write_section(args.out, "sweep-scaling", text)
    print(f"wrote its section of {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
