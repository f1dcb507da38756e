"""docs/api.md: every Python block runs as written, in order, in one namespace, from a
folder laid out like the repository (fmus/ and scenarios/ with the shipped design)."""
import re
import shutil
from pathlib import Path

import pytest

import cruisefmu

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "api.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
README = [b for b in re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(encoding="utf-8"),
                                re.S) if "import cruisefmu" in b]


@pytest.fixture(scope="module")
def repo_like(fmu_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("repo")
    (root / "fmus").symlink_to(fmu_dir, target_is_directory=True)
    shutil.copytree(ROOT / "scenarios", root / "scenarios")
    return root


def test_the_doc_has_an_example_for_every_public_function():
    public = [n for n in cruisefmu.__all__ if n != "__version__" and n[0].islower()]
    code = "\n".join(BLOCKS)
    assert public and all(f"cruisefmu.{n}(" in code for n in public), public
    for name in ("SystemBuilder", "InstancePool", "TimedEvent", "TrimInitializer",
                 "read_results"):
        assert f"cruisefmu.{name}" in code, name


def test_every_example_in_the_doc_runs(repo_like, monkeypatch, capsys):
    monkeypatch.chdir(repo_like)
    namespace = {}
    for i, block in enumerate(BLOCKS):
        try:
            exec(compile(block, f"docs/api.md block {i + 1}", "exec"), namespace)
        except Exception as exc:
            pytest.fail(f"docs/api.md block {i + 1} raised {type(exc).__name__}: {exc}\n{block}")
    out = capsys.readouterr().out
    assert "completed" in out and "velocity_step" in out
    assert namespace["result"].ok and namespace["trimmed"].ok and namespace["both"].ok


def test_the_readme_scripting_example_runs(repo_like, monkeypatch, capsys):
    monkeypatch.chdir(repo_like)
    assert README
    for block in README:
        exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "EngineComplex completed" in out and "EngineSimple completed" in out
