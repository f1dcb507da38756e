"""``cruisefmu export-fmu``: a scenario's system as one FMI 2.0 (or 3.0: ``fmi_version``)
Co-Simulation FMU.

The system is initialized once here (the trim included) and its start state baked into
the child FMUs; inside, an FMU container of fmu-manipulation-toolbox steps the children
with the scenario's algorithm and step (docs/decisions.md says why this and not our own
master). ``plan`` computes what is exposed and baked, ``container`` builds the container,
``package`` writes the model description and the archive, ``documentation`` the page
``documentation/index.html``.
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..cosim.system import build_system
from ..errors import OutputError, UserError, os_reason
from .container import CONFIG, build_container, exposed_inputs, keep_host_inputs
from .documentation import index_html
from .package import (
    MODEL_DESCRIPTION,
    content_guid,
    model_description,
    read_entries,
    toolbox_version,
    write_fmu,
)
from .plan import ExportPlan, make_plan

IDENTIFIER_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
LICENSE_ENTRY = "documentation/licenses/fmu-manipulation-toolbox.txt"


@dataclass(frozen=True)
class ExportedFmu:
    """The file written and what it holds (``plan``: ports, start values, the trim)."""

    path: Path
    identifier: str
    plan: ExportPlan
    guid: str


def _identifier(out_path: Path) -> str:
    if out_path.suffix.lower() != ".fmu":
        raise UserError(f"{out_path}: the FMU file name must end in .fmu")
    stem = out_path.stem
    if not IDENTIFIER_RE.fullmatch(stem):
        raise UserError(
            f"{out_path}: the file name without .fmu is the FMU's model identifier "
            f"(the name of its binary): letters, digits and '_', not starting with a "
            f"digit, got {stem!r}"
        )
    return stem


def _toolbox_license() -> bytes:
    from importlib.metadata import distribution

    dist = distribution("fmu-manipulation-toolbox")
    for name in ("licenses/LICENSE.txt", "LICENSE.txt"):
        text = dist.read_text(name)
        if text:
            return text.encode()
    raise UserError("export: the licence file of fmu-manipulation-toolbox is not installed")


FMI_VERSIONS = ("2.0", "3.0")  # of the container's interface (the toolbox builds both)


def export_fmu(
    scenario, out_path: Path | str, threads: bool = False, fmi_version: str = "2.0"
) -> ExportedFmu:
    """Write the scenario's system (a ``Scenario``, its swaps and settings applied) as the
    FMU ``out_path`` (its stem is the model identifier), an FMI ``fmi_version`` ("2.0" or
    "3.0") Co-Simulation FMU; its children are the scenario's FMUs, of either version.
    ``threads``: with method ``jacobi``, the children step in threads of their own. Raises
    UserError for a bad scenario or name, SimulationError if an FMU fails while the start
    state is computed."""
    out_path = Path(out_path)
    identifier = _identifier(out_path)
    if fmi_version not in FMI_VERSIONS:
        raise UserError(
            f"export: fmi_version={fmi_version!r}: expected one of {', '.join(FMI_VERSIONS)}"
        )
    alg = scenario.algorithm
    if alg.method not in ("gauss-seidel", "jacobi") or alg.options:
        given = f" with options {alg.options}" if alg.options else ""
        raise UserError(
            f"export: the FMU container steps its children by Gauss-Seidel or Jacobi "
            f"at a fixed step, with no options; {scenario.path} uses "
            f"{alg.method!r}{given}"
        )
    if threads and scenario.algorithm.method != "jacobi":
        raise UserError(
            f"threads (--threads): the children step in threads of their own with "
            f"method 'jacobi' only; {scenario.path} uses {scenario.algorithm.method!r}"
        )
    plan = make_plan(build_system(scenario))
    with tempfile.TemporaryDirectory(prefix="cruisefmu-export-") as tmp:
        try:
            built, messages = build_container(plan, identifier, Path(tmp), threads, fmi_version)
            entries = read_entries(built)
        except OSError as exc:  # e.g. the temporary folder's disk full
            raise OutputError(
                f"{out_path}: cannot build the FMU in the temporary folder: "
                f"cannot write {exc.filename or tmp}: {os_reason(exc)}"
            ) from None
    entries[CONFIG] = keep_host_inputs(entries[CONFIG], exposed_inputs(plan))
    toolbox = toolbox_version()
    original = entries[MODEL_DESCRIPTION]
    entries["documentation/index.html"] = index_html(
        plan, identifier, threads, toolbox, messages, fmi_version
    ).encode("utf-8")
    entries[LICENSE_ENTRY] = _toolbox_license()
    entries[MODEL_DESCRIPTION] = model_description(original, plan, identifier, "{}")
    guid = content_guid(entries)
    entries[MODEL_DESCRIPTION] = model_description(original, plan, identifier, guid)
    write_fmu(entries, out_path)
    return ExportedFmu(out_path, identifier, plan, guid)
