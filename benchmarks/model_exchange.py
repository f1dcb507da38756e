"""The model-exchange algorithm against Gauss-Seidel, and CVODE against scipy's solvers;
writes the accuracy section of docs/master.md and the Model Exchange section of
docs/benchmarks.md (not a test: tests/test_exchange_doc.py checks the accuracy numbers).

    .venv/bin/cruisefmu build && .venv/bin/python benchmarks/model_exchange.py [--rounds 3]

The closed-loop velocity step (scenarios/velocity_step.toml with its shipped design, 30 s):
model-exchange at rtol = atol = 1e-4 .. 1e-10 and Gauss-Seidel at 0.01 s, each against the
continuous closed loop (``cruisefmu.studies.exchange``): errors, right-hand sides, solver
steps, and the wall time of each run (``simulate`` from the FMU files to the samples in
memory, the runs in turn, medians over ``--rounds``). Then the same run with the solver
behind model-exchange replaced by scipy's LSODA, BDF and RK45 (benchmarks/scipy_solver.py:
each stepped across the communication points, its events located on the dense output) at
the default tolerances: wall times side by side, right-hand sides, errors.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from bench_env import fmus_missing, load_average, machine, rounds_of  # noqa: E402

from cruisefmu.api import load_scenario  # noqa: E402
from cruisefmu.cosim.algorithms import ALGORITHMS  # noqa: E402
from cruisefmu.studies.docs_sections import write_section  # noqa: E402
from cruisefmu.studies.exchange import SIGNALS, accuracy, accuracy_markdown, reference, run  # noqa: E402

MASTER, BENCHMARKS = ROOT / "docs" / "master.md", ROOT / "docs" / "benchmarks.md"
SECTION = "accuracy-model-exchange"
SOLVERS_SECTION = "model-exchange-solvers"
SCENARIO = ROOT / "scenarios" / "velocity_step.toml"
TOLERANCES = (1e-4, 1e-6, 1e-8, 1e-10)
SCIPY = {f"scipy {m}, stepped": f"scipy_solver:{m.capitalize()}" for m in ("LSODA", "BDF", "RK45")}
SCIPY.update({f"scipy solve_ivp {m}, per communication interval": f"scipy_solver:Ivp{m.capitalize()}"
              for m in ("LSODA", "BDF", "RK45")})


def _e(value: float) -> str:
    return f"{value:.2e}".replace("e-0", "e-").replace("e+00", "")


def solvers(sc, rounds: int) -> str:
    """CVODE and scipy's methods behind model-exchange, and Gauss-Seidel: the table."""
    runs = {"CVODE (model-exchange)": "model-exchange", "Gauss-Seidel, h = 0.01 s": "gauss-seidel"}
    for k, (label, target) in enumerate(SCIPY.items()):
        ALGORITHMS[f"model-exchange-scipy-{k}"] = target
        runs[label] = f"model-exchange-scipy-{k}"
    walls: dict = {label: [] for label in runs}
    results = {}
    for _ in range(rounds):
        for label, method in runs.items():
            results[label], wall = run(sc, method)
            walls[label].append(wall)
    ref = reference(results["CVODE (model-exchange)"])
    cvode = statistics.median(walls["CVODE (model-exchange)"])
    lines = ["| solver behind the run | wall (s) | against CVODE | right-hand sides | indicator "
             "evaluations | V error (m/s) | γ error (deg) |", "|---|---|---|---|---|---|---|"]
    for label in runs:
        r, wall = results[label], statistics.median(walls[label])
        errors = [float(abs(r[n] - ref[SIGNALS[n][3]]).max()) * SIGNALS[n][2]
                  for n in ("airframe.airspeed_mps", "airframe.flight_path_rad")]
        rhs, roots = (r.algorithm_report.get(k, "-") for k in ("rhs_evaluations",
                                                                "root_evaluations"))
        lines.append(f"| {label} | {wall:.2f} | {wall / cvode:.2f} | {rhs} | {roots} | "
                     f"{_e(errors[0])} | {_e(errors[1])} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=3)
    args = p.parse_args(argv)
    if fmus_missing():
        raise SystemExit(1)
    before = load_average()
    sc = load_scenario(SCENARIO)
    rounds = rounds_of(args.rounds, lambda: accuracy(sc, TOLERANCES))
    walls = {r.label: statistics.median(rs[i].wall_time_s for rs in rounds)
             for i, r in enumerate(rounds[0])}
    duration = sc.algorithm.stop_time_s - sc.algorithm.start_time_s
    head = (f"Measured by `benchmarks/model_exchange.py` on {time.strftime('%Y-%m-%d')}; machine: "
            f"{machine()}; load average {before} before and {{after}} after (the wall times are "
            f"medians of {args.rounds} rounds; the errors do not depend on the machine). Re-run: "
            "`.venv/bin/python benchmarks/model_exchange.py`.")
    table = solvers(sc, args.rounds)
    after = load_average()
    write_section(MASTER, SECTION, "\n".join([head.format(after=after), "",
                                              accuracy_markdown(rounds[0], duration, walls)]))
    write_section(BENCHMARKS, SOLVERS_SECTION, "\n".join([
        head.format(after=after), "", f"The velocity step, {duration:g} s, the default "
        "tolerances (rtol = atol = 1e-6) for every error-controlled run; errors against the "
        "continuous closed loop:", "", table]) + "\n")
    print(f"wrote the sections {SECTION} of {MASTER} and {SOLVERS_SECTION} of {BENCHMARKS}")


if __name__ == "__main__":
    main()
