"""docs/master.md's accuracy of the model-exchange algorithm is what the code gives: the
section benchmarks/model_exchange.py writes, computed again here (the velocity step for 30 s
with model-exchange at each tolerance of the table and with Gauss-Seidel, and the continuous
reference) and compared number by number, each within one unit of its last printed digit
(the wall times, which are the machine's, are taken from the doc)."""
from __future__ import annotations

import sys
from pathlib import Path

from cruisefmu.api import load_scenario
from cruisefmu.studies.docs_sections import read_section
from cruisefmu.studies.exchange import accuracy, accuracy_markdown

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import model_exchange  # noqa: E402  (benchmarks/model_exchange.py: the tolerances and section)
from helpers.doc_numbers import assert_same_numbers  # noqa: E402


def test_the_model_exchange_accuracy_of_the_docs_is_what_the_code_gives(fmu_dir):
    text = read_section(model_exchange.MASTER, model_exchange.SECTION)
    assert text is not None, f"{model_exchange.MASTER} has no section {model_exchange.SECTION}"
    section = text.split("\n\n", 1)[1]   # after the paragraph of the machine and the date
    rows = [[cell.strip() for cell in line.split("|")[1:-1]] for line in section.splitlines()
            if line.startswith("| model-exchange,") or line.startswith("| gauss-seidel,")]
    walls = {row[0]: float(row[-1]) for row in rows}
    sc = load_scenario(model_exchange.SCENARIO, fmu_dir=fmu_dir)
    points = accuracy(sc, model_exchange.TOLERANCES)
    assert [p.label for p in points] == list(walls)
    duration = sc.algorithm.stop_time_s - sc.algorithm.start_time_s
    assert_same_numbers(section, accuracy_markdown(points, duration, walls))
    default = next(p for p in points if p.tolerance == 1e-6)   # what the section says of them
    gauss_seidel = points[-1]
    assert all(gauss_seidel.errors[n] >= 10 * default.errors[n] for n in default.errors)
