"""The design file: what ``cruisefmu design`` writes and ``cruisefmu paper`` flies.

``[parameters]`` holds the Autopilot FMU's parameters (a scenario loads it with
``parameter_file = ...``); ``[design]`` and its tables record how they were made: the
engine and cruise point, the tuning, the measured steps, margins and velocity step, the
criteria, the optimizer's outcome and the closed-loop poles.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

from ...errors import UserError
from ...provenance import REPOSITORY_ROOT

if TYPE_CHECKING:
    from .optimizer import Design

#: the designs shipped with the project (scenarios fly them, ``cruisefmu paper`` reads them)
SHIPPED_DESIGNS = REPOSITORY_ROOT / "scenarios" / "designs"

RECORD_TABLES = ("tuning", "gamma_step", "speed_step", "gamma_loop_margins",
                 "speed_loop_margins", "velocity_step", "bandwidths", "criteria", "optimizer")


def file_name(engine: str) -> str:
    """The design file of an engine model in a designs folder: ``autopilot_<engine>.toml``."""
    return f"autopilot_{engine}.toml"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else repr(v))
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def design_record(d: Design) -> dict:
    """Everything the report needs, JSON-ready."""
    return {"engine": d.engine, "trim": d.point.as_dict(), "tuning": asdict(d.tuning),
            "gamma_step": asdict(d.gamma_step), "speed_step": asdict(d.speed_step),
            "gamma_loop_margins": asdict(d.gamma_margins), "speed_loop_margins": asdict(d.speed_margins),
            "velocity_step": asdict(d.velocity_step), "bandwidths": d.bandwidths,
            "criteria": asdict(d.criteria), "closed_loop_poles": [[z.real, z.imag] for z in d.poles],
            "optimizer": d.optimizer}


def write_design(d: Design, path) -> None:
    """The design as a parameter file for the Autopilot FMU ([parameters]) plus a report table."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# Autopilot design for the {d.engine} engine, written by `cruisefmu design`.",
             "# [parameters] are the Autopilot FMU's parameters (scenario: parameter_file = ...).",
             "", "[parameters]"]
    lines += [f"{k} = {_toml_value(float(v))}" for k, v in asdict(d.params).items()]
    rec = design_record(d)
    lines += ["", "[design]", f"engine = {_toml_value(d.engine)}",
              f"airspeed_mps = {_toml_value(d.point.airspeed_mps)}",
              f"altitude_m = {_toml_value(d.point.altitude_m)}"]
    for table in RECORD_TABLES:
        lines += ["", f"[design.{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in rec[table].items()]
    lines += ["", "[design.closed_loop_poles]",
              "real = [" + ", ".join(repr(z[0]) for z in rec["closed_loop_poles"]) + "]",
              "imag = [" + ", ".join(repr(z[1]) for z in rec["closed_loop_poles"]) + "]", ""]
    path.write_text("\n".join(lines), encoding="utf-8")


def read_design_record(path) -> dict:
    """The [design.*] tables of a design file in the layout of ``design_record``, and its
    [parameters]."""
    doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    d = doc["design"]
    rec = {k: v for k, v in d.items() if isinstance(v, dict)}
    rec["engine"] = d["engine"]
    poles = rec.pop("closed_loop_poles")
    rec["closed_loop_poles"] = [list(z) for z in zip(poles["real"], poles["imag"])]
    rec["parameters"] = doc["parameters"]
    return rec


def read_parameters(path) -> dict:
    """The [parameters] table of a design file (the Autopilot FMU's parameters), or a
    one-line UserError naming the file."""
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))["parameters"]
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, KeyError) as exc:
        raise UserError(f"{path}: not a design file ({exc})") from None
