"""How many cases one Dask task carries (docs/sweeps.md, "Short runs, batched").

Every task costs the scheduler, the transport and the client a fixed time (8 to 10 ms on
this project's machine, docs/benchmarks.md "Sweep scaling") and the scheduler hands the
tasks out one at a time, so runs of a tenth of a second would leave most of a large cluster
waiting for it. A task therefore carries ``cases_per_task`` cases, chosen from the measured
time of one run:

1. that fixed cost at most ``OVERHEAD_SHARE`` (5 %) of the task's runs;
2. with every worker busy, the scheduler busy at most ``SCHEDULER_SHARE`` (a fifth) of the
   time: ``workers`` tasks every ``batch x run`` seconds, each costing it ``TASK_COST_S`` (or
   the cost the sweep measured on its first tasks). The first tasks then all start within a
   fifth of a task's time, so a sweep of ``TASKS_PER_WORKER`` tasks per worker loses at most
   1 - 4 / 4.2, 5 %, to the scheduler;
3. but at least ``TASKS_PER_WORKER`` tasks per worker while the cases allow, so the last
   tasks do not leave workers idle.
"""

from __future__ import annotations

import math

TASK_COST_S = 0.010  # the scheduler's, transport's and client's time per task, s
OVERHEAD_SHARE = 0.05
SCHEDULER_SHARE = 0.2
TASKS_PER_WORKER = 4


def cases_per_task(run_s: float, workers: int, cases: int, task_cost_s: float = TASK_COST_S) -> int:
    """Cases per task for runs of ``run_s`` seconds each on ``workers`` workers with
    ``cases`` left to run (1 when the run time is unknown)."""
    if not (math.isfinite(run_s) and run_s > 0.0) or cases < 1 or workers < 1:
        return 1
    needed = max(
        task_cost_s / (OVERHEAD_SHARE * run_s), workers * task_cost_s / (SCHEDULER_SHARE * run_s)
    )
    balance = cases // (TASKS_PER_WORKER * workers)
    return max(1, min(math.ceil(needed), balance))


def batches(items: list, size: int) -> list[list]:
    """``items`` in consecutive lists of ``size`` (the last one shorter)."""
    return [items[i : i + size] for i in range(0, len(items), size)]
