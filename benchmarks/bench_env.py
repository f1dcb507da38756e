"""What every benchmark script states and checks: the machine, its load, the built FMUs."""
from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def machine() -> str:
    """CPU model, cores, OS and Python, for the heading of a benchmark section."""
    cpu = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f
                        if line.startswith("model name")), cpu)
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def load_average() -> str:
    """'1-min/5-min/15-min' load average now."""
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def fmus_missing() -> bool:
    """True (after saying how to build them) when fmus/ has no built FMUs."""
    if (ROOT / "fmus" / "Airframe.fmu").is_file():
        return False
    print("build the FMUs first: .venv/bin/cruisefmu build", file=sys.stderr)
    return True


def rounds_of(count: int, measure) -> list:
    """``measure()`` (rows with ``errors`` each) ``count`` times, saying so on stderr; the
    rounds. Exits when two rounds' errors differ: they do not depend on the machine."""
    rounds: list = []
    for k in range(count):
        rows = measure()
        if rounds and [r.errors for r in rows] != [r.errors for r in rounds[0]]:
            raise SystemExit("the errors differ between two rounds of the same runs")
        rounds.append(rows)
        print(f"round {k + 1} of {count}", file=sys.stderr)
    return rounds
