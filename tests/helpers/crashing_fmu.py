"""A test FMU that kills its process at one point of a sweep: EngineSimple built from a
modified copy of components/ (the shipped FMUs carry no such code), whose fmi2DoStep
sends its own process SIGSEGV while its airspeed input is within 0.5 m/s of
``CRASH_AIRSPEED_MPS``; at every other airspeed it is the shipped engine."""
from __future__ import annotations

import shutil
from pathlib import Path

from cruisefmu.fmu_build.build import build

ROOT = Path(__file__).resolve().parents[2]
CRASH_AIRSPEED_MPS = 56.0

PATCH = f'''

def _crashing(do_step):
    """A test build only (tests/helpers/crashing_fmu.py): SIGSEGV near {CRASH_AIRSPEED_MPS} m/s."""
    def step(self, current_time, step_size):
        if abs(self.airspeed_mps - {CRASH_AIRSPEED_MPS!r}) < 0.5:
            import os
            import signal
            os.kill(os.getpid(), signal.SIGSEGV)
        return do_step(self, current_time, step_size)
    return step


EngineSimple.do_step = _crashing(EngineSimple.do_step)
'''


def build_crashing_engine(dest: Path) -> Path:
    """dest/EngineSimple.fmu, the crashing build (its own bundle name and GUID)."""
    source = Path(dest) / "components"
    shutil.copytree(ROOT / "components", source, ignore=shutil.ignore_patterns("__pycache__"))
    slave = source / "slaves" / "engine_simple.py"
    slave.write_text(slave.read_text() + PATCH)
    (fmu,) = build(Path(dest) / "fmus", only=("EngineSimple",), components_dir=source)
    return fmu
