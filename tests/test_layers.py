"""The layout: the modules of cruisefmu/ and components/ import each other without a cycle
(imports inside functions counted), none is over 500 lines, and the studies sit between
flight knowledge and the CLI/API (every arrow points down)."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# folder -> the name it is imported by (components/ is installed as cruisefmu_components)
PACKAGES = {"cruisefmu": "cruisefmu", "components": "cruisefmu_components"}
MAX_LINES = 500


def _modules() -> dict[str, tuple[Path, bool]]:
    """{dotted name: (file, is a package __init__)} of every module of the packages."""
    found = {}
    for folder, package in PACKAGES.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = [package] + list(path.relative_to(ROOT / folder).with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            found[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return found


MODULES = _modules()


def _absolute(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _known(name: str) -> str | None:
    """The module of ours that importing ``name`` runs (its longest known prefix)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def imports_of(module: str) -> set[str]:
    """Our modules that ``module`` imports anywhere in its code (module level, functions,
    TYPE_CHECKING blocks); ``from pkg import sub`` counts as an import of pkg.sub."""
    path, is_package = MODULES[module]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node, module, is_package)
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base
                     for a in node.names]
        else:
            continue
        out |= {m for m in map(_known, names) if m and m != module}
    return out


GRAPH = {m: imports_of(m) for m in MODULES}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as a list of modules (first = last), or None."""
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == "open":
                return stack[stack.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = "done"
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_no_import_cycle_among_the_modules_counting_imports_inside_functions():
    cycle = _cycle(GRAPH)
    assert cycle is None, " -> ".join(cycle)


def test_the_cycle_finder_finds_a_cycle_through_a_function_level_import():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycle(graph) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None
    # the studies' old detour, paper -> report -> paper (inside a function), is one
    assert _cycle({"paper": {"report"}, "report": {"paper"}}) == ["paper", "report", "paper"]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_is_over_500_lines(module):
    lines = len(MODULES[module][0].read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_LINES, f"{MODULES[module][0].relative_to(ROOT)}: {lines} lines"


def _in(module: str, *prefixes: str) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def test_the_studies_import_neither_the_cli_nor_the_api_and_nothing_below_imports_them():
    for module, imported in GRAPH.items():
        if _in(module, "cruisefmu.studies"):
            up = {m for m in imported if _in(m, "cruisefmu.cli", "cruisefmu.api", "cruisefmu.runs")}
            assert not up, (module, up)
        if _in(module, "cruisefmu.cosim", "cruisefmu.flight", "cruisefmu_components"):
            studies = {m for m in imported if _in(m, "cruisefmu.studies")}
            assert not studies, (module, studies)


def test_the_papers_data_is_a_leaf_of_the_studies():
    """paper_data holds the paper's numbers; it imports only the port contracts."""
    assert GRAPH["cruisefmu.studies.paper_data"] == {"cruisefmu_components.ports"}


def test_no_module_imports_the_model_code_by_its_folder_name():
    """components/ is installed as cruisefmu_components: an import of the bare folder name
    would load a second copy of every model module (two classes of each error)."""
    for module, (path, is_package) in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            else:
                continue
            assert not any(n == "components" or n.startswith("components.") for n in names), module
