"""docs/fmus.md says what the FMUs declare: its per-FMU tables of variables (causality,
variability, unit, start, range) and of direct feedthrough are the ones rendered here from
each built FMU's modelDescription.xml, and its table of calls per state is the slaves'.

    .venv/bin/python tests/test_fmu_docs.py FMU_DIR    # prints the tables to paste
"""
from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "fmus.md"
MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")


def _range(real) -> str:
    low, high = real.get("min"), real.get("max")
    if low is not None and high is not None:
        return f"{low} .. {high}"
    if low is not None:
        return f">= {low}"
    if high is not None:
        return f"<= {high}"
    return "finite"


def tables(fmu: Path) -> str:
    """The markdown of one FMU's variables and dependencies, from its modelDescription.xml."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    variables = list(root.find("ModelVariables"))
    rows = ["| variable | causality | variability | unit | start | range |",
            "|---|---|---|---|---|---|"]
    for sv in variables:
        real = sv.find("Real")
        causality = sv.get("causality")
        rows.append(f"| `{sv.get('name')}` | {causality} | {sv.get('variability')} | "
                    f"{real.get('unit') or ''} | {real.get('start') or ''} | "
                    f"{_range(real) if causality == 'parameter' else ''} |")
    rows += ["", "| output | depends directly on (ModelStructure/Outputs) |", "|---|---|"]
    for unknown in root.find("ModelStructure").find("Outputs"):
        name = variables[int(unknown.get("index")) - 1].get("name")
        deps = [variables[int(i) - 1].get("name") for i in unknown.get("dependencies", "").split()]
        rows.append(f"| `{name}` | {', '.join(f'`{d}`' for d in deps) or 'no input'} |")
    return "\n".join(rows)


def state_table() -> str:
    """The calls per state of components/slaves/fmi_states.py, as docs/fmus.md shows them."""
    from cruisefmu_components.slaves.fmi_states import ALLOWED, STATES
    rows = ["| call | " + " | ".join(STATES) + " |", "|---|" + "---|" * len(STATES)]
    for call, allowed in ALLOWED.items():
        rows.append(f"| `{call}` | " + " | ".join("x" if s in allowed else "" for s in STATES) + " |")
    return "\n".join(rows)


def test_the_doc_lists_each_fmus_variables_ranges_and_dependencies_as_built(fmu_dir):
    text = DOC.read_text()
    for model in MODELS:
        expected = tables(fmu_dir / f"{model}.fmu")
        assert expected in text, f"docs/fmus.md, {model}: expected the tables\n{expected}"


def test_the_doc_shows_the_slaves_table_of_calls_per_state():
    expected = state_table()
    assert expected in DOC.read_text(), f"docs/fmus.md: expected\n{expected}"


if __name__ == "__main__":
    print(state_table(), end="\n\n")
    for model in MODELS:
        print(f"### {model}\n\n{tables(Path(sys.argv[1]) / f'{model}.fmu')}\n")
