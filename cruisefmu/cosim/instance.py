"""FMU instances: one instantiated FMI 2.0 Co-Simulation FMU, with typed, batched access
to its Real variables (``cruisefmu.cosim.fmi2``; an FMI 3.0 one: ``Instance3`` over
``cruisefmu.cosim.fmi3``, which ``open_instance`` chooses by the FMU's version), and a pool
that keeps instances across runs.

The hot calls (``fmi2SetReal``, ``fmi2DoStep``, ``fmi2GetReal``) go through bare
function pointers with preallocated ctypes buffers (docs/benchmarks.md). A call that
returns worse than ``fmi2Warning`` raises ``FmuCallError``, from ``Instance.fail`` only,
naming the instance, the call, the status and the FMU's last log message.

Log messages are printf formats with variadic arguments, which ctypes cannot read: they go
through fmpy's native formatting proxy (``fmpy.logging.addLoggerProxy``) to one Python
logger, which hands each message to its instance by the ``componentEnvironment`` the
instance was created with (the proxy keeps a single, process-wide target).
"""

from __future__ import annotations

import ctypes
import itertools
import shutil
import tempfile
import weakref
from collections import deque

from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Real,
    fmi2ValueReference,
    printLogMessage,
)
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

from ..errors import CruisefmuError
from .archive import unpack_fmu
from .fmi2 import DISCARD, FATAL, WARNING, Buffers, Calls, status_name
from .fmi3 import NAMES as FMI3_NAMES
from .fmi3 import Calls3
from .python_host import carried_interpreter


class SimulationError(CruisefmuError):
    """A run failed in an FMU; the message names the instance, the call and the FMU's log."""


class FmuCallError(SimulationError):
    """An FMI call returned worse than fmi2Warning. ``time_s`` is the master's time when
    it knew one; ``context`` says what the call was for (e.g. an initializer)."""

    def __init__(self, instance: str, call: str, status: int, log: str = ""):
        super().__init__(instance, call, status)
        self.instance, self.call, self.status, self.log = instance, call, status, log
        self.time_s: float | None = None
        self.context = ""

    def __str__(self) -> str:
        at = f" at t={self.time_s:g} s" if self.time_s is not None else ""
        head = f"{self.context}: " if self.context else ""
        tail = f": {self.log}" if self.log else ""
        return (
            f"{head}instance {self.instance!r}{at}: {self.call} returned "
            f"{status_name(self.status)}{tail}"
        )


class Terminated(Exception):
    """An FMU ended the simulation (fmi2DoStep discard with fmi2Terminated true).
    ``time_s``: when, if the algorithm knows a time inside the step (else the step's start)."""

    def __init__(self, instance: str, message: str, time_s: float | None = None):
        super().__init__(message)
        self.instance, self.time_s = instance, time_s


_LOGGERS: dict[int, weakref.ref] = {}  # componentEnvironment -> the Instance's log method
_ENVIRONMENTS = itertools.count(1)


def _route(env, instance, status, category, message):
    """The one logger behind fmpy's formatting proxy: to the instance of ``env``, or fmpy's
    printer for an FMU this module did not instantiate (fmpy's defaults use the proxy too)."""
    target = _LOGGERS.get(env or 0)
    log = target() if target is not None else None
    if log is None:
        printLogMessage(env, instance, status, category, message)
    else:
        log(env, instance, status, category, message)


_ROUTER = fmi2CallbackLoggerTYPE(_route)


def _formatting(callbacks) -> None:
    """Route ``callbacks.logger`` through fmpy's native proxy, which formats the message
    with its variadic arguments; left as it is where the proxy cannot load."""
    try:
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(callbacks))
    except Exception:
        pass


class Instance:
    """One instantiated FMU of a ``System`` (``cruisefmu.cosim.system``): typed FMI calls by
    variable name, the bare pointers of the three calls of a step (``fast_set_real``,
    ``fast_do_step``, ``fast_get_real``) and the FMU's log. Which values move between
    instances, and their buffers, are the algorithm's (``cruisefmu.cosim.algorithms``)."""

    # fmpy's class that instantiates, and the interface (the model description's element);
    # Instance3 changes the class, the model-exchange algorithm's instance both
    fmu_class = FMU2Slave
    interface = "coSimulation"
    calls_class = Calls  # the typed calls (cosim/fmi2.py, cosim/fmi3.py)

    # loggingOn: a pythonfmu FMU drops its messages unless logging is on (no measurable cost)
    def __init__(self, name: str, system, log_all: bool = True):
        info = system.fmus[name]
        self.name, self.info = name, info
        self.messages: deque[str] = deque(maxlen=200)
        self.unzipdir = tempfile.mkdtemp(prefix="cruisefmu_fmu_")
        # checked member by member (docs/security.md), not fmpy's extract; a carried
        # CPython stays packed: this process runs Python (cosim/python_host.py)
        try:
            unpack_fmu(info.path, self.unzipdir, info.path.name, leave=carried_interpreter)
        except Exception as exc:
            self.cleanup()
            raise SimulationError(
                f"instance {name!r}: cannot unpack {info.path.name}: {exc}"
            ) from None
        md = info.description
        try:
            self.fmu = self.fmu_class(
                guid=md.guid,
                unzipDirectory=self.unzipdir,
                instanceName=name,
                modelIdentifier=getattr(md, self.interface).modelIdentifier,
            )
        except Exception as exc:  # e.g. no binary for this platform
            self.cleanup()
            raise SimulationError(
                f"instance {name!r}: cannot load {info.path.name}: {' '.join(str(exc).split())}"
            ) from None
        try:
            self._instantiate(log_all)
        except Exception as exc:
            self.cleanup()
            raise SimulationError(
                f"instance {name!r}: instantiation of {info.path.name} failed: "
                f"{self.last_message() or exc}"
            ) from None
        self.fatal = False
        try:
            self.calls = self.calls_class(
                self.fmu.dll, self.fmu.component, self.interface == "coSimulation"
            )
        except AttributeError as exc:
            self.fmu.freeInstance()
            self.cleanup()
            raise SimulationError(f"instance {name!r}: {info.path.name}: {exc}") from None
        calls = self.calls
        self.component = calls.component
        self.fast_set_real, self.fast_get_real = calls.fast_set_real, calls.fast_get_real
        self.fast_do_step = calls.fast_do_step

    def _instantiate(self, log_all: bool) -> None:
        """FMI 2.0's: the logger through fmpy's formatting proxy, by this instance's
        componentEnvironment."""
        self._callbacks = fmi2CallbackFunctions()
        self._environment = next(_ENVIRONMENTS)
        _LOGGERS[self._environment] = weakref.WeakMethod(self._log)
        self._callbacks.componentEnvironment = self._environment
        self._callbacks.logger = _ROUTER
        _formatting(self._callbacks)
        libc = ctypes.CDLL(None)
        libc.calloc.restype = ctypes.c_void_p
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(libc.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(libc.free)
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=log_all)

    # ------------------------------------------------------------------ log
    def _log(self, env, instance, status, category, message):
        text = (message or b"").decode("utf-8", "replace").strip()
        cat = (category or b"").decode("utf-8", "replace")
        self.messages.append(f"[{status_name(status)}] {cat}: {text}")

    def last_message(self) -> str:
        return " ".join(self.messages[-1].split()) if self.messages else ""

    def last_text(self) -> str:
        """The last message without its status and category."""
        return self.last_message().split(": ", 1)[-1]

    # ------------------------------------------------------------------ calls
    def fail(self, call: str, status: int):
        """Raise the FmuCallError of ``call`` having returned ``status`` (worse than warning)."""
        if status >= FATAL:
            self.fatal = True
        raise FmuCallError(self.name, call, status, self.last_message())

    def check(self, call: str, status: int) -> None:
        if status > WARNING:
            self.fail(call, status)

    def setup_experiment(self, start_time_s: float) -> None:
        self.check("fmi2SetupExperiment", self.calls.setup_experiment(start_time_s))

    def enter_initialization_mode(self) -> None:
        self.check("fmi2EnterInitializationMode", self.calls.enter_initialization_mode())

    def exit_initialization_mode(self) -> None:
        self.check("fmi2ExitInitializationMode", self.calls.exit_initialization_mode())

    def step_failed(self, status: int):
        """After a doStep worse than warning: Terminated when the FMU ended the
        simulation (discard with fmi2Terminated true), else FmuCallError."""
        if status == DISCARD and self.calls.terminated():
            raise Terminated(self.name, self.last_text())
        self.fail("fmi2DoStep", status)

    # ------------------------------------------------------------------ values
    def vr(self, variable: str) -> int:
        return self.info.variables[variable].valueReference

    def set(self, variable: str, value: float) -> None:
        self.check(
            "fmi2SetReal",
            self.calls.set_real(
                (fmi2ValueReference * 1)(self.vr(variable)), (fmi2Real * 1)(float(value))
            ),
        )

    def get(self, variable: str) -> float:
        buf = (fmi2Real * 1)()
        self.check(
            "fmi2GetReal", self.calls.get_real((fmi2ValueReference * 1)(self.vr(variable)), buf)
        )
        return buf[0]

    def get_many(self, buf: Buffers) -> None:
        """fmi2GetReal of the variables of ``buf`` into buf.value."""
        if buf.n:
            self.check(
                "fmi2GetReal", self.fast_get_real(self.component, buf.vr, buf.size, buf.value)
            )

    def terminated(self) -> bool:
        """fmi2GetBooleanStatus(fmi2Terminated): the FMU asks to end the simulation."""
        return self.calls.terminated()

    # ------------------------------------------------------------------ FMU state
    def save_state(self, state: ctypes.c_void_p) -> None:
        """fmi2GetFMUstate into ``state`` (``c_void_p()`` the first time, then overwritten)."""
        self.check("fmi2GetFMUstate", self.calls.get_state(state))

    def restore_state(self, state: ctypes.c_void_p) -> None:
        """fmi2SetFMUstate: the FMU back to a state ``save_state`` took."""
        self.check("fmi2SetFMUstate", self.calls.set_state(state))

    def free_state(self, state: ctypes.c_void_p) -> None:
        """fmi2FreeFMUstate; never raises (it runs while a run is wound up)."""
        if state.value and not self.fatal:
            self.calls.free_state(state)

    # ------------------------------------------------------------------ end
    def cleanup(self) -> None:
        _LOGGERS.pop(getattr(self, "_environment", 0), None)
        shutil.rmtree(self.unzipdir, ignore_errors=True)

    def free(self) -> None:
        if self.fatal:  # FMI 2.0 and 3.0: no call after Fatal
            self.cleanup()
            return
        try:
            self.calls.terminate()
            self.fmu.freeInstance()
        except Exception:
            pass
        self.cleanup()

    def reset(self) -> bool:
        """fmi2Terminate and fmi2Reset (for reuse); False if the FMU refused."""
        if self.fatal:
            return False
        self.calls.terminate()  # an instance already terminated may answer error: reset decides
        return self.calls.reset() <= WARNING


# ---------------------------------------------------------------------- FMI 3.0
class Instance3(Instance):
    """One instantiated FMI 3.0 FMU, with ``Instance``'s interface (``set``, ``get``,
    ``get_many``, ``fast_*``, ``fail``, ``step_failed``, ``free``, ``reset``) over FMI 3.0's
    calls (``cosim/fmi3.py``). Its log messages are plain text (no printf format): the
    logger is a ctypes callback of the instance, no formatting proxy. The calls are named in
    FMI 3.0's words in every message (the algorithms name them in FMI 2.0's). A step that
    ends the simulation (terminateSimulation) is ``Terminated`` at its lastSuccessfulTime."""

    fmu_class = FMU3Slave
    calls_class = Calls3
    calls: Calls3  # what calls_class makes

    def _instantiate(self, log_all: bool) -> None:
        self._logger = fmi3LogMessageCallback(self._log3)  # kept: the FMU calls it
        self.fmu.instantiate(loggingOn=log_all, logMessage=self._logger)

    def _log3(self, environment, status, category, message):
        self._log(environment, None, status, category, message)

    def fail(self, call: str, status: int):
        """Raise the FmuCallError of ``call`` (named in FMI 3.0's words) having returned
        ``status`` (worse than warning)."""
        if status >= FATAL:
            self.fatal = True
        raise FmuCallError(self.name, FMI3_NAMES.get(call, call), status, self.last_message())

    def step_failed(self, status: int):
        """After fmi3DoStep: Terminated when the FMU ended the simulation (terminateSimulation,
        at its lastSuccessfulTime), else FmuCallError."""
        if status == DISCARD and self.calls.terminated():
            raise Terminated(self.name, self.last_text(), self.calls.last_successful_time.value)
        self.fail("fmi3DoStep", status)


def open_instance(name: str, system) -> Instance:
    """The instance ``name`` of ``system``: an ``Instance`` of an FMI 2.0 FMU, an
    ``Instance3`` (the same interface) of an FMI 3.0 one."""
    if system.fmus[name].description.fmiVersion.startswith("3."):
        return Instance3(name, system)
    return Instance(name, system)


class InstancePool:
    """FMU instances kept across runs in one process (a sweep worker, a Monte Carlo
    loop): a run takes an idle instance of the same FMU file (same SHA-256) and
    instance name, terminated and fmi2Reset when the previous run ended. A reset
    costs about 1 ms against about 30 ms for an instantiation (docs/benchmarks.md)."""

    def __init__(self):
        self._idle: dict[tuple, list] = {}

    def acquire(self, name: str, system) -> Instance:
        key = (name, system.fmus[name].sha256)
        idle = self._idle.get(key)
        if idle:
            inst = idle.pop()
            inst.info = system.fmus[name]
            inst.messages.clear()
            return inst
        return open_instance(name, system)

    def release(self, inst: Instance) -> None:
        if not inst.reset():  # an instance that cannot be reset is not kept
            inst.free()
            return
        self._idle.setdefault((inst.name, inst.info.sha256), []).append(inst)

    @property
    def idle(self) -> int:
        return sum(len(v) for v in self._idle.values())

    def close(self) -> None:
        for idle in self._idle.values():
            for inst in idle:
                inst.free()
        self._idle.clear()

    def __enter__(self) -> InstancePool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
