"""The public Python API (docs/api.md): load or build a system, simulate it, run it into a
folder, or step it by hand. Everything here goes through the same checked system and
master as ``cruisefmu run`` (the CLI calls these functions); a bad input raises
``UserError`` (a ``CruisefmuError``) with a one-line message naming the argument.
An exception raised in the caller's own ``signals=`` function or ``events=`` action
propagates with its traceback; the run's samples so far go with it as ``exc.result``
(status ``failed``). SIGINT/SIGTERM during a run raise ``cruisefmu.Interrupted`` (a
``KeyboardInterrupt``) once the run is wound up, its ``result`` the samples so far.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Protocol, cast

from .builder import SystemBuilder, as_port, function_signal  # SystemBuilder: public here too
from .cosim import interrupts, scenario_file
from .cosim.master import Master
from .cosim.observers import MemoryRecorder, Observer, Progress
from .cosim.records import Scenario
from .cosim.results import Result
from .cosim.system import build_system, read_fmu, variable_rows
from .errors import UserError
from .flight import INITIALIZERS
from .fmu_build.folder import located, stand_in
from .runs import FolderRun, check_size, run_to_folder, variant_folder
from .shipped import find
from .stepping import OpenSystem

#: how each change is named in messages: the API's argument names (the CLI passes its options)
API_NAMES = {
    "swap": "swap=",
    "set": "set=",
    "stop_time": "stop_time=",
    "signals": "signals=",
    "record": "record=",
    "algorithm": "algorithm=",
    "algorithm_options": "algorithm_options=",
}


def load_scenario(
    path: Path | str, fmu_dir: Path | str | None = None, initializers: Mapping | None = None
) -> Scenario:
    """A scenario file (TOML, docs/scenarios.md) or an SSP 1.0 package (``.ssp``) as a
    checked record. ``path``: a file, or the name of a scenario (``velocity_step``) of the
    working folder's ``scenarios/`` or shipped with cruisefmu; a relative path or name is
    looked up here first, then among the shipped files (``cruisefmu.shipped.find``).
    ``fmu_dir``: take each instance's FMU file (by its file name) from this folder instead
    of where the scenario points (e.g. a fresh build); without it, our FMUs that the
    scenario names in a ``fmus`` folder not holding them come from ``./fmus`` or the
    per-user cache, built there on first use (``cruisefmu.fmu_build.folder``).
    ``initializers``: the ``[initial]`` plug-ins offered, {flag key: class or
    "module:Class"} (default ``cruisefmu.flight.INITIALIZERS``, the trim)."""
    if str(path).lower().endswith(".fmu"):
        raise UserError(
            f"{path}: is an FMU, expected a scenario file (TOML) or an SSP package "
            f"(.ssp); 'cruisefmu inspect {path}' lists its variables"
        )
    if str(path).lower().endswith(".ssp"):
        from .cosim.ssp.read import read_ssp

        sc = read_ssp(path)
    else:
        sc = scenario_file.load(
            find(path, "scenario").path, INITIALIZERS if initializers is None else initializers
        )
    return located(sc, fmu_dir)


def _initial_key(name, sc: Scenario) -> str | None:
    """KEY of a ``set=`` name ``initial.KEY`` (a key of the scenario's initializer, e.g. the
    trim's airspeed_mps), unless the scenario has an instance named ``initial``."""
    if isinstance(name, str) and name.startswith("initial.") and "initial" not in sc.instances:
        return name[len("initial.") :]
    return None


def _as_scenario(scenario) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, SystemBuilder):
        return scenario.scenario()
    return load_scenario(scenario)


def with_changes(
    scenario,
    swap: Mapping[str, str] | None = None,
    set: Mapping[str, float] | None = None,
    stop_time: float | None = None,
    signals: Mapping[str, Callable[[float], float]] | None = None,
    record: Iterable[str] | None = None,
    algorithm: str | None = None,
    algorithm_options: Mapping[str, object] | None = None,
    names: Mapping[str, str] = API_NAMES,
) -> Scenario:
    """The scenario with the changes of ``simulate`` applied (the file is untouched).
    ``names``: how each change is called in error messages (an option ``key`` of the
    algorithm by ``names["option:key"]`` when there is one, e.g. a command-line flag)."""
    sc = _as_scenario(scenario)
    sc = replace(
        sc,
        change_names={
            **sc.change_names,
            **{k: names[k] for k in ("set", "swap", "signals") if k in names},
        },
    )
    for instance, fmu in (swap or {}).items():
        sc = sc.with_fmu(instance, fmu, names["swap"])
    for name, value in (set or {}).items():
        where = f"{names['set']} {name!r}"
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise UserError(f"{where}: expected a number, got {value!r}") from None
        key = _initial_key(name, sc)
        if key is not None:
            sc = scenario_file.with_initial(sc, key, number, names["set"])
        else:
            sc = sc.with_setting(as_port(name, where), number, names["set"])
    for name, function in (signals or {}).items():
        sc = sc.with_signal(function_signal(name, function, names["signals"]))
    if algorithm is not None or algorithm_options:
        given = names.get("algorithm_options", API_NAMES["algorithm_options"])
        sc = sc.with_algorithm(
            algorithm,
            algorithm_options,
            names.get("algorithm", "algorithm="),
            {k: names.get(f"option:{k}", f"{given} {k!r}") for k in algorithm_options or {}},
        )
    if stop_time is not None:
        sc = sc.with_stop_time(stop_time, names["stop_time"])
    if record is not None:
        if isinstance(record, str):
            record = [record]
        sc = replace(
            sc,
            record=tuple(as_port(r, f"{names['record']} {r!r}") for r in record),
            change_names={**sc.change_names, "record": names["record"]},
        )
    return located(sc)  # a swap to one of our FMUs in a fmus/ folder that does not hold it


def simulate(
    scenario,
    swap: Mapping[str, str] | None = None,
    set: Mapping[str, float] | None = None,
    stop_time: float | None = None,
    record: Iterable[str] | None = None,
    signals: Mapping[str, Callable[[float], float]] | None = None,
    events=(),
    pool=None,
    progress: bool = False,
    algorithm: str | None = None,
    algorithm_options: Mapping[str, object] | None = None,
    allow_large: bool = False,
) -> Result:
    """Run a scenario (a path, a ``Scenario`` or a ``SystemBuilder``) and return its
    ``Result``.

    ``swap``: {instance: FMU file}; ``set``: {"instance.variable": value}, a parameter
    or an unconnected input, winning over every other layer, or {"initial.KEY": value}, a
    number of the ``[initial]`` initializer (the trim's airspeed_mps, altitude_m,
    flight_path_deg); ``stop_time`` in s;
    ``record``: the variables to keep (default the scenario's list, or every output);
    ``signals``: {"instance.variable": f(t_s)} inputs driven by Python functions;
    ``events``: ``TimedEvent``s; ``pool``: an ``InstancePool`` reused across calls;
    ``algorithm``: the co-simulation algorithm instead of the scenario's (a name of
    ``cruisefmu.cosim.algorithms.ALGORITHMS``: ``"gauss-seidel"``, ``"jacobi"``) and
    ``algorithm_options`` its ``[algorithm]`` options over the scenario's; the result's
    ``algorithm_report`` says what it did.
    ``allow_large``: run beyond 1e7 steps or 5e7 recorded values (``runs.check_size``).
    A run that fails in an FMU returns a Result whose ``status`` says so; bad input found
    during the run (e.g. no trim) raises ``UserError``, an exception in ``signals=`` or
    ``events=`` propagates, and SIGINT/SIGTERM raise ``Interrupted``, each with the
    samples so far as ``exc.result``."""
    sc = with_changes(scenario, swap, set, stop_time, signals, record, algorithm, algorithm_options)
    system = build_system(sc)
    check_size(system, allow_large)
    recorder = MemoryRecorder()
    observers: list[Observer] = [recorder]
    if progress:
        observers.append(Progress(sc.algorithm.steps, sc.name))
    with interrupts.section() as section:
        master = Master(system, pool, events)
        try:
            master.run(observers=observers)
        except BaseException as exc:
            _attach(exc, Result.of_run(system, master.state, recorder))
            raise
        result = section.result = Result.of_run(system, master.state, recorder)
    return result


class _WithResult(Protocol):
    """An exception given the run's samples (``_attach``)."""

    result: Result


def _attach(exc: BaseException, result: Result) -> None:
    """The samples so far go with an exception out of a run, as ``exc.result`` (unless the
    exception has its own attribute of that name), and a note says so."""
    if not hasattr(exc, "result") or getattr(exc, "result", None) is None:
        try:
            cast(_WithResult, exc).result = result  # an attribute of this exception object
        except AttributeError:
            return
        if hasattr(exc, "add_note"):
            exc.add_note(
                f"cruisefmu: the run of {result.name!r} stopped at t="
                f"{result.state.time_s:g} s (status {result.status}); its "
                f"{len(result.time_s)} samples so far are in the exception's .result"
            )


def run(
    scenario,
    out_dir: Path | str | None = None,
    figures: bool = True,
    progress: bool = False,
    pool=None,
    events=(),
    allow_large: bool = False,
    **changes,
) -> FolderRun:
    """Run a scenario into a folder as ``cruisefmu run`` does: ``results.csv``,
    ``run.json`` and (with ``figures``) ``outputs.png``, ``commands.png``. ``out_dir``
    defaults to ``out/<variant>`` (the scenario's name, its swaps and set values);
    ``events``, ``allow_large`` and ``changes`` are those of ``simulate``. Returns the
    folder, the figures and the ``Result``. A file that cannot be written raises
    ``OutputError``, another run writing into the folder too; whatever ends the run,
    run.json is final."""
    from .output_paths import writable_folder

    sc = with_changes(scenario, **changes)
    system = build_system(sc)
    check_size(system, allow_large)
    out = writable_folder(
        out_dir if out_dir is not None else Path("out") / variant_folder(sc), "out_dir="
    )
    return run_to_folder(
        system, out, progress=progress, figures=figures, pool=pool, option="out_dir=", events=events
    )


def export_fmu(
    scenario, out_path: Path | str, threads: bool = False, fmi_version: str = "2.0", **changes
):
    """Write the scenario's system as one FMI 2.0 (``fmi_version="3.0"``: FMI 3.0)
    Co-Simulation FMU, as ``cruisefmu export-fmu`` does (docs/scenarios.md, "One FMU of the
    whole system"): the child FMUs inside an FMU container, stepped with the scenario's
    algorithm and step, starting from the state its initialization (the trim) computes at
    export. ``changes``: ``swap``, ``set``, ``stop_time`` as for ``simulate``; ``threads``:
    with method ``jacobi``, each child steps in a thread of its own. Returns an
    ``ExportedFmu`` (path, model identifier, GUID, and the ``plan``: exposed inputs and
    outputs, baked start values)."""
    from .export import export_fmu as export
    from .output_paths import writable_file

    sc = with_changes(scenario, **changes)
    writable_file(out_path, "out_path=")
    return export(sc, out_path, threads=threads, fmi_version=fmi_version)


def open_system(scenario, pool=None, events=(), **changes) -> OpenSystem:
    """An initialized system to step by hand (``cruisefmu.stepping.OpenSystem``: ``step``,
    ``simulate_until``, ``get``, ``set``, ``record`` and ``result``); use it in a ``with``
    block, which frees the FMUs. ``changes`` are those of ``simulate`` (swap, set,
    stop_time, signals, record, algorithm, algorithm_options)."""
    master = Master(build_system(with_changes(scenario, **changes)), pool, events)
    try:
        master.initialize()
    except BaseException:
        master.close()
        raise
    return OpenSystem(master)


def inspect_fmu(path: Path | str) -> list[dict]:
    """The variables of an FMU: name, causality, variability, type, unit, start,
    description, in value-reference order."""
    return variable_rows(read_fmu(stand_in(path), Path(path).stem, ""))  # messages name the path
