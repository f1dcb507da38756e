"""The generated sections of the docs: each is what its generator gives, and writing one
section leaves the rest of its file alone."""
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
