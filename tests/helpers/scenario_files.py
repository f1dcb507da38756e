"""Helpers for the scenario, master, SSP and run-CLI tests (not a test module).

``copy_scenario`` copies a shipped scenario into a temporary folder with its
FMU paths pointing at the session's freshly built FMUs (``fmu_dir``) and, for
the manoeuvres, a placeholder autopilot parameter file under designs/ (the
tests do not depend on the real design, which ``cruisefmu design`` writes).
"""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
SHIPPED = ("cruise", "open_loop", "velocity_step", "flight_path_step", "combined_step")
MANOEUVRES = ("velocity_step", "flight_path_step", "combined_step")

PLACEHOLDER_DESIGN = """# placeholder for the tests: the Autopilot FMU's default gains
[parameters]
k_aileron_phi = 0.5
k_rudder_r = 0.3

[design]
engine = "placeholder"
"""


def point_at(text: str, fmu_dir: Path) -> str:
    return text.replace('"../fmus/', f'"{Path(fmu_dir).as_posix()}/')


def copy_scenario(name: str, dest: Path, fmu_dir: Path, extra: str = "", design: bool = True) -> Path:
    """scenarios/<name>.toml into dest, FMUs from fmu_dir, ``extra`` TOML appended."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    path = dest / f"{name}.toml"
    path.write_text(point_at((SCENARIOS / f"{name}.toml").read_text(encoding="utf-8"), fmu_dir)
                    + extra, encoding="utf-8")
    if design:
        designs = dest / "designs"
        designs.mkdir(exist_ok=True)
        if not (designs / "autopilot_complex.toml").exists():
            (designs / "autopilot_complex.toml").write_text(PLACEHOLDER_DESIGN, encoding="utf-8")
    return path


def write_scenario(dest: Path, text: str, fmu_dir: Path, name: str = "s.toml") -> Path:
    """A scenario from text; '{fmus}' stands for the FMU folder."""
    path = Path(dest) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.replace("{fmus}", Path(fmu_dir).as_posix()), encoding="utf-8")
    return path


OPEN_LOOP = """
name = "ol"
[algorithm]
step_s = 0.01
stop_time_s = 1.0
[instances.airframe]
fmu = "{fmus}/Airframe.fmu"
[instances.engine]
fmu = "{fmus}/EngineComplex.fmu"
[initial]
trim = true
airspeed_mps = 54.0
altitude_m = 2438.0
[[connections]]
from = "airframe.airspeed_mps"
to = "engine.airspeed_mps"
[[connections]]
from = "airframe.altitude_m"
to = "engine.altitude_m"
[[connections]]
from = "engine.thrust_N"
to = "airframe.thrust_N"
"""


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    """``cruisefmu ARGV...`` in this process: (exit status, stdout, stderr)."""
    from cruisefmu.cli import main
    status = main([str(a) for a in argv])
    out = capsys.readouterr()
    return status, out.out, out.err
