"""Work of the stepping loop counted in instructions, run under valgrind (callgrind) by
run_benchmarks.py: unlike wall time, the count does not move with the machine's load.

    valgrind --tool=callgrind python benchmarks/instructions.py {cosim,floor,none} STEPS

Both modes set up everything first (FMUs instantiated and initialized, the floor's trim
and engine built, one short floor run); ``none`` stops there, so subtracting two step
counts leaves the instructions of the extra steps alone.
"""
from __future__ import annotations

import sys

from run_benchmarks import SCENARIOS, floor_case  # noqa: E402  (puts the project on sys.path)

from cruisefmu.cosim.master import Master  # noqa: E402
from cruisefmu.api import load_scenario as load  # noqa: E402
from cruisefmu.cosim.system import build_system  # noqa: E402


def main(mode: str, steps: int) -> None:
    sc = load(SCENARIOS / "velocity_step.toml")
    h = sc.algorithm.step_s
    run_floor = floor_case()
    master = Master(build_system(sc))
    master.instantiate()
    master.initialize()
    run_floor(2 * h)
    if mode == "cosim":
        master.simulate_until(steps * h)
    elif mode == "floor":
        run_floor(steps * h)
    master.close()


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
