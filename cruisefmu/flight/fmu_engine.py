"""An engine given only as an FMU, behind the model interface ``evaluate``.

So trim, linearization and the autopilot design can run against any engine FMU
with the common ports (inputs throttle_norm, airspeed_mps, altitude_m; output
thrust_N; optional parameter throttle_start_norm, optional outputs
power_available_W and propeller_efficiency_norm), FMI 2.0 or FMI 3.0. The FMU is held
in initialization mode and queried there: inputs (and the throttle actuator's
start position when it has one) are set and the outputs read, which FMI 2.0 and 3.0
allow for outputs depending on inputs. Each query is a few FMI calls.
"""

from __future__ import annotations

import shutil
import tempfile
from typing import Any

from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from cruisefmu_components.engines import EngineOutput, check_inputs
from cruisefmu_components.ports import (
    ENGINE_INPUTS,
    ENGINE_OUTPUTS,
    ENGINE_REQUIRED,
    ENGINE_THROTTLE_START,
    names,
)

from ..cosim.archive import unpack_fmu
from ..cosim.python_host import carried_interpreter
from ..cosim.system import read_fmu
from ..errors import UserError


class FmuEngine:
    def __init__(self, path):
        info = read_fmu(path, "engine", f"--engine-fmu {path}")  # its archive and XML checked
        md: Any = info.description  # fmpy's ModelDescription (fmpy has no types)
        self.variables = info.variables
        for name in ENGINE_REQUIRED:
            if name not in self.variables:
                raise UserError(
                    f"{path}: engine FMU has no variable {name!r} "
                    "(expected the engine port contract, see README)"
                )
        self.path = path
        self._dir = tempfile.mkdtemp(prefix="cruisefmu_fmu_")
        try:
            unpack_fmu(path, self._dir, leave=carried_interpreter)
        except BaseException:
            shutil.rmtree(self._dir, ignore_errors=True)
            raise
        fmi3 = md.fmiVersion.startswith("3.")
        self.fmu = (FMU3Slave if fmi3 else FMU2Slave)(
            guid=md.guid,
            unzipDirectory=self._dir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="engine",
        )
        self.fmu.instantiate()
        if fmi3:
            self.fmu.enterInitializationMode(startTime=0.0)
            self._set, self._get = self.fmu.setFloat64, self.fmu.getFloat64
        else:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
            self._set, self._get = self.fmu.setReal, self.fmu.getReal
        inputs = list(names(ENGINE_INPUTS))  # throttle, airspeed, altitude: evaluate's order
        if ENGINE_THROTTLE_START in self.variables:
            inputs.append(ENGINE_THROTTLE_START)
        self._in = [self.variables[n].valueReference for n in inputs]
        outs = names(ENGINE_OUTPUTS)[:3]  # thrust, power available, efficiency
        self._out_names = [n for n in outs if n in self.variables]
        self._out = [self.variables[n].valueReference for n in self._out_names]

    def evaluate(
        self, throttle_norm: float, airspeed_mps: float, altitude_m: float
    ) -> EngineOutput:
        check_inputs(throttle_norm, airspeed_mps, altitude_m)
        values = [throttle_norm, airspeed_mps, altitude_m, throttle_norm][: len(self._in)]
        self._set(self._in, values)
        out = dict(zip(self._out_names, self._get(self._out), strict=True))
        return EngineOutput(
            out["thrust_N"],
            out.get("power_available_W", float("nan")),
            out.get("propeller_efficiency_norm", float("nan")),
        )

    def close(self) -> None:
        try:  # held in initialization mode: FMI 2.0 and 3.0 allow no terminate there
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self._dir, ignore_errors=True)
