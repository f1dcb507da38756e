"""docs/master.md's accuracy table of the closed loop is what the code gives: the section
that benchmarks/accuracy.py writes, computed again here (the velocity step for 10 s at
every step of the table and at the reference step, about 5 s) and compared number by
number, each within one unit of its last printed digit (the wall times, which are the
machine's, are taken from the doc)."""
from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from cruisefmu.api import load_scenario
from cruisefmu.studies.convergence import closed_loop, closed_loop_markdown
from cruisefmu.studies.docs_sections import read_section

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import accuracy  # noqa: E402  (benchmarks/accuracy.py: the steps, reference and section)
from helpers.doc_numbers import assert_same_numbers  # noqa: E402

@pytest.fixture(scope="module")
def section() -> str:
    text = read_section(accuracy.DOC, accuracy.SECTION)
    assert text is not None, f"{accuracy.DOC} has no section {accuracy.SECTION}"
    return text.split("\n\n", 1)[1]   # after the paragraph of the machine and the date


def test_the_closed_loop_accuracy_table_of_the_docs_is_what_the_code_gives(fmu_dir, section):
    walls = {float(row[1]): float(row[-2]) for row in
             (line.split("|") for line in section.splitlines() if re.match(r"\| \d", line))}
    assert sorted(walls) == sorted(accuracy.STEPS)
    sc = load_scenario(accuracy.SCENARIO, fmu_dir=fmu_dir)
    points, _ = closed_loop(sc, accuracy.STEPS, accuracy.REFERENCE_STEP_S, accuracy.DURATION_S)
    now = closed_loop_markdown(points, accuracy.REFERENCE_STEP_S, accuracy.DURATION_S, walls)
    assert_same_numbers(section, now)


def test_the_table_shows_first_order_coupling():
    """The numbers the docs quote: the error halves with the step (order 1 within 0.2)."""
    text = read_section(accuracy.DOC, accuracy.SECTION)
    low, high = map(float, re.search(r"log 2 is ([\d.]+)\.\.([\d.]+)", text).groups())
    assert 0.8 <= low <= high <= 1.2
