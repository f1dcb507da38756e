"""The accuracy sections benchmarks/accuracy.py writes are what the code gives:
docs/master.md's table of the closed loop, computed again here (the velocity step for 10 s at
every step of the table and at the reference step, about 5 s) and compared number by number,
each within one unit of its last printed digit (the wall times, which are the machine's, are
taken from the doc); rows of docs/benchmarks.md's accuracy against cost, and its figure."""
from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from cruisefmu.api import load_scenario
from cruisefmu.studies.accuracy import Reference, table_row
from cruisefmu.studies.convergence import closed_loop, closed_loop_markdown
from cruisefmu.studies.docs_sections import read_section

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import accuracy  # noqa: E402  (benchmarks/accuracy.py: the steps, reference and section)
from helpers.doc_numbers import assert_same_numbers, unit_of_last_digit  # noqa: E402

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


@pytest.fixture(scope="module")
def cost_section() -> str:
    text = read_section(accuracy.BENCHMARKS, accuracy.COST_SECTION)
    assert text is not None, f"{accuracy.BENCHMARKS} has no section {accuracy.COST_SECTION}"
    return text


def test_the_accuracy_against_cost_rows_of_the_docs_are_what_the_code_gives(fmu_dir, cost_section):
    """docs/benchmarks.md, "Accuracy against cost": the velocity step's rows of Gauss-Seidel
    at 0.01 s, Gauss-Seidel with linear extrapolation at 0.02 s and the adaptive step at rtol
    1e-3 computed again (the reference and three runs, about 6 s), every error and step count
    within one unit of its last printed digit (the wall times are the machine's)."""
    table = cost_section.split("**velocity step**:", 1)[1].split("**combined step**:", 1)[0]
    rows = {tuple(c.strip() for c in line.split("|")[1:3]): line
            for line in table.splitlines() if line.startswith("| ") and not line.startswith("| method")}
    sc = load_scenario(accuracy.SCENARIOS["velocity step"], fmu_dir=fmu_dir).with_stop_time(
        accuracy.DURATION_S)
    reference = Reference.of(sc, accuracy.DURATION_S, accuracy.REFERENCE_STEP_S)
    for m in accuracy.methods():
        if (m.family, m.parameter) not in {("Gauss-Seidel, constant", "0.01"),
                                           ("Gauss-Seidel, linear", "0.02"), ("adaptive", "rtol 0.001")}:
            continue
        errors, steps, _ = accuracy.measure(m, sc, reference, None)
        doc = rows[(m.family, m.parameter)]
        now = table_row(m.family, m.parameter, steps, errors, None)
        cells = [c.strip() for c in doc.split("|")[1:-2]]   # without the wall time
        for a, b in zip(cells[2:], [c.strip() for c in now.split("|")[1:-2]][2:]):
            assert abs(float(a) - float(b)) <= 1.0001 * unit_of_last_digit(a), (m, a, b)


def test_the_figure_of_accuracy_against_cost_is_shipped_and_shown(cost_section):
    assert accuracy.FIGURE.is_file() and accuracy.FIGURE.stat().st_size > 10_000
    assert "](../benchmarks/accuracy.png)" in cost_section
