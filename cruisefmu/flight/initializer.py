"""The flight trim as a co-simulation initializer: ``[initial] trim = true``.

Trims the airframe with the flight model core (Eqs 25-26, ``cruisefmu.flight.trim``)
and asks the engine FMU itself, in initialization mode, for the throttle that gives
the trim thrust. Start values: the airframe's start state and elevator (also as the
command when ``elevator_cmd_rad`` is unconnected), the engine's throttle, and the
autopilot's trim values and references. Connected inputs are left to their
connections; a ``--set`` parameter keeps its value.

No steady flight at the condition is bad input (``TrimError``, a ``UserError``): the
message names the scenario file, the ``initial.*`` keys and what limits the trim (speed,
altitude, power, angle of attack), e.g. an altitude the engine FMU refuses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from cruisefmu_components.ports import (
    AIRFRAME_TRIM_VARIABLES,
    ENGINE_REQUIRED,
    ENGINE_THROTTLE_START,
)

from ..cosim.initializers import Initializer
from ..cosim.instance import FmuCallError
from ..cosim.records import Port
from ..errors import UserError

ROLES = {"airframe": AIRFRAME_TRIM_VARIABLES, "engine": ENGINE_REQUIRED}


@dataclass(frozen=True)
class TrimInitializer(Initializer):
    """Steady flight at ``airspeed_mps``, ``altitude_m`` and ``flight_path_rad``, with
    the instances that play the airframe, the engine and (optionally) the autopilot."""

    airspeed_mps: float
    altitude_m: float
    flight_path_rad: float = 0.0
    airframe: str = "airframe"
    engine: str = "engine"
    autopilot: str | None = "autopilot"
    # "initial." when read from a scenario's [initial] table: messages name its keys
    keys_prefix: str = field(default="", compare=False)

    key = "trim"
    keys = ("airspeed_mps", "altitude_m", "flight_path_deg", "airframe", "engine", "autopilot")

    @classmethod
    def parse(cls, init, instances: dict) -> TrimInitializer:
        roles = {}
        for role in ("airframe", "engine"):
            roles[role] = init.string(role, role)
            if roles[role] not in instances:
                raise init.fail(role, f"an instance name ({', '.join(instances)})", roles[role])
        autopilot = init.table.get("autopilot", "autopilot" if "autopilot" in instances else False)
        if autopilot is False:
            autopilot = None
        elif not isinstance(autopilot, str) or autopilot not in instances:
            raise init.fail(
                "autopilot", f"an instance name ({', '.join(instances)}) or false", autopilot
            )
        return cls(
            init.number("airspeed_mps", positive=True),
            init.number("altitude_m"),
            math.radians(init.number("flight_path_deg", 0.0)),
            roles["airframe"],
            roles["engine"],
            autopilot,
            keys_prefix=f"{init.key}." if init.key else "",
        )

    def as_toml(self) -> dict:
        """The ``[initial]`` keys that give this initializer back."""
        table = {
            "trim": True,
            "airspeed_mps": self.airspeed_mps,
            "altitude_m": self.altitude_m,
            "flight_path_deg": math.degrees(self.flight_path_rad),
            "airframe": self.airframe,
            "engine": self.engine,
        }
        table["autopilot"] = self.autopilot if self.autopilot is not None else False
        return table

    def writes(self, system) -> set:
        """The inputs this initializer sets (none of them then counts as unset)."""
        ports = {Port(self.airframe, "elevator_cmd_rad"), Port(self.engine, "throttle_norm")}
        if self.autopilot is not None:
            ports |= {
                Port(self.autopilot, "airspeed_ref_mps"),
                Port(self.autopilot, "flight_path_ref_rad"),
            }
        return ports

    def check(self, system) -> None:
        where = str(system.scenario.path)
        for role, names in ROLES.items():
            instance = getattr(self, role)
            info = system.fmus[instance]
            missing = [n for n in names if n not in info.variables]
            if missing:
                raise UserError(
                    f"{where}: initial.{role}: instance {instance!r} "
                    f"({info.path.name}) is not an {role} for the trim: "
                    f"no variable {', '.join(missing)}"
                )

    def condition(self, system) -> str:
        """The trim condition as the scenario gave it: ``s.toml: initial.airspeed_mps = 54,
        initial.altitude_m = 2438, initial.flight_path_deg = 0``."""
        gamma = math.degrees(self.flight_path_rad)
        if self.keys_prefix:
            p = self.keys_prefix
            return (
                f"{system.scenario.path}: {p}airspeed_mps = {self.airspeed_mps:g}, "
                f"{p}altitude_m = {self.altitude_m:g}, {p}flight_path_deg = {gamma:g}"
            )
        return (
            f"{system.scenario.path}: TrimInitializer(airspeed_mps={self.airspeed_mps:g}, "
            f"altitude_m={self.altitude_m:g}, flight_path_rad={self.flight_path_rad:g})"
        )

    def start_values(self, master) -> tuple[dict, dict]:
        from .trim import TrimError

        try:
            return self._start_values(master)
        except TrimError as exc:
            raise TrimError(exc.quantity, exc.reason, self.condition(master.system)) from None

    def _start_values(self, master) -> tuple[dict, dict]:
        from cruisefmu_components import airframe as af

        from .solve import bracketed_root
        from .trim import TrimError, check_speed, throttle_for_thrust, trim_airframe

        system, instances = master.system, master.instances
        check_speed(self.airspeed_mps)  # before the engine is asked
        engine = instances[self.engine]
        engine.set("airspeed_mps", self.airspeed_mps)
        engine.set("altitude_m", self.altitude_m)
        has_start = ENGINE_THROTTLE_START in engine.info.variables

        def thrust(throttle: float) -> float:
            engine.set("throttle_norm", throttle)
            if has_start:
                engine.set(ENGINE_THROTTLE_START, throttle)
            return engine.get("thrust_N")

        logged = len(engine.messages)
        try:
            full = thrust(1.0)  # the engine first: its data end before the atmosphere's
        except FmuCallError:  # an FMU that refuses to answer for inputs it does not accept
            _refused(engine, logged)
            raise
        # one that keeps its last outputs, with a warning, when it cannot compute them
        for message in list(engine.messages)[logged:]:
            if message.startswith("[warning]"):
                _refused(engine, logged)
                raise FmuCallError(engine.name, "fmi2GetReal(thrust_N)", 1, message)
        airframe_params = system.parameters[self.airframe]
        params = af.AirframeParams(
            mass_kg=airframe_params.get("mass_kg", af.AirframeParams().mass_kg)
        )
        a = trim_airframe(params, self.airspeed_mps, self.altitude_m, self.flight_path_rad)
        throttle = throttle_for_thrust(
            a.thrust_N, full, self.airspeed_mps, self.altitude_m, self.flight_path_rad
        )
        if abs(thrust(throttle) - a.thrust_N) > 1e-6 * max(1.0, a.thrust_N):  # nonlinear engine
            try:
                throttle = bracketed_root(lambda d: thrust(d) - a.thrust_N, 0.0, 1.0, xtol=1e-14)
            except ValueError:
                raise TrimError(
                    "power",
                    f"power: engine {self.engine!r} gives "
                    f"{thrust(0.0):.6g} N at throttle 0 and {full:.6g} N at 1, no "
                    f"throttle gives the {a.thrust_N:.6g} N needed",
                ) from None
        theta = a.alpha_rad + self.flight_path_rad
        af_, en = self.airframe, self.engine
        values = {
            Port(af_, "airspeed_start_mps"): self.airspeed_mps,
            Port(af_, "alpha_start_rad"): a.alpha_rad,
            Port(af_, "theta_start_rad"): theta,
            Port(af_, "altitude_start_m"): self.altitude_m,
            Port(af_, "elevator_start_rad"): a.elevator_rad,
            Port(en, "throttle_norm"): throttle,
        }
        if has_start:
            values[Port(en, ENGINE_THROTTLE_START)] = throttle
        values[Port(af_, "elevator_cmd_rad")] = a.elevator_rad
        if self.autopilot is not None:
            ap = self.autopilot
            values.update(
                {
                    Port(ap, "airspeed_trim_mps"): self.airspeed_mps,
                    Port(ap, "alpha_trim_rad"): a.alpha_rad,
                    Port(ap, "theta_trim_rad"): theta,
                    Port(ap, "elevator_trim_rad"): a.elevator_rad,
                    Port(ap, "throttle_trim_norm"): throttle,
                    Port(ap, "airspeed_ref_mps"): self.airspeed_mps,
                    Port(ap, "flight_path_ref_rad"): self.flight_path_rad,
                }
            )
        record = {
            "initializer": "trim",
            "airspeed_mps": self.airspeed_mps,
            "altitude_m": self.altitude_m,
            "flight_path_deg": math.degrees(self.flight_path_rad),
            "alpha_deg": math.degrees(a.alpha_rad),
            "theta_deg": math.degrees(theta),
            "elevator_deg": math.degrees(a.elevator_rad),
            "throttle_norm": throttle,
            "thrust_N": a.thrust_N,
            "residual": a.residual,
        }
        kept = {
            p: v
            for p, v in values.items()
            if p.variable in instances[p.instance].info.variables and p not in system.connected
        }
        return kept, record


def _refused(engine, logged: int) -> None:
    """TrimError when the engine's messages since ``logged`` say it does not accept the
    airspeed or altitude of the condition (bad input, not a failed FMU)."""
    from .trim import TrimError

    for message in list(engine.messages)[logged:]:
        reason = message.split(": ", 1)[-1]
        quantity = (
            "altitude"
            if "altitude_m=" in reason
            else "speed"
            if "airspeed_mps=" in reason
            else None
        )
        if quantity is not None:
            raise TrimError(
                quantity,
                f"{quantity}: the engine FMU {engine.info.path.name} "
                f"refuses the condition: {reason.split(': ')[-1]}",
            )
