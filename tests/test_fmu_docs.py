"""docs/fmus.md says what the FMUs declare: its per-FMU tables of variables (causality,
variability, unit, start, range), of dependencies (ModelStructure/Outputs), of continuous
states (Derivatives, nominals) and of event indicators are the ones rendered here from each
built FMU's modelDescription.xml and its slave, and its tables of calls per state are the
slaves' (both interfaces).

    .venv/bin/python tests/test_fmu_docs.py FMU_DIR    # prints the tables to paste
"""
from __future__ import annotations

import importlib
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "fmus.md"
MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
SLAVES = {"EngineSimple": "engine_simple", "EngineComplex": "engine_complex",
          "Airframe": "airframe", "Autopilot": "autopilot"}


def _range(real) -> str:
    low, high = real.get("min"), real.get("max")
    if low is not None and high is not None:
        return f"{low} .. {high}"
    if low is not None:
        return f">= {low}"
    if high is not None:
        return f"<= {high}"
    return "finite"


def _names(variables, unknown, wanted) -> str:
    deps = [variables[int(i) - 1] for i in unknown.get("dependencies", "").split()]
    return ", ".join(f"`{d.get('name')}`" for d in deps if wanted(d)) or "none"


def tables(fmu: Path, model: str) -> str:
    """The markdown of one FMU's variables, dependencies, states and event indicators, from
    its modelDescription.xml (the indicators' expressions from its slave)."""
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
    structure = root.find("ModelStructure")
    is_input = lambda v: v.get("causality") == "input"  # noqa: E731
    rows += ["", "| output | depends directly on the inputs | and on the states |", "|---|---|---|"]
    for unknown in structure.find("Outputs"):
        name = variables[int(unknown.get("index")) - 1].get("name")
        rows.append(f"| `{name}` | {_names(variables, unknown, is_input)} | "
                    f"{_names(variables, unknown, lambda v: not is_input(v))} |")
    slave = getattr(importlib.import_module(f"cruisefmu_components.slaves.{SLAVES[model]}"),
                    model)(instance_name="doc")
    nominals = {s.name: s.nominal for s in slave.states}
    rows += ["", "| # | continuous state | unit | nominal | its derivative depends on |",
             "|---|---|---|---|---|"]
    for k, unknown in enumerate(structure.find("Derivatives"), 1):
        real = variables[int(unknown.get("index")) - 1].find("Real")
        state = variables[int(real.get("derivative")) - 1]
        rows.append(f"| {k} | `{state.get('name')}` | {state.find('Real').get('unit')} | "
                    f"{nominals[state.get('name')]:g} | "
                    f"{_names(variables, unknown, lambda v: True)} |")
    assert len(slave.indicators) == int(root.get("numberOfEventIndicators"))
    rows += ["", "| # | event indicator | value |", "|---|---|---|"]
    rows += [f"| {k} | `{name}` | {text} |" for k, (name, text) in enumerate(slave.indicators, 1)]
    return "\n".join(rows)


def state_table(interface: str) -> str:
    """The calls per state of one interface (components/slaves/fmi_states.py), as
    docs/fmus.md shows them."""
    from cruisefmu_components.slaves.fmi_states import MACHINES
    machine = MACHINES[interface]
    rows = ["| call | " + " | ".join(machine.states) + " |",
            "|---|" + "---|" * len(machine.states)]
    for call in machine.rows():
        allowed = machine.allowed[call]
        rows.append(f"| `{call}` | " + " | ".join("x" if s in allowed else ""
                                                  for s in machine.states) + " |")
    return "\n".join(rows)


def state_table3(interface: str) -> str:
    """The FMI 3.0 calls per state of one interface (components/slaves/fmi3_states.py), as
    docs/fmus.md shows them: the getters of every type, the setters of every type but
    Float64 and the clock functions one row each."""
    from cruisefmu_components.slaves.fmi3_states import CLOCK_CALLS, MACHINES3, TYPES
    machine = MACHINES3[interface]
    families = {"`fmi3Get{VariableType}` (every type)": [f"fmi3Get{t}" for t in TYPES],
                "`fmi3Set{VariableType}` (every type but Float64)":
                    [f"fmi3Set{t}" for t in TYPES if t != "Float64"],
                "the clock functions (`fmi3GetClock`, `fmi3SetClock`, `fmi3Get/SetInterval*`, "
                "`fmi3Get/SetShift*`)": list(CLOCK_CALLS)}
    label = {call: name for name, calls in families.items() for call in calls}
    rows = ["| call | " + " | ".join(machine.states) + " |",
            "|---|" + "---|" * len(machine.states)]
    shown = set()
    for call in machine.rows():
        name = label.get(call, f"`{call}`")
        if name in shown:
            continue
        shown.add(name)
        allowed = {frozenset(machine.allowed[c]) for c in families.get(name, [call])}
        assert len(allowed) == 1, name           # a family is allowed in the same states
        rows.append(f"| {name} | " + " | ".join("x" if st in machine.allowed[call] else ""
                                                for st in machine.states) + " |")
    return "\n".join(rows)


def test_the_doc_shows_the_fmi3_tables_of_calls_per_state():
    for interface in ("coSimulation", "modelExchange"):
        expected = state_table3(interface)
        assert expected in DOC.read_text(), f"docs/fmus.md: expected\n{expected}"


def test_every_fmi3_function_of_an_instance_has_a_row_in_each_fmi3_machine():
    """fmi3Functions.h (fmpy's copy of the standard's header): every function that takes an
    instance, but fmi3FreeInstance (always allowed), is in both tables."""
    import re
    from cruisefmu_components.slaves.fmi3_states import MACHINES3
    from cruisefmu.fmu_build.native import fmi_headers
    declared = set(re.findall(r"FMI3_Export fmi3\w+TYPE\s+(fmi3\w+);",
                              (fmi_headers() / "fmi3Functions.h").read_text()))
    of_instance = declared - {"fmi3GetVersion", "fmi3InstantiateModelExchange",
                              "fmi3InstantiateCoSimulation", "fmi3InstantiateScheduledExecution"}
    assert len(of_instance) == 71
    for machine in MACHINES3.values():
        missing = of_instance - {"fmi3FreeInstance"} - set(machine.allowed)
        assert not missing, sorted(missing)


def test_the_doc_lists_each_fmus_variables_dependencies_states_and_indicators_as_built(fmu_dir):
    text = DOC.read_text()
    for model in MODELS:
        expected = tables(fmu_dir / f"{model}.fmu", model)
        assert expected in text, f"docs/fmus.md, {model}: expected the tables\n{expected}"


def test_the_doc_shows_the_slaves_tables_of_calls_per_state():
    for interface in ("coSimulation", "modelExchange"):
        expected = state_table(interface)
        assert expected in DOC.read_text(), f"docs/fmus.md: expected\n{expected}"


if __name__ == "__main__":
    for interface in ("coSimulation", "modelExchange"):
        print(state_table(interface), end="\n\n")
    for interface in ("coSimulation", "modelExchange"):
        print(state_table3(interface), end="\n\n")
    for model in MODELS:
        print(f"### {model}\n\n{tables(Path(sys.argv[1]) / f'{model}.fmu', model)}\n")
