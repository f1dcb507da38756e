"""The exported FMU's inside: an FMU container of fmu-manipulation-toolbox (FMUContainer,
its C runtime ``container.so``), built through the toolbox's Python API from an
``ExportPlan``. The choice and its measurements: docs/decisions.md.

The container embeds the child FMU files as they are and steps them with a fixed inner
step (the scenario's ``step_s``), as many inner steps per outer communication step as fit.
Its scheduling is the scenario's algorithm:

* ``gauss-seidel``: the toolbox's *sequential* mode, the children in the master's call
  order (``System.order``), each setting its inputs from the latest outputs, stepping,
  reading its outputs: the master's ``GaussSeidel``;
* ``jacobi``: the *parallel* mode (all inputs from time t, all step, all outputs read):
  the master's ``Jacobi``; ``threads=True`` steps the children in threads of their own.

The baked start values are the container's start values: its runtime sets them all in
fmi2SetupExperiment, and those of the children's inputs again in
fmi2EnterInitializationMode (a flag per value in ``resources/container.txt``), before it
propagates the links in initialization order. For an input the container exposes, that
second setting would overwrite what the host set in the meantime (FMI 2.0 allows setting an
input with a start value between instantiation and initialization, which fmpy's
``start_values`` does): ``keep_host_inputs`` clears the flag of the exposed inputs' start
values, so they are set once, in fmi2SetupExperiment, and the host's value wins. The
children keep a value set before initialization (tests/test_fmus.py).
"""

from __future__ import annotations

import logging
import shutil
from contextlib import contextmanager
from pathlib import Path

from ..errors import UserError
from .plan import ExportPlan

TOOLBOX_LOGGER = "fmu_manipulation_toolbox"


def child_file(instance: str) -> str:
    """The name under which a child FMU is embedded (the container names children by file)."""
    return f"{instance}.fmu"


@contextmanager
def _toolbox_messages():
    """The toolbox's log records of the build, kept instead of printed."""
    logger = logging.getLogger(TOOLBOX_LOGGER)
    records: list[logging.LogRecord] = []

    class Keep(logging.Handler):
        def emit(self, record):
            records.append(record)

    handler, saved = Keep(logging.INFO), (logger.level, logger.propagate, list(logger.handlers))
    logger.handlers[:] = [handler]
    logger.setLevel(logging.INFO)
    logger.propagate = False
    try:
        yield records
    finally:
        logger.setLevel(saved[0])
        logger.propagate = saved[1]
        logger.handlers[:] = saved[2]


CONFIG = "resources/container.txt"
CONFIG_VERSION = "# Version 7"  # fmu-manipulation-toolbox 2.0's container.txt


def keep_host_inputs(config: bytes, exposed: set) -> bytes:
    """``container.txt`` with the re-set flag cleared on the start values of ``exposed``
    ({(child file, value reference)}: the children's inputs the container exposes). A
    configuration of another format, or one without such a start value, is refused."""
    lines = config.decode("utf-8").split("\n")
    if lines[0].strip() != CONFIG_VERSION:
        raise UserError(
            f"export: {CONFIG} of fmu-manipulation-toolbox starts with "
            f"{lines[0]!r}, expected {CONFIG_VERSION!r} (the pinned version's)"
        )
    child, found = None, set()
    for i, line in enumerate(lines):
        if line.startswith("#"):
            words = line.split()
            # "# Start values of <file> - <type>: <FMU_VR> <DIM> <RESET> <VALUE>", then a count
            child = words[4] if line.startswith("# Start values of ") else None
            counted = False
            continue
        if child is None:
            continue
        if not counted:
            counted = True
            continue
        vr, dim, reset, *value = line.split(" ")
        if (child, int(vr)) in exposed and reset == "1":
            lines[i] = " ".join([vr, dim, "0", *value])
            found.add((child, int(vr)))
    if found != exposed:
        missing = ", ".join(f"{f} value reference {vr}" for f, vr in sorted(exposed - found))
        raise UserError(f"export: {CONFIG} has no start value to keep for {missing}")
    return "\n".join(lines).encode("utf-8")


def build_container(
    plan: ExportPlan,
    identifier: str,
    work_dir: Path,
    threads: bool = False,
    fmi_version: str = "2.0",
) -> tuple[Path, list[str]]:
    """Build ``work_dir/<identifier>.fmu``, a container of FMI ``fmi_version`` ("2.0" or
    "3.0"); returns it and the toolbox's warnings. Raises UserError when the toolbox refuses
    the system."""
    from fmu_manipulation_toolbox.container import FMUContainer, FMUContainerError

    system, alg = plan.system, plan.scenario.algorithm
    for name in system.order:
        shutil.copyfile(system.fmus[name].path, work_dir / child_file(name))
    with _toolbox_messages() as records:
        try:
            c = FMUContainer(identifier, work_dir, fmi_version=int(fmi_version[0]))
            c.start_time, c.stop_time = alg.start_time_s, alg.stop_time_s
            for name in system.order:
                c.get_fmu(child_file(name))
            for connection in plan.scenario.connections:
                source = connection.source
                for target in connection.targets:
                    c.add_link(
                        child_file(source.instance),
                        source.variable,
                        child_file(target.instance),
                        target.variable,
                    )
            for e in plan.inputs:
                c.add_input(e.name, child_file(e.port.instance), e.port.variable)
            for e in plan.outputs:
                c.add_output(child_file(e.port.instance), e.port.variable, e.name)
            for port, value in plan.start_values.items():
                c.add_start_value(child_file(port.instance), port.variable, repr(float(value)))
            for e in plan.inputs:
                c.add_start_value(child_file(e.port.instance), e.port.variable, repr(e.start))
            c.make_fmu(
                f"{identifier}.fmu",
                step_size=alg.step_s,
                mt=threads,
                sequential=alg.method == "gauss-seidel",
            )
        except FMUContainerError as exc:
            raise UserError(
                f"export: fmu-manipulation-toolbox refused the system: "
                f"{' '.join(str(getattr(exc, 'reason', exc)).split())}"
            ) from None
    warnings = [r.getMessage() for r in records if r.levelno >= logging.WARNING]
    return work_dir / f"{identifier}.fmu", warnings


def exposed_inputs(plan: ExportPlan) -> set:
    """{(child file, value reference)} of the children's inputs the container exposes."""
    fmus = plan.system.fmus
    return {
        (
            child_file(e.port.instance),
            fmus[e.port.instance].variables[e.port.variable].valueReference,
        )
        for e in plan.inputs
    }
