"""The docs: each generated section is what its generator gives, writing one section leaves
the rest of its file alone, and what the docs tell a user to run exists and does as said."""
import re
import subprocess
import sys
from pathlib import Path

from cruisefmu.studies.docs import (DESIGN_DOC, DESIGN_SECTION, design_markdown,
                                    shipped_records)
from cruisefmu.studies.docs_sections import read_section, write_head, write_section


def test_docs_design_md_carries_the_generated_section_of_the_shipped_designs():
    section = read_section(DESIGN_DOC, DESIGN_SECTION)
    assert section is not None
    assert section == design_markdown(shipped_records()).rstrip() + "\n"


def test_the_design_section_names_both_designs_and_every_criterion():
    text = design_markdown(shipped_records())
    assert "designed with complex" in text and "designed with simple" in text
    assert text.count("\n| ") > 20 and "### Closed-loop poles" in text


def test_a_section_is_replaced_in_place_and_the_text_around_it_kept(tmp_path):
    doc = tmp_path / "d.md"
    doc.write_text("# Title\n\nbefore\n\n<!-- section:a -->\nold\n<!-- /section:a -->\n"
                   "after\n", encoding="utf-8")
    assert write_section(doc, "a", "new\nlines\n")
    assert doc.read_text() == ("# Title\n\nbefore\n\n<!-- section:a -->\nnew\nlines\n"
                               "<!-- /section:a -->\nafter\n")
    assert read_section(doc, "a") == "new\nlines\n"
    assert not write_section(doc, "a", "new\nlines")       # unchanged: the file is not written


def test_a_missing_section_is_appended_and_the_head_rewritten_keeps_every_section(tmp_path):
    doc = tmp_path / "b.md"
    write_section(doc, "one", "1")
    write_section(doc, "two", "2")
    write_head(doc, "# Head\n\ntext")
    assert doc.read_text() == ("# Head\n\ntext\n\n<!-- section:one -->\n1\n<!-- /section:one -->\n"
                               "\n<!-- section:two -->\n2\n<!-- /section:two -->\n")
    write_section(doc, "one", "uno")
    assert read_section(doc, "one") == "uno\n" and read_section(doc, "two") == "2\n"
    assert read_section(doc, "three") is None


DOCS = [Path(__file__).resolve().parents[1] / "README.md",
        *sorted((Path(__file__).resolve().parents[1] / "docs").glob("*.md"))]


def test_every_python_dash_m_in_the_docs_names_a_module_that_exists():
    """A module the docs tell a user to run exists (fmpy 0.3.32 has no fmpy.command_line)."""
    import importlib.util
    named = {m for doc in DOCS
             for m in re.findall(r"python3? -m ([A-Za-z_][\w.]*)", doc.read_text(encoding="utf-8"))}
    assert named
    for module in sorted(named):
        assert importlib.util.find_spec(module) is not None, module


def test_the_fmpy_command_of_docs_fmus_md_runs(fmu_dir, tmp_path):
    line = next(ln for ln in (DOCS[0].parent / "docs" / "fmus.md").read_text().splitlines()
                if "bin/fmpy info" in ln)
    command = line.split("#")[0].split()
    assert command[:2] == [".venv/bin/fmpy", "info"]
    fmpy = Path(sys.executable).with_name("fmpy")
    res = subprocess.run([str(fmpy), "info", str(fmu_dir / Path(command[2]).name)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "EngineSimple" in res.stdout and "thrust_N" in res.stdout


def test_the_table_of_shipped_scenarios_names_every_one_and_the_exits_are_as_the_docs_say():
    """docs/scenarios.md lists each file of scenarios/; docs/sweeps.md names the one made to
    end in ground contact, with the exit status tests/test_shipped_files.py checks."""
    from test_shipped_files import ENDS_IN_GROUND_CONTACT, SHIPPED_SCENARIOS
    root = DOCS[0].parent
    table = [ln for ln in (root / "docs" / "scenarios.md").read_text().splitlines()
             if ln.startswith("| `") and ln.split("`")[1].endswith(".toml")]
    assert sorted(ln.split("`")[1] for ln in table[:len(SHIPPED_SCENARIOS)]) == SHIPPED_SCENARIOS
    sweeps = " ".join((root / "docs" / "sweeps.md").read_text().split())
    for name in ENDS_IN_GROUND_CONTACT:
        assert f"except `{name}`" in sweeps and "`terminated`, exit 1" in sweeps
