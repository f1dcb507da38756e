"""The design file: what ``cruisefmu design`` writes and ``cruisefmu paper`` flies.

``[parameters]`` holds the Autopilot FMU's parameters (a scenario loads it with
``parameter_file = ...``); ``[design]`` and its tables record how they were made: the
engine and cruise point, the tuning, the measured steps, margins and velocity step, the
criteria, the optimizer's outcome and the closed-loop poles.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ...cosim.scenario_file import read_toml
from ...errors import OutputError, UserError, os_reason
from ...shipped import FOLDERS
from ...shipped import root as shipped_root

if TYPE_CHECKING:
    from .optimizer import Design

#: the designs shipped with the project (scenarios fly them, ``cruisefmu paper`` reads them)
SHIPPED_DESIGNS = shipped_root() / FOLDERS["design"]

# The optimizer's resolution (docs/design.md): COBYLA ends in a trust region of 1e-4, and
# LAPACK's last digits differ by CPU, so a design made again elsewhere can land on a
# neighbour of the shipped one. Within these it is the same design: twice the largest move
# measured between two CPUs (an Intel Xeon and an AMD EPYC: 1.5 % in the simple engine's
# gamma_b1, 0.014 deg in its flight-path phase margin, which sits on its 60 deg bound).
TUNING_RTOL = 3e-2  # each tuning value, relative
MARGIN_ATOL = 0.03  # the flight-path and airspeed loops' margins, dB and deg
STEP_RTOL = 1e-2  # the unit steps' overshoot, rise and settling times, relative

RECORD_TABLES = (
    "tuning",
    "gamma_step",
    "speed_step",
    "gamma_loop_margins",
    "speed_loop_margins",
    "velocity_step",
    "bandwidths",
    "criteria",
    "optimizer",
)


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
    return {
        "engine": d.engine,
        "trim": d.point.as_dict(),
        "tuning": asdict(d.tuning),
        "gamma_step": asdict(d.gamma_step),
        "speed_step": asdict(d.speed_step),
        "gamma_loop_margins": asdict(d.gamma_margins),
        "speed_loop_margins": asdict(d.speed_margins),
        "velocity_step": asdict(d.velocity_step),
        "bandwidths": d.bandwidths,
        "criteria": asdict(d.criteria),
        "closed_loop_poles": [[z.real, z.imag] for z in d.poles],
        "optimizer": d.optimizer,
    }


def write_design(d: Design, path) -> None:
    """The design as a parameter file for the Autopilot FMU ([parameters]) plus a report
    table, replaced whole (through a ``.part`` file): a file-system failure is an
    ``OutputError`` naming the file, the file before kept."""
    path = Path(path)
    lines = [
        f"# Autopilot design for the {d.engine} engine, written by `cruisefmu design`.",
        "# [parameters] are the Autopilot FMU's parameters (scenario: parameter_file = ...).",
        "",
        "[parameters]",
    ]
    lines += [f"{k} = {_toml_value(float(v))}" for k, v in asdict(d.params).items()]
    rec = design_record(d)
    lines += [
        "",
        "[design]",
        f"engine = {_toml_value(d.engine)}",
        f"airspeed_mps = {_toml_value(d.point.airspeed_mps)}",
        f"altitude_m = {_toml_value(d.point.altitude_m)}",
    ]
    for table in RECORD_TABLES:
        lines += ["", f"[design.{table}]"] + [
            f"{k} = {_toml_value(v)}" for k, v in rec[table].items()
        ]
    lines += [
        "",
        "[design.closed_loop_poles]",
        "real = [" + ", ".join(repr(z[0]) for z in rec["closed_loop_poles"]) + "]",
        "imag = [" + ", ".join(repr(z[1]) for z in rec["closed_loop_poles"]) + "]",
        "",
    ]
    tmp = path.with_name(path.name + ".part")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text("\n".join(lines), encoding="utf-8")
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write {exc.filename or tmp}: {os_reason(exc)}") from None


def read_design_record(path) -> dict:
    """The [design.*] tables of a design file in the layout of ``design_record``, and its
    [parameters]; a one-line UserError naming the file otherwise."""
    doc = _load(path)
    try:
        d = doc["design"]
        rec: dict[str, Any] = {k: v for k, v in d.items() if isinstance(v, dict)}
        rec["engine"] = d["engine"]
        poles = rec.pop("closed_loop_poles")
        rec["closed_loop_poles"] = [
            list(z) for z in zip(poles["real"], poles["imag"], strict=False)
        ]
        rec["parameters"] = doc["parameters"]
    except KeyError as exc:
        raise UserError(
            f"{path}: not a design file written by `cruisefmu design` (it has no {exc} key)"
        ) from None
    except (TypeError, AttributeError):
        raise UserError(
            f"{path}: not a design file written by `cruisefmu design` (its "
            "[design] tables are not those `design` writes)"
        ) from None
    return rec


def read_parameters(path) -> dict:
    """The [parameters] table of a design file (the Autopilot FMU's parameters), or a
    one-line UserError naming the file."""
    try:
        return _load(path)["parameters"]
    except KeyError as exc:
        raise UserError(f"{path}: not a design file ({exc})") from None


def _load(path) -> dict:
    """The TOML document of a design file, or a one-line UserError naming the file."""
    return read_toml(Path(path), "design file")


def compare_designs(new: dict, shipped: dict) -> dict:
    """How a design made again (a ``read_design_record``) stands to the shipped one:
    ``identical`` (every parameter bit for bit), ``same`` (within the optimizer's resolution:
    TUNING_RTOL, MARGIN_ATOL, STEP_RTOL), ``largest_tuning_change`` (name, relative change)
    and ``outside``: a line per value beyond its resolution."""
    outside = []
    changes = {}
    for name, old in shipped["tuning"].items():
        value = new["tuning"][name]
        changes[name] = abs(value - old) / abs(old) if old else abs(value)
        if changes[name] > TUNING_RTOL:
            outside.append(f"tuning.{name} {old!r} -> {value!r}")
    for loop in ("gamma_loop_margins", "speed_loop_margins"):
        for name in ("gain_margin_dB", "phase_margin_deg"):
            old, value = shipped[loop][name], new[loop][name]
            if value != old and not abs(value - old) <= MARGIN_ATOL:  # == for infinite margins
                outside.append(f"{loop}.{name} {old!r} -> {value!r}")
    for step in ("gamma_step", "speed_step"):
        for name in ("overshoot", "rise_time_s", "settling_time_s"):
            old, value = shipped[step][name], new[step][name]
            if not abs(value - old) <= STEP_RTOL * abs(old) + 1e-9:
                outside.append(f"{step}.{name} {old!r} -> {value!r}")
    largest = max(changes.items(), key=lambda item: item[1])
    return {
        "identical": new["parameters"] == shipped["parameters"],
        "same": not outside,
        "largest_tuning_change": largest,
        "outside": outside,
    }


def comparison_text(c: dict) -> str:
    """``compare_designs`` in a few words: 'matches bit for bit', 'matches to the
    optimizer's resolution (largest tuning change 0.11 %, weight_speed)' or 'DIFFERS: ...'."""
    if c["identical"]:
        return "matches bit for bit"
    name, change = c["largest_tuning_change"]
    if c["same"]:
        return (
            f"matches to the optimizer's resolution (largest tuning change "
            f"{100 * change:.2g} %, {name})"
        )
    return "DIFFERS: " + "; ".join(c["outside"])
