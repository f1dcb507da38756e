"""A tiny test FMU that closes an algebraic loop with ours (never shipped): an airspeed
sensor disturbed by the longitudinal load factor,

    airspeed_measured_mps = airspeed_mps + gain_mps * load_factor_x   (direct feedthrough)

Wired between the Airframe and the engine (airframe.airspeed_mps and load_factor_x in,
engine.airspeed_mps out), it closes the loop engine.thrust_N -> airframe.thrust_N ->
airframe.load_factor_x -> sensor -> engine.airspeed_mps -> engine.thrust_N, every link
direct feedthrough. Built with the project's own build from a copy of components/ whose
``slaves/engine_simple.py`` holds this slave (``build_sensor``), so it runs on the same
runtime as the shipped FMUs and nothing of it is in them."""
from __future__ import annotations

import shutil
from pathlib import Path

SENSOR_SOURCE = '''"""Test FMU (not shipped): airspeed_measured_mps = airspeed_mps + gain_mps * load_factor_x."""
from .base import ModelSlave


class EngineSimple(ModelSlave):
    description = "Test sensor: the airspeed plus gain_mps times the longitudinal load factor"
    feedthrough = {"airspeed_measured_mps": ("airspeed_mps", "load_factor_x")}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.input("airspeed_mps", 54.0, "True airspeed")
        self.input("load_factor_x", 0.0, "Body x load factor")
        self.parameter("gain_mps", 1.0, "Airspeed error per unit load factor", -100.0, 100.0)
        self.output("airspeed_measured_mps", "Measured airspeed")

    def compute_outputs(self):
        return {"airspeed_measured_mps": self.airspeed_mps + self.gain_mps * self.load_factor_x}
'''


def build_sensor(folder: Path) -> Path:
    """The sensor FMU (``folder``/EngineSimple.fmu, its model a sensor)."""
    from cruisefmu.fmu_build.build import build
    components = folder / "components"
    shutil.copytree(Path(__file__).resolve().parents[2] / "components", components,
                    ignore=shutil.ignore_patterns("__pycache__"))
    (components / "slaves" / "engine_simple.py").write_text(SENSOR_SOURCE)
    (fmu,) = build(folder / "fmus", only=("EngineSimple",), components_dir=components)
    return fmu
