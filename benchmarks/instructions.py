"""Work of the stepping loop counted in instructions, run under valgrind (callgrind) by
run_benchmarks.py: unlike wall time, the count does not move with the machine's load.

    valgrind --tool=callgrind python benchmarks/instructions.py {cosim,floor,none} STEPS

Both modes set up everything first (FMUs instantiated and initialized, the floor's trim
and engine built, one short floor run); ``none`` stops there, so subtracting two step
counts leaves the instructions of the extra steps alone.
"""
from __future__ import annotations

import sys
import tomllib
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from components.autopilot import AutopilotParams  # noqa: E402
from components.engines import make_engine  # noqa: E402
from cruisefmu.master import Master  # noqa: E402
from cruisefmu.monolithic import simulate_closed_loop  # noqa: E402
from cruisefmu.plant import Aircraft  # noqa: E402
from cruisefmu.scenario import load  # noqa: E402
from cruisefmu.system import build_system  # noqa: E402
from cruisefmu.trim import trim  # noqa: E402


def main(mode: str, steps: int) -> None:
    sc = load(ROOT / "scenarios" / "velocity_step.toml")
    system = build_system(sc)
    h = sc.algorithm.step_s
    design = tomllib.loads((ROOT / "scenarios" / "designs" / "autopilot_complex.toml")
                           .read_text())["parameters"]
    point = trim(Aircraft.with_engine("complex"), 54.0, 2438.0)
    p = replace(AutopilotParams(**design), alpha_trim_rad=point.alpha_rad,
                theta_trim_rad=point.theta_rad, elevator_trim_rad=point.elevator_rad,
                throttle_trim_norm=point.throttle_norm)
    engine = make_engine("complex")
    master = Master(system)
    master.instantiate()
    master.initialize()
    simulate_closed_loop(engine, point, p, lambda t: 58.0, lambda t: 0.0, duration_s=2 * h)
    if mode == "cosim":
        for k in range(steps):
            master.apply_events(k * h)
            master.step(k * h, h)
    elif mode == "floor":
        simulate_closed_loop(engine, point, p, lambda t: 58.0 if t >= 1.0 - 1e-9 else 54.0,
                             lambda t: 0.0, duration_s=steps * h)
    master.close()


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
