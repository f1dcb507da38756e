"""Accuracy of the co-simulation against its cost; writes its section of docs/master.md
(not a test; tests/test_accuracy_doc.py checks the numbers of the section).

    .venv/bin/cruisefmu build && .venv/bin/python benchmarks/accuracy.py [--rounds 3]

The closed-loop velocity step (scenarios/velocity_step.toml with its shipped design, 10 s)
through the master with Gauss-Seidel at h = 0.04 .. 0.0025 s, against the same run at
h = 0.0005 s (``cruisefmu.studies.convergence.closed_loop``): the largest error of airspeed,
flight-path angle, pitch angle, elevator command and throttle position at the communication
points of each step, and the wall time of each run (``simulate``, from the FMU files to the
samples in memory). The errors do not depend on the machine; the wall times are medians over
``--rounds`` rounds, each running every step once in turn.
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
from cruisefmu.studies.convergence import closed_loop, closed_loop_markdown  # noqa: E402
from cruisefmu.studies.docs_sections import write_section  # noqa: E402

DOC = ROOT / "docs" / "master.md"
SECTION = "accuracy-closed-loop"
SCENARIO = ROOT / "scenarios" / "velocity_step.toml"
STEPS = (0.04, 0.02, 0.01, 0.005, 0.0025)
REFERENCE_STEP_S = 0.0005
DURATION_S = 10.0


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--out", type=Path, default=DOC)
    args = p.parse_args(argv)
    if fmus_missing():
        raise SystemExit(1)
    before = load_average()
    sc = load_scenario(SCENARIO)
    rounds = rounds_of(args.rounds,
                       lambda: closed_loop(sc, STEPS, REFERENCE_STEP_S, DURATION_S)[0])
    walls = {h: statistics.median(r[i].wall_time_s for r in rounds) for i, h in enumerate(STEPS)}
    body = "\n".join([
        f"Measured by `benchmarks/accuracy.py` on {time.strftime('%Y-%m-%d')}; machine: "
        f"{machine()}; load average {before} before and {load_average()} after (the wall "
        f"times are medians of {args.rounds} rounds; the errors do not depend on the machine). "
        "Re-run: `.venv/bin/python benchmarks/accuracy.py`.", "",
        closed_loop_markdown(rounds[0], REFERENCE_STEP_S, DURATION_S, walls)])
    write_section(args.out, SECTION, body)
    print(f"wrote the section {SECTION} of {args.out}")


if __name__ == "__main__":
    main()
