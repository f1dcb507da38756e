"""Common machinery of the cruisefmu slaves (pythonfmu 0.7).

* Ports are Real variables whose FMI unit follows from the name's suffix
  (``UNIT_SUFFIXES``); ``cruisefmu.build`` writes the units into the XML.
* Outputs are computed on demand from the current inputs and internal state,
  so they are valid right after initialization and reflect direct
  feedthrough (pythonfmu would otherwise serve stale values until doStep).
* The FMU state (``fmi2GetFMUstate``/serialize) holds every variable and the
  internal state returned by ``internal_state``; JSON keeps floats exact.
* Log messages always carry a category and never contain ``%`` (a C host
  would treat it as a printf directive).
"""
from __future__ import annotations

import math
import uuid
from operator import itemgetter
from typing import Any, Callable, Dict, Optional
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

UNIT_SUFFIXES = {
    "_mps": "m/s", "_m": "m", "_rad": "rad", "_radps": "rad/s", "_N": "N", "_W": "W",
    "_norm": "1", "_s": "s", "_kg": "kg", "_kgm2": "kg.m2", "_m2": "m2", "_per_s": "1/s",
}


BASE_UNITS = {  # FMI 2.0 BaseUnit exponents of each unit used
    "m/s": {"m": 1, "s": -1}, "m": {"m": 1}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3}, "1": {}, "s": {"s": 1},
    "kg": {"kg": 1}, "kg.m2": {"kg": 1, "m": 2}, "m2": {"m": 2}, "1/s": {"s": -1},
}


def unit_of(name: str) -> str:
    """FMI unit of a port named with an SI suffix; dimensionless otherwise."""
    for suffix in sorted(UNIT_SUFFIXES, key=len, reverse=True):
        if name.endswith(suffix):
            return UNIT_SUFFIXES[suffix]
    return "1"


class InputError(ValueError):
    """An input or parameter value the model cannot accept (becomes fmi2Discard)."""


class Terminated(Exception):
    """An event of the model ends the simulation (the airframe's ground contact): the slave
    sets ``terminated`` (the host reads it with fmi2GetBooleanStatus(fmi2Terminated)), logs
    the message once and this and every later doStep return fmi2Discard."""


class ModelSlave(Fmi2Slave):
    """Base of every cruisefmu slave; subclasses declare ports in ``__init__``."""

    author = "cruisefmu"
    license = "MIT"

    # output name -> input names it depends on directly; None = every input
    feedthrough: Optional[Dict[str, tuple]] = None

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.units: Dict[str, Optional[str]] = {}
        self._dirty = True
        self._running = False
        self._outputs: Dict[str, float] = {}
        self._real_table = None
        self._names = None
        self._readers: Dict[tuple, tuple] = {}  # getReal value references -> _reader()
        self._last_set_vrs = None
        self._derived_dirty = True
        self._failed: Optional[str] = None
        # True once an event of the model ended the simulation (see Terminated); a new
        # instance (pythonfmu's fmi2Reset builds one) starts False again
        self.terminated: bool = False
        self._terminated_message = ""
        self.parameters_changed = True  # set by a setReal of a parameter; slaves may cache on it
        self._maybe_nonfinite = False  # set once a NaN or inf may have been set
        self.inputs_changed = True  # set by every setReal; a slave may keep what it derived
        # from its inputs (validation, errors) until then

    # ------------------------------------------------------------------ ports
    def _add(self, name: str, value: float, causality, description: str, variability=None,
             initial=None, getter: Optional[Callable[[], float]] = None, unit="suffix") -> None:
        setattr(self, name, float(value))
        self.units[name] = unit_of(name) if unit == "suffix" else unit

        def setter(v, _name=name):
            setattr(self, _name, float(v))
            self._dirty = self.inputs_changed = True
            self.parameters_changed = self._maybe_nonfinite = True

        self.register_variable(Real(name, causality=causality, description=description,
                                    variability=variability, initial=initial,
                                    getter=getter, setter=setter), nested=False)

    def parameter(self, name: str, value: float, description: str) -> None:
        self._add(name, value, Fmi2Causality.parameter, description, Fmi2Variability.fixed,
                  Fmi2Initial.exact)

    def tunable(self, name: str, value: float, description: str, unit="suffix") -> None:
        self._add(name, value, Fmi2Causality.parameter, description, Fmi2Variability.tunable,
                  Fmi2Initial.exact, unit=unit)

    def input(self, name: str, value: float, description: str) -> None:
        self._add(name, value, Fmi2Causality.input, description, Fmi2Variability.continuous)

    def output(self, name: str, description: str) -> None:
        self._outputs[name] = 0.0
        self.units[name] = unit_of(name)
        self.register_variable(Real(name, causality=Fmi2Causality.output, description=description,
                                    variability=Fmi2Variability.continuous,
                                    getter=lambda _n=name: self._output(_n)), nested=False)

    # ------------------------------------------------------------ fast FMI access
    # Outputs named in ``derived_outputs`` are computed by ``compute_derived_outputs``
    # only when a getReal asks for one of them (the airframe's load factors need a
    # force evaluation that its other outputs do not).
    derived_outputs: tuple = ()

    def _reader(self, vrs) -> tuple:
        """(read, derived) for this list of value references: ``read()`` returns their
        values as a list; ``derived`` tells whether a derived output is among them.
        Built once per distinct list (the master asks for the same few at every step)."""
        table = self._real_table
        if table is None:
            derived = set(self.derived_outputs)
            table = self._real_table = {
                vr: (v.name, 0 if v.causality != Fmi2Causality.output else
                     2 if v.name in derived else 1)
                for vr, v in self.vars.items() if isinstance(v, Real)}
        entries = [table[vr] for vr in vrs]  # KeyError: not a Real
        names = [name for name, _ in entries]
        kinds = {kind > 0 for _, kind in entries}
        if len(names) == 1:
            read_one = itemgetter(names[0])
            source = self._outputs if entries[0][1] else self.__dict__
            read = lambda: [read_one(source)]  # noqa: E731
        elif len(kinds) == 1:  # all outputs or all other variables: one C-level getter
            read_many = itemgetter(*names)
            source = self._outputs if kinds == {True} else self.__dict__
            read = lambda: list(read_many(source))  # noqa: E731
        else:
            outputs, d = self._outputs, self.__dict__
            read = lambda: [outputs[n] if k else d[n] for n, k in entries]  # noqa: E731
        return read, any(kind == 2 for _, kind in entries)

    def get_real(self, vrs):
        """pythonfmu's get_real without a Python call per variable: outputs are
        refreshed once, then read from the cache."""
        if self._dirty:
            self._refresh()
        key = tuple(vrs)
        reader = self._readers.get(key)
        if reader is None:
            try:
                reader = self._reader(vrs)
            except KeyError:
                return super().get_real(vrs)  # not a Real: pythonfmu's own error
            if len(self._readers) < 64:
                self._readers[key] = reader
        if reader[1] and self._derived_dirty:
            self._refresh_derived()
        return reader[0]()

    def set_real(self, vrs, values):
        if vrs != self._last_set_vrs:
            names = self._names
            if names is None:
                names = self._names = {vr: v.name for vr, v in self.vars.items()
                                       if isinstance(v, Real) and v.causality != Fmi2Causality.output}
                self._parameter_vrs = {vr for vr, v in self.vars.items()
                                       if v.causality == Fmi2Causality.parameter}
            try:
                self._last_set_names = [names[vr] for vr in vrs]
            except KeyError:
                return super().set_real(vrs, values)  # an output or not a Real: pythonfmu's error
            self._last_set_vrs = list(vrs)
            self._last_set_parameters = not self._parameter_vrs.isdisjoint(vrs)
        # the C side passes Python floats; plain attributes, so the instance dict is updated
        self.__dict__.update(zip(self._last_set_names, values))
        total = sum(values)
        if total - total != 0.0:  # a NaN or inf among them (or an overflow of huge values)
            self._maybe_nonfinite = True  # from now on ``finite`` checks for real
        self._dirty = self.inputs_changed = True
        if self._last_set_parameters:
            self.parameters_changed = True

    def _refresh(self) -> None:
        try:
            self._outputs.update(self.compute_outputs())
            self._dirty = False
            self._derived_dirty = True
        except Exception as exc:  # noqa: BLE001 - an escape would be fmi2Fatal  # keep the last valid outputs
            # (an exception escaping to pythonfmu would be fmi2Fatal for the instance)
            self.warn(str(exc))

    def _refresh_derived(self) -> None:
        try:
            self._outputs.update(self.compute_derived_outputs())
            self._derived_dirty = False
        except Exception as exc:  # noqa: BLE001 - keep the last valid outputs
            self.warn(str(exc))

    def _output(self, name: str) -> float:
        if self._dirty:
            self._refresh()
        if self._derived_dirty and name in self.derived_outputs:
            self._refresh_derived()
        return self._outputs[name]

    # ------------------------------------------------------------ model description
    def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
        """pythonfmu's XML plus what it leaves out: units, UnitDefinitions,
        output dependencies, InitialUnknowns, state capabilities, a GUID
        derived from the bundled code (so a build is reproducible)."""
        options = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True, **model_options}
        root = super().to_xml(options)
        bundle = (__package__ or "components").split(".")[0]
        root.set("guid", "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, f"cruisefmu:{bundle}:{self.modelName}"))
        variables = root.find("ModelVariables")
        index = {}
        used = set()
        for i, sv in enumerate(variables, start=1):
            name = sv.get("name")
            index[name] = i
            unit = self.units.get(name)
            if unit is not None:
                sv[0].set("unit", unit)
                used.add(unit)
        units = Element("UnitDefinitions")
        for unit in sorted(used):
            u = SubElement(units, "Unit", name=unit)
            if BASE_UNITS[unit]:
                SubElement(u, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[unit].items()})
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, units)
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        inputs = [n for n, v in ((v.name, v) for v in self.vars.values())
                  if v.causality == Fmi2Causality.input]
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        for v in self.vars.values():
            if v.causality != Fmi2Causality.output:
                continue
            deps = inputs if self.feedthrough is None else self.feedthrough.get(v.name, ())
            attrs = {"index": str(index[v.name]),
                     "dependencies": " ".join(str(index[d]) for d in deps)}
            if deps:
                attrs["dependenciesKind"] = " ".join("dependent" for _ in deps)
            SubElement(outputs, "Unknown", attrs)
            SubElement(initial, "Unknown", {"index": str(index[v.name])})
        return root

    # ------------------------------------------------------------ to override
    def compute_outputs(self) -> Dict[str, float]:
        """Outputs from the current inputs, parameters and internal state."""
        raise NotImplementedError

    def compute_derived_outputs(self) -> Dict[str, float]:
        """The ``derived_outputs``, after compute_outputs for the same inputs."""
        return {}

    def start(self) -> None:
        """Build the internal state from the parameters (end of initialization)."""

    def advance(self, current_time: float, step_size: float) -> None:
        """Integrate the internal state over one communication step."""

    def internal_state(self) -> Dict[str, Any]:
        return {}

    def restore_internal_state(self, state: Dict[str, Any]) -> None:
        pass

    # ------------------------------------------------------------ FMI calls
    def exit_initialization_mode(self):
        try:
            self.start()
        except Exception as exc:  # noqa: BLE001 - an escape would be fmi2Fatal
            # pythonfmu can only report an exception here as fmi2Fatal, after which the
            # instance is unusable; report an error and refuse every step instead.
            self._failed = self._clean(f"{self.instance_name}: initialization failed: {exc}")
            self.log(self._failed, Fmi2Status.error, "logStatusError")
        self._running = True
        self._dirty = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._failed is not None:
            self.log(self._failed, Fmi2Status.discard, "logStatusDiscard")
            return False
        if self.terminated:  # the state stays where the event froze it
            self.log(f"{self._terminated_message}; the simulation has terminated",
                     Fmi2Status.discard, "logStatusDiscard")
            return False
        try:
            self.advance(current_time, step_size)
        except Terminated as exc:
            self.terminated, self._terminated_message = True, self._clean(str(exc))
            self.log(self._terminated_message, Fmi2Status.discard, "logStatusDiscard")
            self._dirty = True
            return False
        except Exception as exc:  # noqa: BLE001 - an escape would be fmi2Fatal
            self.log(self._clean(f"{self.instance_name} at t={current_time:g} s: {exc}"),
                     Fmi2Status.discard, "logStatusDiscard")
            return False
        self._dirty = True
        return True

    def _get_fmu_state(self) -> Dict[str, Any]:
        values = {}
        for var in self.vars.values():
            if var.causality != Fmi2Causality.output:
                values[var.name] = var.getter()
        return {"variables": values, "internal": self.internal_state(),
                "running": self._running, "terminated": self._terminated_message if
                self.terminated else None}

    def _set_fmu_state(self, state: Dict[str, Any]):
        by_name = {v.name: v for v in self.vars.values()}
        for name, value in state["variables"].items():
            by_name[name].setter(value)
        self.restore_internal_state(state["internal"])
        self._running = state["running"]
        message = state.get("terminated")
        self.terminated, self._terminated_message = message is not None, message or ""
        self._dirty = self.inputs_changed = True

    # ------------------------------------------------------------ helpers
    @staticmethod
    def _clean(msg: str) -> str:
        return msg.replace("%", " percent")

    def warn(self, msg: str) -> None:
        self.log(self._clean(msg), Fmi2Status.warning, "logStatusWarning")

    def finite(self, *names: str) -> None:
        """Raise InputError naming the first variable that is NaN or infinite.

        Free until a non-finite value has been set (``set_real`` sums each batch)."""
        if not self._maybe_nonfinite:
            return
        total = sum(map(self.__dict__.__getitem__, names))
        if total - total == 0.0:  # the sum of finite values (NaN or inf would propagate)
            return
        for name in names:  # or an overflow of huge finite ones: find the culprit, if any
            value = getattr(self, name)
            if not math.isfinite(value):
                raise InputError(f"{name}={value!r} is not a finite number")
