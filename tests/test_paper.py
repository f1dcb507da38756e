"""The paper's experiments end to end: calibration, designs, both engines, report, figures."""
import json
import math
import re
import subprocess
from pathlib import Path

import pytest

from cruisefmu.studies import experiments as ex
from cruisefmu.studies.paper.study import run_study
from cruisefmu.studies.paper_data import DESIGNS, FLOWN

ROOT = Path(__file__).parents[1]
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="module")
def study_and_progress(fmu_dir, tmp_path_factory):
    """The study, run once with its progress written to a log (not a terminal), its
    temporary files in a folder of their own (what is left there: the last item)."""
    import contextlib
    import io
    import tempfile
    out = tmp_path_factory.mktemp("paper")
    temporary = tmp_path_factory.mktemp("paper_tmp")
    log, stages = io.StringIO(), []
    before, tempfile.tempdir = tempfile.tempdir, str(temporary)
    try:
        with contextlib.redirect_stderr(log):
            metrics = run_study(out, fmu_dir, SCENARIOS, log=stages.append,
                                designs_dir=SCENARIOS / "designs", progress=True)
    finally:
        tempfile.tempdir = before
    return out, metrics, log.getvalue(), stages, sorted(p.name for p in temporary.iterdir())


@pytest.fixture(scope="module")
def study(study_and_progress):
    return study_and_progress[:2]


def test_the_study_leaves_nothing_in_the_temporary_folder(study_and_progress):
    assert study_and_progress[4] == []


def test_progress_in_a_log_is_one_line_per_ten_percent_without_carriage_returns(
        study_and_progress):
    progress = study_and_progress[2]
    assert "\r" not in progress
    lines = [line for line in progress.splitlines() if line.startswith("paper runs: ")]
    assert [line.split()[2] for line in lines] == [f"{p}%" for p in range(10, 101, 10)]


def _runs(metrics):
    for key, entry in metrics["experiments"].items():
        for designed, block in entry["by_design"].items():
            for flown, r in block["engines"].items():
                yield key, designed, flown, r


def test_report_metrics_and_runs_are_complete(study):
    out, metrics = study
    assert json.loads((out / "metrics.json").read_text())["experiments"].keys() == {e.key for e in ex.EXPERIMENTS}
    report = (out / "report.md").read_text()
    for exp in ex.EXPERIMENTS:
        assert exp.title in report
    assert len(list(_runs(metrics))) == 3 * len(DESIGNS) * len(FLOWN)
    for key, designed, flown, r in _runs(metrics):
        assert (out / "runs" / key / f"design_{designed}__engine_{flown}" / "results.csv").is_file()
        assert {"steady_throttle", "time_at_full_throttle_s", "final_speed_error_mps",
                "final_gamma_error_deg", "speed", "gamma"} <= r.keys()
    prov = metrics["provenance"]
    assert prov["version"] and prov["date_utc"] and len(prov["fmus"]) == 4
    assert prov["date_utc"] in report and all(h in report for h in prov["fmus"].values())


def test_calibrated_complex_engine_flies_table4s_throttle(study):
    _, metrics = study
    assert metrics["table4"]["complex_calibrated"]["throttle_percent"] == pytest.approx(47.04, abs=0.05)
    assert metrics["table4"]["simple"]["throttle_percent"] == pytest.approx(38.25, abs=0.05)


def test_every_figure_exists_as_png_and_svg_with_reference_lines(study):
    out, _ = study
    names = ["fig2_propeller", "fig2b_power_available"]
    for suffix in ("", "_simple_design"):
        for n, exp in zip((3, 5, 7), ex.EXPERIMENTS):
            names += [f"fig{n}_{exp.key}_outputs{suffix}", f"fig{n + 1}_{exp.key}_commands{suffix}",
                      f"fig{n}b_{exp.key}_propulsion{suffix}"]
    html = (out / "report.html").read_text()
    for name in names:
        assert (out / f"{name}.png").stat().st_size > 10_000, name
        svg = (out / f"{name}.svg").read_text()
        if "outputs" in name or "power_available" in name:
            assert 'id="reference' in svg, name        # the commanded references are drawn
    assert html.count("data:image/png;base64,") == len(names)


def test_throttle_commands_and_the_throttle_axis_stay_within_the_actuator_range(study):
    from cruisefmu.flight.figures import build_commands
    out, metrics = study
    for key, designed, flown, r in _runs(metrics):
        assert 0.0 <= r["peak_throttle_command"] <= 1.0, (key, designed, flown)
    from cruisefmu.cosim.results import read_results
    for exp in ex.EXPERIMENTS:
        variants = {f: read_results(out / "runs" / exp.key / f"design_complex__engine_{f}" / "results.csv")
                    for f in FLOWN}
        fig, axes = build_commands(variants)
        lo, hi = axes[1].get_ylim()
        assert -0.05 <= lo < 0.0 and 1.0 < hi <= 1.1
        for variant in variants.values():
            assert variant["autopilot.throttle_cmd_norm"].min() >= 0.0
            assert variant["autopilot.throttle_cmd_norm"].max() <= 1.0


def test_report_html_is_rendered_markdown_with_table_headers_and_table4(study):
    out, metrics = study
    html = (out / "report.html").read_text()
    text = re.sub(r'src="data:[^"]+"', "", html)
    for raw in ("|---", "**", "![", "\n# ", "\n## ", "\n* "):
        assert raw not in text, raw
    assert text.count("<th>") > 30 and "<table>" in text
    assert "<h2>Table 4: trim at 54 m/s and 2438 m</h2>" in text
    assert "47.04" in text and "38.25" in text
    assert text.count("<figcaption>") == text.count("<img")
    # the page goes anywhere: the docs are named as text, no link leads out of the file
    assert "<code>docs/validation.md</code>" in text and "../" not in text
    assert not re.search(r'href="(?!https?://|#)', text)


def test_throttle_differences_in_points_and_percent_for_both_calibrations(study):
    out, metrics = study
    report = (out / "report.md").read_text()
    assert "percentage points" in report and "percent of the complex throttle" in report
    for exp in ex.EXPERIMENTS:
        for c in ("complex", "complex_calibrated"):
            d = metrics["experiments"][exp.key]["by_design"]["complex"]["differences"][c]
            assert f"{d['steady_throttle_difference_points']:.2f}" in report
            assert f"{d['steady_throttle_difference_percent']:.1f}" in report
            # percent of the complex throttle = points / complex throttle
            c_thr = metrics["experiments"][exp.key]["by_design"]["complex"]["engines"][c]["steady_throttle"]
            assert d["steady_throttle_difference_percent"] == pytest.approx(
                d["steady_throttle_difference_points"] / c_thr)
    # the calibrated engine needs less throttle than the decoded one: smaller differences
    for exp in ex.EXPERIMENTS:
        d = metrics["experiments"][exp.key]["by_design"]["complex"]["differences"]
        assert (d["complex_calibrated"]["steady_throttle_difference_points"]
                < d["complex"]["steady_throttle_difference_points"])


def test_designed_loops_have_the_papers_phase_margin(study):
    _, metrics = study
    for engine, d in metrics["designs"].items():
        assert d["optimizer"]["constraints_met"], engine
        assert max(re for re, _ in d["closed_loop_poles"]) < 0
        assert d["gamma_loop_margins"]["phase_margin_deg"] >= 60.0
        assert d["gamma_loop_margins"]["gain_margin_dB"] >= 20.0


def test_every_experiment_tracks_its_references_with_every_engine(study):
    _, metrics = study
    for key, designed, flown, r in _runs(metrics):
        assert abs(r["final_speed_error_mps"]) < 0.25, (key, designed, flown)
        assert abs(r["final_gamma_error_deg"]) < 0.15, (key, designed, flown)
        assert abs(r["altitude_change_m"]) < 120


def test_velocity_step_holds_gamma_and_altitude_and_saturates_the_complex_engine(study):
    _, metrics = study
    e = metrics["experiments"]["velocity"]["by_design"]["complex"]["engines"]
    for flown in ("complex", "complex_calibrated"):
        assert max(abs(g) for g in e[flown]["gamma_range_deg"]) < 0.3, flown
        assert max(abs(h) for h in e[flown]["altitude_range_m"]) < 1.0, flown
    # the design's constraint, with the engine it is made with; the calibrated engine has
    # 5.6 % more power and leaves full throttle sooner
    assert e["complex"]["time_at_full_throttle_s"] > 4.0
    assert e["complex"]["time_at_full_throttle_s"] > e["complex_calibrated"]["time_at_full_throttle_s"]
    assert e["complex"]["time_at_full_throttle_s"] > e["simple"]["time_at_full_throttle_s"] > 0


def test_simple_engine_needs_less_throttle_than_complex_at_every_steady_state(study):
    """The paper's central finding, as it comes out of the two engine models."""
    _, metrics = study
    for key, entry in metrics["experiments"].items():
        for designed, block in entry["by_design"].items():
            e = block["engines"]
            for c in ("complex", "complex_calibrated"):
                assert e["simple"]["steady_throttle"] < e[c]["steady_throttle"], (key, designed)


def test_experiment1_readings_are_all_run(study):
    _, metrics = study
    readings = metrics["velocity_readings"]
    assert set(readings) == {r.key for r in ex.READINGS}
    for r in readings.values():
        assert math.isfinite(r["final_speed_error_percent"])
    # the linear plant without the throttle limit reaches the speed at least as well
    assert abs(readings["linear_unlimited"]["final_speed_error_mps"]) <= abs(
        readings["linear_limited"]["final_speed_error_mps"]) + 1e-3


def test_docs_validation_carries_the_generated_numbers_of_the_study(study):
    from cruisefmu.studies.docs import VALIDATION_DOC, VALIDATION_SECTION, validation_markdown
    from cruisefmu.studies.docs_sections import read_section
    _, metrics = study
    expected = validation_markdown(metrics).rstrip() + "\n"
    assert read_section(VALIDATION_DOC, VALIDATION_SECTION) == expected


@pytest.mark.slow
def test_make_demo_leaves_git_status_clean():
    """`make demo` writes only below out/ and fmus/ (both ignored)."""
    def status():
        return subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True,
                              text=True, check=True).stdout
    before = status()
    subprocess.run(["make", "demo"], cwd=ROOT, check=True, capture_output=True)
    assert status() == before


def test_paper_without_redesign_says_where_the_designs_were_read_and_never_matches(
        study_and_progress):
    """The designs read from scenarios/designs are the shipped files themselves: comparing
    them with the shipped ones could not fail, so nothing is compared or said to match."""
    out, metrics, _, stages, _ = study_and_progress
    report = (out / "report.md").read_text()
    for engine, d in metrics["designs"].items():
        assert d["source"] == "read" and d["file"] == f"scenarios/designs/autopilot_{engine}.toml"
        assert d["shipped_matches"] is None and d["shipped_comparison"] is None
        assert f"read from `{d['file']}`" in report
        assert any(f"read from {d['file']}" in line for line in stages)
    assert "matches" not in report and not any("matches" in line for line in stages)


def test_every_row_of_table_c_that_differs_from_the_paper_is_in_the_summary(study):
    """A row whose sign, order of magnitude or bound differs (the flight-path step's final
    speed difference, the other sign here) is listed under "What agrees, what differs"."""
    from cruisefmu.studies.paper.findings import paper_rows, summary
    out, metrics = study
    text = "\n".join(summary(metrics))
    rows = paper_rows(metrics)
    differing = [r for r in rows if r.departures()]
    assert "flight path: final speed difference complex - simple" in [r.quantity for r in differing]
    for row in rows:
        assert (f"* {row.quantity}: paper" in text) is bool(row.departures()), row.quantity
    assert text in (out / "report.md").read_text()


def test_the_summarys_verdicts_follow_the_numbers(study):
    """The same report from numbers that say otherwise says otherwise: no sentence of the
    summary is written whatever the numbers."""
    import copy
    from cruisefmu.studies.paper.findings import departure, summary
    _, metrics = study
    m = copy.deepcopy(metrics)
    d = m["experiments"]["velocity"]["by_design"]["simple"]["differences"]["complex"]
    d["steady_throttle_difference_points"] = -1.0
    m["experiments"]["velocity"]["by_design"]["complex"]["engines"]["simple"][
        "final_speed_error_percent"] = 30.0
    m["experiments"]["velocity"]["by_design"]["complex"]["engines"]["complex"][
        "time_at_full_throttle_s"] = 3.0
    text = "\n".join(summary(m))
    assert "**Differs: the central finding.**" in text and "-1.00 points" in text
    assert "**Agrees: experiment 1, simple engine.**" in text
    assert "met by neither" in text
    assert "velocity: final speed error, simple engine: paper" not in text
    assert departure(-0.03, 0.07) == "the opposite sign"
    assert departure(0.9, 32.0).endswith("an order of magnitude apart")
    assert departure(6.7, 5.0) is None and departure(0.5, bound=("within ±", 0.3)) is not None
