"""report.md of the paper study, from its metrics (``cruisefmu.studies.paper.study``) and
its figures: what agrees and what differs, then Tables A-H. Only the *paper* columns are
the paper's numbers (``cruisefmu.studies.paper_data``).
"""
from __future__ import annotations

import math
from pathlib import Path

from cruisefmu_components.engines import SimpleEngineParams

from .. import experiments as ex
from ..paper_data import (CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M, DESIGNS, ENGINE_LABELS, FLOWN,
                          PAPER_FULL_THROTTLE_S, PAPER_MARGINS, PAPER_RESULTS, TABLE4,
                          VELOCITY_STEP_MPS)

VELOCITY = PAPER_RESULTS["velocity"]
SIMPLE_ERROR_PERCENT = VELOCITY["simple_final_error_percent"]   # "does not attain ... 32 percent"
PAPER_THROTTLE_PERCENT = {e: 100 * x for e, x in TABLE4["throttle_norm"].items()}
PAPER_GM, PAPER_PM = PAPER_MARGINS["gain_margin_dB"], PAPER_MARGINS["phase_margin_deg"]


def _f(v, fmt=".3f"):
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def table(header, rows) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines + [""]


def _shipped_cell(d: dict) -> str:
    """The shipped design file against this design (``design_file.compare_designs``)."""
    c = d.get("shipped_comparison")
    if c is None:
        return "–"
    if c["identical"]:
        return "matches"
    if c["same"]:
        return f"matches to {100 * c['largest_tuning_change'][1]:.2g} % (the optimizer's resolution)"
    return "differs"


def _docs_link(out_dir: Path, name: str) -> str:
    """A document of the repository, named as text: the report goes anywhere (``--out``) and
    report.html is one self-contained file, where a relative link would lead nowhere."""
    return f"`docs/{name}`"


def difference(m, key, designed="complex", complex_key="complex"):
    return m["experiments"][key]["by_design"][designed]["differences"][complex_key]


def summary(m: dict, out_dir: Path) -> list[str]:
    """What agrees, what differs, why: a few lines computed from the metrics."""
    t4, cal = m["table4"], m["calibration"]
    dc = m["designs"]["complex"]
    g = dc["gamma_loop_margins"]
    vel = m["experiments"]["velocity"]["by_design"]["complex"]["engines"]
    pts = {k: difference(m, k)["steady_throttle_difference_points"]
           for k in ("velocity", "flight_path", "combined")}
    cpts = {k: difference(m, k, complex_key="complex_calibrated")["steady_throttle_difference_points"]
            for k in pts}
    paper = {e.key: e.paper["throttle_difference"] for e in ex.EXPERIMENTS}
    ratios = [difference(m, k, complex_key=c)["steady_throttle_difference_percent"]
              / difference(m, k, complex_key=c)["steady_throttle_difference_points"]
              for k in pts for c in ("complex", "complex_calibrated")]
    gr = vel["complex"]["gamma_range_deg"]
    hr = vel["complex"]["altitude_range_m"]
    readings = m["velocity_readings"]
    best = min(readings, key=lambda k: abs(readings[k]["final_speed_error_percent"]
                                           - SIMPLE_ERROR_PERCENT))
    return [
        "## What agrees, what differs, and why", "",
        "* **Agrees: the central finding.** In every experiment and with both designs the simple "
        "engine holds the steady state with less throttle than the complex one, because it has "
        "more power available at the same speed (Fig. 2b).",
        "* **Agrees: Table 4's airframe trim** to "
        f"{abs(t4['complex']['alpha_deg'] - TABLE4['alpha_deg']):.2f} deg of alpha and "
        f"{abs(t4['complex']['elevator_deg'] - TABLE4['elevator_deg']):.2f} deg of elevator (a "
        f"1.8 percent lift gap in the decoded C_L, {_docs_link(out_dir, 'validation.md')} section 3.1). "
        f"The simple engine's throttle {t4['simple']['throttle_percent']:.2f} % is calibrated "
        "(eta), as is the complex engine's in its calibrated setting "
        f"({cal['parameter']} = {cal['value']:.4f}: "
        f"{t4['complex_calibrated']['throttle_percent']:.2f} % against the paper's "
        f"{PAPER_THROTTLE_PERCENT['complex']:.2f} %; decoded: {t4['complex']['throttle_percent']:.2f} %).",
        "* **Throttle differences, in percentage points** (the reading the paper's figures "
        f"support): paper {paper['velocity']:g} / {paper['flight_path']:g} / {paper['combined']:g}; "
        f"calibrated complex engine {cpts['velocity']:.1f} / {cpts['flight_path']:.1f} / "
        f"{cpts['combined']:.1f}; decoded {pts['velocity']:.1f} / {pts['flight_path']:.1f} / "
        f"{pts['combined']:.1f}. As percent of the complex throttle they are {min(ratios):.1f} to "
        f"{max(ratios):.1f} times as large (Table C) and match none of the paper's numbers.",
        f"* **Margins.** Flight-path loop {g['gain_margin_dB']:.1f} dB / {g['phase_margin_deg']:.1f} deg "
        f"(paper {PAPER_GM:g} dB / {PAPER_PM:g} deg), as constraints of the tuning "
        f"({_docs_link(out_dir, 'design.md')}).",
        "* **Velocity step.** Complex engine at full throttle for "
        f"{vel['complex']['time_at_full_throttle_s']:.2f} s decoded, "
        f"{vel['complex_calibrated']['time_at_full_throttle_s']:.2f} s calibrated (paper: more than "
        f"{PAPER_FULL_THROTTLE_S:g} s; the design holds it for the decoded engine it is made "
        "with); flight-path angle "
        f"{gr[0]:+.2f} … {gr[1]:+.2f} deg and altitude {hr[0]:+.2f} … {hr[1]:+.2f} m "
        f"(paper's axes: {VELOCITY['gamma_band_deg']:g} deg and {VELOCITY['altitude_band_m']:g} m).",
        "* **Differs: experiment 1, simple engine.** The paper says the simple model does not attain "
        f"the speed ({SIMPLE_ERROR_PERCENT:g} percent error). Here it attains it to "
        f"{vel['simple']['final_speed_error_percent']:.1f} percent of the step; of the readings "
        f"tried, '{best}' comes closest ({readings[best]['final_speed_error_percent']:.1f} percent). "
        f"None reproduces {SIMPLE_ERROR_PERCENT:g} percent (section *Experiment 1 with the simple "
        "engine*).",
        "* **Why the closed-loop curves can differ.** Eq. 38 is only partly legible and the paper "
        "gives neither the LQR weights, the actuator models nor the tuning criteria: the gains here "
        "come from this project's constrained optimization, so the curves compare in shape and "
        "size, not digit for digit.", ""]


def render_markdown(m: dict, figs: dict, out_dir: Path) -> str:
    prov = m["provenance"]
    L = ["# The engine model and the cruise autopilot: the paper's experiments reproduced", "",
         "Generated by `cruisefmu paper` from the models and FMUs of this repository; only the "
         "numbers in the *paper* columns are copied from AIAA 2016-3538. The `docs/...` files "
         "named below are in the cruisefmu repository at the commit given here.", "",
         f"*{prov['date_utc']} · cruisefmu {prov['version']} · commit "
         f"{prov['commit'] or 'unknown (not a git checkout)'}*", ""]
    L += summary(m, out_dir)

    # Table 4
    t4 = m["table4"]
    L += [f"## Table 4: trim at {CRUISE_AIRSPEED_MPS:g} m/s and {CRUISE_ALTITUDE_M:g} m", "",
          "**Table A.** The trim of each engine beside the paper's. The airframe trim does not "
          "depend on the engine; the engine sets only the throttle.", ""]
    rows = []
    for key, label, unit in (("alpha_deg", "angle of attack alpha", "deg"),
                             ("theta_deg", "pitch angle theta", "deg"),
                             ("elevator_deg", "elevator", "deg")):
        rows.append([label, unit, f"{TABLE4[key]:.3f}", *(f"{t4[e][key]:.3f}" for e in FLOWN)])
    rows.append(["throttle", "%", f"{PAPER_THROTTLE_PERCENT['simple']:.2f} (simple), "
                 f"{PAPER_THROTTLE_PERCENT['complex']:.2f} (complex)",
                 *(f"{t4[e]['throttle_percent']:.2f}" for e in FLOWN)])
    rows.append(["full-throttle P_av", "kW", "–",
                 *(f"{t4[e]['power_available_W'] / 1e3:.3f}" for e in FLOWN)])
    L += table(["quantity", "unit", "paper", *(ENGINE_LABELS[e] for e in FLOWN)], rows)
    cal = m["calibration"]
    L += [f"The calibrated complex engine is the decoded one with `{cal['parameter']} = "
          f"{cal['value']:.6f}`, found by a root-find on the trim throttle "
          f"(`cruisefmu.studies.calibration`); the simple engine's propeller efficiency "
          f"{SimpleEngineParams().propeller_efficiency:g} is "
          f"calibrated the same way. Why a power factor, and which reading of the paper it "
          f"supports: {_docs_link(out_dir, 'validation.md')} sections 3.4 and 3.5.", ""]
    for name, caption in figs["engines"]:
        L += [f"![{caption}]({name})", ""]

    # designs
    L += ["## Autopilot designs", "",
          "**Table B.** Margins are loop-at-a-time, broken at the actuator command with the other "
          "loop closed, on the linear model with actuators and the co-simulation's loop delay; "
          "bandwidths are -3 dB of the closed loop.", ""]
    rows = []
    for e in DESIGNS:
        d = m["designs"][e]
        g, s = d["gamma_loop_margins"], d["speed_loop_margins"]
        rows.append([e, f"{_f(g['gain_margin_dB'], '.1f')} / {g['phase_margin_deg']:.1f}",
                     f"{_f(s['gain_margin_dB'], '.1f')} / {s['phase_margin_deg']:.1f}",
                     f"{d['bandwidths']['gamma_radps']:.2f} / {d['bandwidths']['speed_radps']:.2f}",
                     f"{d['gamma_step']['settling_time_s']:.2f} / {d['speed_step']['settling_time_s']:.2f}",
                     "yes" if d["optimizer"]["constraints_met"] else
                     "no: " + ", ".join(d["optimizer"].get("unmet", [])),
                     _shipped_cell(d)])
    L += table(["designed with", "flight-path loop GM dB / PM deg", "airspeed loop GM dB / PM deg",
                 "bandwidth gamma / V rad/s", "settling gamma / V s", "constraints met",
                 "shipped design file"], rows)
    L += [f"The paper gives {PAPER_GM:g} dB and {PAPER_PM:g} deg for its flight-path loop. The "
          f"constraint set, poles and gains: {_docs_link(out_dir, 'design.md')}.", ""]

    # the paper's numbers against ours
    L += ["## The paper's numbers against this model", "",
          "**Table C.** One number a row. *decoded* and *calibrated* are the complex engine's two "
          "settings; the airframe and the simple engine are the same in both. Flown with the "
          "design made with the complex model, as in the paper.", ""]
    L += table(["quantity", "unit", "paper", "decoded", "calibrated"], _paper_rows(m))

    # 2 x 2 (x calibrated) matrix
    L += ["## Design × engine", "",
          f"**Table D.** Steady throttle (percent, mean of the last {ex.STEADY_WINDOW_S:g} s) of "
          "every design and engine; "
          "the paper designed with the complex model and flew both engines.", ""]
    rows = []
    for exp in ex.EXPERIMENTS:
        for designed in DESIGNS:
            e = m["experiments"][exp.key]["by_design"][designed]["engines"]
            rows.append([exp.key.replace("_", " "), designed,
                         *(f"{100 * e[f]['steady_throttle']:.2f}" for f in FLOWN)])
    L += table(["experiment", "designed with", *(f"flown: {ENGINE_LABELS[f]}" for f in FLOWN)], rows)

    for exp in ex.EXPERIMENTS:
        L += _experiment(m, exp, figs, DESIGNS, FLOWN)
    L += _readings(m)
    L += ["## Files", "",
          "Runs: `runs/<experiment>/design_<model>__engine_<engine>/results.csv`; designs: "
          "`designs/`; numbers: `metrics.json`; figures: PNG and SVG beside this report.", "",
          "**Table G.** The FMUs flown (SHA-256).", ""]
    L += table(["FMU", "SHA-256"], [[k, f"`{v}`"] for k, v in prov["fmus"].items()])
    return "\n".join(L) + "\n"


def _paper_rows(m: dict) -> list:
    t4 = m["table4"]
    g = m["designs"]["complex"]["gamma_loop_margins"]
    exps = m["experiments"]

    def eng(key, flown):
        return exps[key]["by_design"]["complex"]["engines"][flown]

    def both(fn, fmt):
        return [fmt.format(fn("complex")), fmt.format(fn("complex_calibrated"))]

    combined = f"about {PAPER_RESULTS['combined']['simple_mean_error_percent']:g}"

    rows = [["Table 4 angle of attack", "deg", f"{TABLE4['alpha_deg']:.3f}",
             f"{t4['complex']['alpha_deg']:.3f}", f"{t4['complex_calibrated']['alpha_deg']:.3f}"],
            ["Table 4 elevator", "deg", f"{TABLE4['elevator_deg']:.3f}",
             f"{t4['complex']['elevator_deg']:.3f}", f"{t4['complex_calibrated']['elevator_deg']:.3f}"],
            ["Table 4 throttle, simple engine", "%", f"{PAPER_THROTTLE_PERCENT['simple']:.2f}",
             f"{t4['simple']['throttle_percent']:.2f}", f"{t4['simple']['throttle_percent']:.2f}"],
            ["Table 4 throttle, complex engine", "%", f"{PAPER_THROTTLE_PERCENT['complex']:.2f}",
             f"{t4['complex']['throttle_percent']:.2f}",
             f"{t4['complex_calibrated']['throttle_percent']:.2f}"],
            ["flight-path loop gain margin", "dB", f"{PAPER_GM:g}", f"{g['gain_margin_dB']:.1f}",
             "same design"],
            ["flight-path loop phase margin", "deg", f"{PAPER_PM:g}", f"{g['phase_margin_deg']:.1f}",
             "same design"]]
    for exp in ex.EXPERIMENTS:
        n = exp.key.replace("_", " ")
        rows.append([f"{n}: steady throttle difference complex - simple", "percentage points",
                     f"{exp.paper['throttle_difference']:g}",
                     *both(lambda c: difference(m, exp.key, complex_key=c)[
                         "steady_throttle_difference_points"], "{:.2f}")])
        rows.append([f"{n}: the same difference", "percent of the complex throttle", "–",
                     *both(lambda c: difference(m, exp.key, complex_key=c)[
                         "steady_throttle_difference_percent"], "{:.1f}")])
    rows += [
        ["velocity: time at full throttle, complex engine", "s", VELOCITY["complex_full_throttle_s"],
         *both(lambda c: eng("velocity", c)["time_at_full_throttle_s"], "{:.2f}")],
        ["velocity: flight-path angle excursion, complex engine", "deg",
         f"within ±{VELOCITY['gamma_band_deg']:g} (Fig. 3 axis)",
         *both(lambda c: max(abs(x) for x in eng("velocity", c)["gamma_range_deg"]), "{:.2f}")],
        ["velocity: altitude excursion, complex engine", "m",
         f"below {VELOCITY['altitude_band_m']:g} (Fig. 3 axis)",
         *both(lambda c: max(abs(x) for x in eng("velocity", c)["altitude_range_m"]), "{:.2f}")],
        ["velocity: final speed error, simple engine", "percent of the step",
         f"{SIMPLE_ERROR_PERCENT:g}",
         f"{eng('velocity', 'simple')['final_speed_error_percent']:.1f}", "same"],
        ["flight path: final speed difference complex - simple", "m/s",
         f"{PAPER_RESULTS['flight_path']['speed_difference_mps']:g}",
         *both(lambda c: difference(m, "flight_path", complex_key=c)["final_speed_difference_mps"],
               "{:.3f}")],
        ["combined: mean speed tracking error, simple engine", "percent of the step", combined,
         f"{eng('combined', 'simple')['mean_speed_error_percent']:.1f}", "same"],
        ["combined: mean flight-path tracking error, simple engine", "percent of the step",
         combined, f"{eng('combined', 'simple')['mean_gamma_error_percent']:.1f}", "same"],
    ]
    return rows


def _experiment(m, exp, figs, designs, flown) -> list[str]:
    entry = m["experiments"][exp.key]
    L = [f"## {exp.title}", ""]
    for name, caption in figs[(exp.key, "complex")]:
        L += [f"![{caption}]({name})", ""]
    L += [f"**Table E ({exp.key.replace('_', ' ')}).** Every run. The stepped output's rise "
          "(10-90 %), settling (2 %) and overshoot; steady throttle over the last 2 s.", ""]
    rows = []
    for designed in designs:
        for f in flown:
            r = entry["by_design"][designed]["engines"][f]
            step = r["speed"] if exp.speed_step_mps else r["gamma"]
            rows.append([designed, ENGINE_LABELS[f], f"{r['final_speed_error_mps']:.3f}",
                         f"{r['final_gamma_error_deg']:.3f}", _f(step["rise_time_s"], ".2f"),
                         _f(step["settling_time_s"], ".2f"), _f(step["overshoot_percent"], ".1f"),
                         f"{r['time_at_full_throttle_s']:.2f}", f"{100 * r['steady_throttle']:.2f}",
                         f"{r['peak_throttle_command']:.2f}",
                         f"{r['gamma_range_deg'][0]:+.2f} … {r['gamma_range_deg'][1]:+.2f}",
                         f"{r['altitude_change_m']:.2f}"])
    L += table(["design", "engine", "final V error m/s", "final gamma error deg", "rise s",
                 "settling s", "overshoot %", "full throttle s", "steady throttle %",
                 "peak throttle command", "gamma range deg", "altitude change m"], rows)
    L += [f"**Table F ({exp.key.replace('_', ' ')}).** Complex minus simple engine, same design. "
          "Throttle in percentage points and in percent of the complex throttle.", ""]
    rows = []
    for designed in designs:
        for c in ("complex", "complex_calibrated"):
            d = entry["by_design"][designed]["differences"][c]
            rows.append([designed, ENGINE_LABELS[c], f"{d['steady_throttle_difference_points']:.2f}",
                         f"{d['steady_throttle_difference_percent']:.1f}",
                         f"{exp.paper['throttle_difference']:g}",
                         f"{d['final_speed_difference_mps']:.3f}",
                         f"{d['full_throttle_time_difference_s']:.2f}"])
    L += table(["design", "complex engine", "throttle difference, points",
                 "throttle difference, percent of complex", "paper (points)",
                 "final speed difference m/s", "full-throttle time difference s"], rows)
    L += ["Designed with the simple model: the same figures in the appendix.", ""]
    return L


def _readings(m) -> list[str]:
    paper = SIMPLE_ERROR_PERCENT
    L = [f"## Experiment 1 with the simple engine: what gives 'does not attain, {paper:g} "
         "percent'?", "",
         "The paper writes that with the simple engine the aircraft 'does not attain the commanded "
         f"[speed] and has a final error of {paper:g} percent'. Each candidate reading flies the "
         "velocity step with the simple engine and the design made with the complex model.", "",
         f"**Table H.** Final speed error after 30 s (percent of the {VELOCITY_STEP_MPS:g} m/s "
         "step).", ""]
    rows = []
    for reading in ex.READINGS:
        r = m["velocity_readings"][reading.key]
        rows.append([reading.title, f"{r['final_speed_error_mps']:.3f}",
                     f"{r['final_speed_error_percent']:.1f}", f"{r['time_at_full_throttle_s']:.2f}"])
    L += table(["reading", "final speed error m/s", "percent of the step", "full throttle s"], rows)
    errors = {r.key: m["velocity_readings"][r.key]["final_speed_error_percent"] for r in ex.READINGS}
    close = [k for k, v in errors.items() if abs(v - paper) < 8.0]
    if close:
        L += [f"Within 8 points of the paper's {paper:g} percent: {', '.join(close)}.", ""]
    else:
        L += [f"None of them leaves a {paper:g} percent error (the largest is "
              f"{max(errors.values()):.1f} percent): with more power available than the complex "
              "engine, the simple engine reaches the commanded speed in every reading, so the "
              "paper's number is not reproduced by any single change tried here "
              "(docs/validation.md section 3.6). The default stays Eq. 24 with the current "
              "airspeed; the Table 3 reading is the EngineSimple parameter `thrust_speed_mps`.", ""]
    return L


def appendix(figs: dict) -> list[str]:
    L = ["## Appendix: the experiments with the design made with the simple model", ""]
    for exp in ex.EXPERIMENTS:
        for designed in DESIGNS:
            if designed == "complex":
                continue
            for name, caption in figs[(exp.key, designed)]:
                L += [f"![{caption}]({name})", ""]
    return L


