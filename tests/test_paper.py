"""The paper's experiments end to end: designs, both engines, report and metrics."""
import json
from pathlib import Path

import pytest

from cruisefmu.studies import experiments as ex
from cruisefmu.studies.paper import ENGINES, run_study

SCENARIOS = Path(__file__).parents[1] / "scenarios"


@pytest.fixture(scope="module")
def study(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    metrics = run_study(out, fmu_dir, SCENARIOS, log=lambda *a: None)
    return out, metrics


def _runs(metrics):
    for key, entry in metrics["experiments"].items():
        for designed, block in entry["by_design"].items():
            for flown, r in block["engines"].items():
                yield key, designed, flown, r


def test_report_metrics_and_figures_are_complete(study):
    out, metrics = study
    assert json.loads((out / "metrics.json").read_text())["experiments"].keys() == {e.key for e in ex.EXPERIMENTS}
    report = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for exp in ex.EXPERIMENTS:
        assert exp.title in report
    pngs = sorted(p.name for p in out.glob("fig*.png"))
    assert len(pngs) == 6 and pngs[0].startswith("fig3_") and pngs[-1].startswith("fig8_")
    assert html.count("data:image/png;base64,") == 6
    assert len(list(_runs(metrics))) == 3 * 2 * 2
    for key, designed, flown, r in _runs(metrics):
        assert (out / "runs" / key / f"design_{designed}__engine_{flown}" / "results.csv").is_file()
        assert {"steady_throttle", "time_at_full_throttle_s", "final_speed_error_mps",
                "final_gamma_error_deg", "speed", "gamma"} <= r.keys()


def test_designed_loops_are_stable_with_positive_margins(study):
    _, metrics = study
    for engine, d in metrics["designs"].items():
        assert d["optimizer"]["constraints_met"], engine
        assert max(re for re, _ in d["closed_loop_poles"]) < 0
        for loop in ("gamma_loop_margins", "speed_loop_margins"):
            assert d[loop]["gain_margin_dB"] > 6 and d[loop]["phase_margin_deg"] > 30


def test_every_experiment_tracks_its_references_with_both_engines(study):
    _, metrics = study
    for key, designed, flown, r in _runs(metrics):
        assert abs(r["final_speed_error_mps"]) < 0.25, (key, designed, flown)
        assert abs(r["final_gamma_error_deg"]) < 0.15, (key, designed, flown)
        assert abs(r["altitude_change_m"]) < 120


def test_simple_engine_needs_less_throttle_than_complex_at_every_steady_state(study):
    """The paper's central finding, as it comes out of the two engine models."""
    _, metrics = study
    for key, entry in metrics["experiments"].items():
        for designed, block in entry["by_design"].items():
            e = block["engines"]
            assert e["simple"]["steady_throttle"] < e["complex"]["steady_throttle"], (key, designed)
            assert block["differences"]["steady_throttle_difference_percent"] > 0


def test_velocity_step_saturates_the_complex_engine_longer(study):
    _, metrics = study
    e = metrics["experiments"]["velocity"]["by_design"]["complex"]["engines"]
    assert e["complex"]["time_at_full_throttle_s"] > e["simple"]["time_at_full_throttle_s"] > 0
