"""One FMU file read for the blueprint (``system``): its archive and model description
checked (``archive.check_fmu``, before fmpy reads the XML), read once per file
(``read_fmu``, cached by path, size and modification time), and what it declares
(``FmuInfo``: variables, units, ranges, direct feedthrough, the interfaces it offers),
with the value types and start values as a connection and ``inspect`` see them.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from fmpy import read_model_description

from ..errors import UserError
from .archive import check_fmu
from .ports import Port
from .toml_input import require_file

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription  # untyped: Any to mypy


@dataclass(frozen=True)
class FmuInfo:
    path: Path
    description: ModelDescription
    variables: dict  # name -> fmpy ScalarVariable
    sha256: str

    @property
    def guid(self) -> str:
        return self.description.guid

    def unit(self, name: str):
        v = self.variables[name]
        if v.unit is not None:
            return v.unit
        return getattr(v.declaredType, "unit", None) if v.declaredType is not None else None

    def outputs(self) -> list[str]:
        return [n for n, v in self.variables.items() if v.causality == "output"]

    def interfaces(self) -> str:
        """What the FMU offers, for ``inspect``: "FMI 2.0 Co-Simulation and Model Exchange
        (15 continuous states, 13 event indicators)"."""
        md = self.description
        kinds = [
            k
            for k, e in (("Co-Simulation", md.coSimulation), ("Model Exchange", md.modelExchange))
            if e
        ]
        text = f"FMI {md.fmiVersion} {' and '.join(kinds)}"
        if md.modelExchange is not None:
            nx, nz = md.numberOfContinuousStates, md.numberOfEventIndicators
            text += (
                f" ({nx} continuous state{'s' * (nx != 1)}, {nz} event indicator{'s' * (nz != 1)})"
            )
        return text

    def inputs(self) -> list[str]:
        return [n for n, v in self.variables.items() if v.causality == "input"]

    def range_text(self, name: str) -> str | None:
        """The range the FMU declares for a variable as written in its modelDescription.xml
        ('[1, 10000] kg', '>= 0 W'), None without min and max."""
        v = self.variables[name]
        low, high = (
            getattr(v, a, None)
            or (getattr(v.declaredType, a, None) if v.declaredType is not None else None)
            for a in ("min", "max")
        )
        if low is None and high is None:
            return None
        text = (
            f"[{low}, {high}]"
            if low is not None and high is not None
            else f">= {low}"
            if low is not None
            else f"<= {high}"
        )
        unit = self.unit(name)
        return f"{text} {unit}" if unit not in (None, "", "1") else text

    def check_value(self, port: Port, value: float, where: str) -> None:
        """UserError unless ``value`` lies within the min/max the FMU declares for the
        variable (FMI 2.0: both inclusive), naming the variable and the range."""
        v = self.variables[port.variable]
        bounds = [
            getattr(v, a, None)
            or (getattr(v.declaredType, a, None) if v.declaredType is not None else None)
            for a in ("min", "max")
        ]
        try:
            low, high = (None if b is None else float(b) for b in bounds)
        except ValueError:  # a non-numeric bound: not ours to judge
            return
        if (low is not None and not value >= low) or (high is not None and not value <= high):
            raise UserError(
                f"{where}: {port}={value!r} is outside its range "
                f"{self.range_text(port.variable)} ({self.path.name})"
            )

    def feedthrough(self) -> dict:
        """output name -> set of input names it depends on directly."""
        inputs = {n for n, v in self.variables.items() if v.causality == "input"}
        result = {}
        for unknown in self.description.outputs:
            deps = unknown.dependencies
            name = unknown.variable.name
            result[name] = inputs if deps is None else {d.name for d in deps if d.name in inputs}
        return result


FLOAT_TYPES = ("Real", "Float64", "Float32")  # FMI 2.0's Real is FMI 3.0's Float64


def value_type(v) -> str:
    """The type a connection compares: Real for FMI 2.0's Real and FMI 3.0's floats."""
    return "Real" if v.type in FLOAT_TYPES else v.type


def start_value(v):
    """A variable's start value as its type's Python value (the model description's text:
    a float for Real and Float64, an int for Integer and Enumeration, a bool for Boolean),
    or None."""
    text = v.start
    if text is None or v.type == "String":
        return text
    try:
        if v.type in FLOAT_TYPES:
            return float(text)
        if v.type == "Boolean":
            return {"true": True, "false": False, "1": True, "0": False}[str(text).strip()]
        return int(text)
    except (KeyError, ValueError):
        return text  # not what FMI allows: shown as written


def variable_rows(info: FmuInfo) -> list[dict]:
    """An FMU's variables: name, causality, variability, type, unit, start (a number for a
    number), description, value_reference, in the model description's order."""
    return [
        {
            "name": name,
            "causality": v.causality,
            "variability": v.variability,
            "type": v.type,
            "unit": info.unit(name) or "",
            "start": start_value(v),
            "description": v.description or "",
            "value_reference": v.valueReference,
        }
        for name, v in info.variables.items()
    ]


# Keyed by path, size and modification time: a sweep worker reads each FMU file once.
@lru_cache(maxsize=64)
def _model_description(path: str, size: int, mtime_ns: int, label: str):
    check_fmu(path, label)  # its archive and XML, before fmpy (lxml) reads it (docs/security.md)
    return read_model_description(path, validate=False)


@lru_cache(maxsize=64)
def _sha256(path: str, size: int, mtime_ns: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_fmu(path: Path, instance: str, where: str | None = None) -> FmuInfo:
    """The model description of an FMU file; ``where`` names the key that gave it (""
    for none: the messages start with the path)."""
    path = Path(path)
    w = f"instance {instance!r}" if where is None else where
    lead = f"{w}: " if w else ""
    require_file(
        path, w, "FMU file", " (run 'cruisefmu build' first)" if path.parent.name == "fmus" else ""
    )
    try:
        stat = path.stat()
        md = _model_description(str(path.resolve()), stat.st_size, stat.st_mtime_ns, str(path))
    except UserError as exc:  # it names the path
        raise UserError(f"{lead}{exc}") from None
    except Exception as exc:  # BadZipFile, KeyError, XML errors; fmpy raises bare Exception
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise UserError(f"{lead}{path} is not a readable FMU ({reason})") from None
    if md.coSimulation is None:
        raise UserError(f"{lead}{path} does not support co-simulation")
    digest = _sha256(str(path.resolve()), stat.st_size, stat.st_mtime_ns)
    return FmuInfo(path, md, {v.name: v for v in md.modelVariables}, digest)
