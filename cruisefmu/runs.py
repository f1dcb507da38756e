"""Runs into folders, shared by the CLI and the Python API: one run (``results.csv``,
``run.json`` and the figures ``outputs.png``, ``commands.png``), a comparison of one
instance's FMU files, and the folder a variant of a scenario goes to.

The figures are the flight run figures (``cruisefmu.flight.figures``), drawn from the
samples in memory (nothing is read back from ``results.csv``).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

from .cosim.results import Result
from .cosim.run_folder import check_in_the_way, check_run_folder, folder_lock, run_into
from .cosim.system import System, build_system
from .errors import OutputError, UserError, os_reason

FIGURES = ("outputs.png", "commands.png")

#: a run beyond either limit is refused unless allowed (``allow_large``, ``--allow-large``):
#: 1e7 steps is about half an hour of the paper's system here, 5e7 recorded values about
#: 1 GB of results.csv (``BYTES_PER_VALUE``) or 1.2 GB of memory for ``simulate``
MAX_STEPS = 10_000_000
MAX_RECORDED_VALUES = 50_000_000
BYTES_PER_VALUE = 20  # a value in results.csv: repr of a float and its comma


def check_size(system: System, allowed: bool, allow: str = "allow_large=True") -> None:
    """A one-line UserError for a run of more than MAX_STEPS steps or MAX_RECORDED_VALUES
    recorded values (a stop time far beyond sense fills the disk, or the memory, before
    anyone notices), naming the numbers and ``allow``, the way to run it anyway."""
    from .cosim.master import record_ports

    alg = system.scenario.algorithm
    steps = (alg.stop_time_s - alg.start_time_s) / alg.step_s
    values = (steps / alg.record_stride + 1.0) * (len(record_ports(system)) + 1)
    if allowed or (steps <= MAX_STEPS and values <= MAX_RECORDED_VALUES):
        return
    raise UserError(
        f"stop time {alg.stop_time_s:g} s: {steps:.3g} steps of {alg.step_s:g} s and "
        f"{values:.3g} recorded values (results.csv about "
        f"{values * BYTES_PER_VALUE / 1e9:.3g} GB) are more than a run does unasked "
        f"(at most {MAX_STEPS:.0e} steps and {MAX_RECORDED_VALUES:.0e} values, about "
        f"{MAX_RECORDED_VALUES * BYTES_PER_VALUE / 1e9:g} GB); {allow} runs it anyway"
    )


def variant_folder(sc) -> str:
    """out/<this> for a scenario: its name, plus each swap (instance-FMU stem), a digest of
    the set values (``--set``, ``initial.*`` included), a changed stop time, and the
    algorithm unless it is the default Gauss-Seidel without options (its name, a digest of
    its options), so variants never overwrite each other's results."""
    parts = [sc.name]
    parts += [f"{n}-{spec.fmu.stem}" for n, spec in sc.instances.items() if spec.original_fmu]
    settings = {
        **{str(p): v for p, v in sc.settings.items()},
        **{f"initial.{k}": v for k, v in sc.initial_settings.items()},
    }
    if settings:
        parts.append("set-" + _digest(sorted(settings.items())))
    stop = sc.algorithm.stop_time_s
    if sc.file_stop_time_s is not None and stop != sc.file_stop_time_s:
        parts.append(f"stop-{stop:g}s")
    alg = sc.algorithm
    if alg.method != "gauss-seidel" or alg.options:
        parts.append(
            alg.method + (f"-{_digest(sorted(alg.options.items()))}" if alg.options else "")
        )
    return ".".join(parts)


def _digest(items) -> str:
    text = ";".join(f"{k}={v!r}" for k, v in items)
    return hashlib.sha256(text.encode()).hexdigest()[:8]


def label_of(sc) -> str:
    """The scenario's name with its swaps, for figure titles."""
    swapped = [f"{n}={spec.fmu.stem}" for n, spec in sc.instances.items() if spec.original_fmu]
    return sc.name + (f" ({', '.join(swapped)})" if swapped else "")


@dataclass
class FolderRun:
    """One run written to ``out_dir``: its ``result`` and the figure files drawn."""

    result: Result
    out_dir: Path
    figures: list = field(default_factory=list)


def draw_run(result: Result, out_dir: Path, label: str) -> list[Path]:
    """outputs.png (with the recorded references dashed) and commands.png of one run
    (none with fewer than two samples)."""
    from .flight.figures import commands_figure, outputs_figure, reference_lines

    if len(result.time_s) < 2:
        return []
    outputs, commands = (out_dir / name for name in FIGURES)
    return [
        outputs_figure(
            {label: result},
            outputs,
            title=f"{label}: measured outputs",
            references=reference_lines(result),
        ),
        commands_figure({label: result}, commands, title=f"{label}: commands"),
    ]


def run_to_folder(
    system: System,
    out_dir: Path | str,
    progress: bool = False,
    figures: bool = True,
    pool=None,
    option: str = "out_dir=",
    events=(),
) -> FolderRun:
    """Run the checked ``system`` into ``out_dir``; with ``figures`` draw them, else
    remove an earlier run's (they would no longer match results.csv). The folder is
    locked for the run and the figures; ``option`` names it in messages."""
    out_dir = Path(out_dir)
    with folder_lock(out_dir, option):
        result = run_into(
            system,
            out_dir,
            progress=progress,
            pool=pool,
            option=option,
            also=FIGURES,
            events=events,
        )
        drawn = []
        try:
            if figures:
                drawn = draw_run(result, out_dir, label_of(system.scenario))
            else:
                for name in FIGURES:
                    (out_dir / name).unlink(missing_ok=True)
        except OSError as exc:
            raise OutputError(
                f"{option} {out_dir}: cannot write {exc.filename or 'a figure'}: {os_reason(exc)}"
            ) from None
    return FolderRun(result, out_dir, drawn)


def variant_names(paths) -> list[str]:
    """A distinct name per FMU file (its stem, numbered when stems repeat)."""
    names = []
    for p in paths:
        stem, name, k = Path(p).stem, Path(p).stem, 2
        while name in names:
            name, k = f"{stem}_{k}", k + 1
        names.append(name)
    return names


@dataclass
class Comparison:
    """The runs of a comparison by variant name, and the overlay figure (None when no
    run has two samples)."""

    runs: dict
    figure: Path | None


def compare_variants(
    variants: dict,
    instance: str,
    out_dir: Path | str,
    title: str,
    progress: bool = False,
    on_run=None,
    out_option: str = "out_dir=",
    allow_large: bool = False,
    allow: str = "allow_large=True",
) -> Comparison:
    """Run each scenario of ``variants`` ({name: Scenario}) into ``out_dir/<name>`` and
    overlay them in ``compare.png``. Every variant is checked before the output folder is
    made and the first run starts; a comparison run again into the same folder replaces
    its own runs. ``on_run(name, FolderRun)`` is called after each run; ``out_option``
    names ``out_dir`` in messages; ``allow_large``: no limit on a run's size (``check_size``,
    whose message names ``allow``)."""
    from .output_paths import writable_folder

    if not variants:
        raise UserError(f"compare {instance}: expected at least one FMU file")
    systems = {name: build_system(sc) for name, sc in variants.items()}
    for system in systems.values():
        check_size(system, allow_large, allow)
    out_dir = writable_folder(out_dir, out_option)
    check_in_the_way(out_dir, ["compare.png"], out_option)
    for name in systems:
        check_run_folder(out_dir / name, out_option, also=FIGURES)
    runs, data = {}, {}
    with folder_lock(out_dir, out_option):
        for name, system in systems.items():
            run = run_to_folder(
                system, out_dir / name, progress=progress, figures=False, option=out_option
            )
            runs[name] = run
            if on_run is not None:
                on_run(name, run)
            if len(run.result.time_s) >= 2:
                data[name] = run.result
        figure = None
        if data:
            from .flight.figures import compare_figure, reference_lines

            try:
                figure = compare_figure(
                    data,
                    out_dir / "compare.png",
                    title=f"{title}: {instance} = {', '.join(data)}",
                    references=reference_lines(next(iter(data.values()))),
                )
            except OSError as exc:
                raise OutputError(
                    f"{out_option} {out_dir}: cannot write compare.png: {os_reason(exc)}"
                ) from None
    return Comparison(runs, figure)
