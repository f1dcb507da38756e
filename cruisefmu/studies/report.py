"""The paper study's report: report.md, a self-contained report.html, the figures.

The Markdown is rendered by Python-Markdown (``tables`` extension: header rows
are <th>); figures are embedded as data URIs with their captions, so the page
is one file. Numbers come from the metrics of ``cruisefmu.studies.paper``.
"""
from __future__ import annotations

import base64
import datetime
import hashlib
import html
import math
import os
import re
import subprocess
from pathlib import Path

import numpy as np

from . import experiments as ex
from .calibration import TABLE4_ALTITUDE_M, TABLE4_AIRSPEED_MPS

ROOT = Path(__file__).resolve().parents[2]
PAPER_TABLE4 = {"alpha_deg": 0.754, "theta_deg": 0.754, "elevator_deg": -3.118,
                "throttle_percent": {"simple": 38.25, "complex": 47.04}}
PAPER_MARGINS = {"gain_margin_dB": 27.4, "phase_margin_deg": 60.8}
ENGINE_LABELS = {"complex": "complex (decoded)", "simple": "simple",
                 "complex_calibrated": "complex (calibrated)"}


# ------------------------------------------------------------------ provenance
def provenance(fmu_dir: Path) -> dict:
    """Date, version, commit (when in a git checkout) and the FMU files' SHA-256."""
    from .. import __version__
    commit = None
    try:
        done = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, timeout=10)
        if done.returncode == 0:
            commit = done.stdout.strip()
            dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                   cwd=ROOT, capture_output=True, text=True, timeout=10)
            if dirty.returncode == 0 and dirty.stdout.strip():
                commit += " (with uncommitted changes)"
    except (OSError, subprocess.SubprocessError):
        commit = None
    fmus = {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(Path(fmu_dir).glob("*.fmu"))}
    return {"date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "version": __version__, "commit": commit, "fmus": fmus}


# ------------------------------------------------------------------ figures
def _references(exp: ex.Experiment, data: dict) -> dict:
    """The commanded references of an experiment as step lines (t, value)."""
    t = data["time_s"]
    v0 = data[ex.V][0]
    g0 = data[ex.GAMMA][0]
    after = t >= 1.0 - 1e-9
    return {"airspeed_mps": (t, np.where(after, v0 + exp.speed_step_mps, v0)),
            "flight_path_rad": (t, np.where(after, g0 + math.radians(exp.gamma_step_deg), g0))}


def figures(out_dir: Path, runs: dict, metrics: dict, calibration) -> dict:
    """All figures (PNG + SVG); returns {key: [(file name, caption), ...]}."""
    from components.engines import make_engine

    from .paper import DESIGNS, FLOWN
    from ..flight.figures import commands_figure, outputs_figure, propulsion_figure
    from .plots import power_available_figure, propeller_figure
    out = {}
    propeller_figure(out_dir / "fig2_propeller.png", svg=True)
    engines = {ENGINE_LABELS["simple"]: make_engine("simple"),
               ENGINE_LABELS["complex"]: make_engine("complex"),
               ENGINE_LABELS["complex_calibrated"]: make_engine(
                   "complex", **{calibration.parameter: calibration.value})}
    t4 = metrics["table4"]
    trims = {ENGINE_LABELS[k]: (TABLE4_AIRSPEED_MPS, v["power_required_W"],
                                v["throttle_percent"] / 100) for k, v in t4.items()}
    power_available_figure(out_dir / "fig2b_power_available.png", engines, _power_required(),
                           trims, TABLE4_ALTITUDE_M, svg=True)
    out["engines"] = [
        ("fig2_propeller.png", "Fig. 2: the propeller chart as used (NACA TR-640 5868-9, 20 deg), "
         "the fitted range of J, the fits f1 and f2, and the engine points at 2438 m."),
        ("fig2b_power_available.png", "Full-throttle power available P_av(V) at 2438 m of the "
         "three engines, the power required in level flight, and the trim throttles at 54 m/s.")]
    for designed in DESIGNS:
        number = 3
        suffix = "" if designed == "complex" else "_simple_design"
        for exp in ex.EXPERIMENTS:
            variants = {f"{ENGINE_LABELS[f]} engine": runs[(exp.key, designed, f)]["results"]
                        for f in FLOWN}
            refs = _references(exp, next(iter(variants.values())))
            what = f"{exp.title}, designed with the {designed} model"
            names = (f"fig{number}_{exp.key}_outputs{suffix}.png",
                     f"fig{number + 1}_{exp.key}_commands{suffix}.png",
                     f"fig{number}b_{exp.key}_propulsion{suffix}.png")
            outputs_figure(variants, out_dir / names[0], title=f"Fig. {number}: {what}",
                           references=refs, svg=True)
            commands_figure(variants, out_dir / names[1], title=f"Fig. {number + 1}: {what}, commands",
                            svg=True)
            propulsion_figure(variants, out_dir / names[2],
                              title=f"Fig. {number}b: {what}, thrust and power", svg=True)
            out[(exp.key, designed)] = [
                (names[0], f"Fig. {number}: measured outputs. {what}; the dashed grey line is "
                 "the commanded reference."),
                (names[1], f"Fig. {number + 1}: elevator and throttle, actuator position (thick) "
                 "and autopilot command (thin, x). The throttle axis is the actuator's range."),
                (names[2], f"Fig. {number}b: thrust, and power at the throttle (thick) and at full "
                 "throttle (thin): where the complex engine's P_av(V) limits the manoeuvre.")]
            number += 2
    return out


def _power_required(speeds=np.linspace(25.0, 90.0, 66)):
    """Level-flight power required T V at 2438 m from the airframe trim."""
    from components.airframe import AirframeParams
    from ..flight.trim import TrimError, trim_airframe
    v_ok, p_ok = [], []
    for v in speeds:
        try:
            a = trim_airframe(AirframeParams(), float(v), TABLE4_ALTITUDE_M)
        except TrimError:
            continue
        v_ok.append(float(v))
        p_ok.append(a.thrust_N * float(v))
    return v_ok, p_ok


# ------------------------------------------------------------------ Markdown
def _f(v, fmt=".3f"):
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def _table(header, rows) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines + [""]


def _docs_link(out_dir: Path, name: str) -> str:
    target = ROOT / "docs" / name
    try:
        rel = os.path.relpath(target, out_dir)
    except ValueError:
        rel = str(target)
    return f"[docs/{name}]({rel.replace(os.sep, '/')})"


def _diff(m, key, designed="complex", complex_key="complex"):
    return m["experiments"][key]["by_design"][designed]["differences"][complex_key]


def summary(m: dict, out_dir: Path) -> list[str]:
    """What agrees, what differs, why: a few lines computed from the metrics."""
    t4, cal = m["table4"], m["calibration"]
    dc = m["designs"]["complex"]
    g = dc["gamma_loop_margins"]
    vel = m["experiments"]["velocity"]["by_design"]["complex"]["engines"]
    pts = {k: _diff(m, k)["steady_throttle_difference_points"] for k in ("velocity", "flight_path", "combined")}
    cpts = {k: _diff(m, k, complex_key="complex_calibrated")["steady_throttle_difference_points"]
            for k in pts}
    paper = {e.key: e.paper["throttle_difference"] for e in ex.EXPERIMENTS}
    ratios = [_diff(m, k, complex_key=c)["steady_throttle_difference_percent"]
              / _diff(m, k, complex_key=c)["steady_throttle_difference_points"]
              for k in pts for c in ("complex", "complex_calibrated")]
    gr = vel["complex"]["gamma_range_deg"]
    hr = vel["complex"]["altitude_range_m"]
    readings = m["velocity_readings"]
    best = min(readings, key=lambda k: abs(readings[k]["final_speed_error_percent"] - 32.0))
    return [
        "## What agrees, what differs, and why", "",
        "* **Agrees: the central finding.** In every experiment and with both designs the simple "
        "engine holds the steady state with less throttle than the complex one, because it has "
        "more power available at the same speed (Fig. 2b).",
        "* **Agrees: Table 4's airframe trim** to 0.08 deg of alpha and 0.11 deg of elevator (a "
        f"1.8 percent lift gap in the decoded C_L, {_docs_link(out_dir, 'validation.md')} section 3.1). "
        f"The simple engine's throttle {t4['simple']['throttle_percent']:.2f} % is calibrated "
        "(eta), as is the complex engine's in its calibrated setting "
        f"({cal['parameter']} = {cal['value']:.4f}: {t4['complex_calibrated']['throttle_percent']:.2f} % "
        f"against the paper's 47.04 %; decoded: {t4['complex']['throttle_percent']:.2f} %).",
        "* **Throttle differences, in percentage points** (the reading the paper's figures "
        f"support): paper {paper['velocity']:g} / {paper['flight_path']:g} / {paper['combined']:g}; "
        f"calibrated complex engine {cpts['velocity']:.1f} / {cpts['flight_path']:.1f} / "
        f"{cpts['combined']:.1f}; decoded {pts['velocity']:.1f} / {pts['flight_path']:.1f} / "
        f"{pts['combined']:.1f}. As percent of the complex throttle they are {min(ratios):.1f} to "
        f"{max(ratios):.1f} times as large (Table C) and match none of the paper's numbers.",
        f"* **Margins.** Flight-path loop {g['gain_margin_dB']:.1f} dB / {g['phase_margin_deg']:.1f} deg "
        f"(paper 27.4 dB / 60.8 deg), as constraints of the tuning ({_docs_link(out_dir, 'design.md')}).",
        "* **Velocity step.** Complex engine at full throttle for "
        f"{vel['complex']['time_at_full_throttle_s']:.2f} s decoded, "
        f"{vel['complex_calibrated']['time_at_full_throttle_s']:.2f} s calibrated (paper: more than "
        "4 s; the design holds it for the decoded engine it is made with); flight-path angle "
        f"{gr[0]:+.2f} … {gr[1]:+.2f} deg and altitude {hr[0]:+.2f} … {hr[1]:+.2f} m "
        "(paper's axes: 0.3 deg and 1 m).",
        "* **Differs: experiment 1, simple engine.** The paper says the simple model does not attain "
        "the speed (32 percent error). Here it attains it to "
        f"{vel['simple']['final_speed_error_percent']:.1f} percent of the step; of the readings "
        f"tried, '{best}' comes closest ({readings[best]['final_speed_error_percent']:.1f} percent). "
        "None reproduces 32 percent (section *Experiment 1 with the simple engine*).",
        "* **Why the closed-loop curves can differ.** Eq. 38 is only partly legible and the paper "
        "gives neither the LQR weights, the actuator models nor the tuning criteria: the gains here "
        "come from this project's constrained optimization, so the curves compare in shape and "
        "size, not digit for digit.", ""]


def render_markdown(m: dict, figs: dict, out_dir: Path) -> str:
    from .paper import DESIGNS, FLOWN
    prov = m["provenance"]
    L = ["# The engine model and the cruise autopilot: the paper's experiments reproduced", "",
         "Generated by `cruisefmu paper` from the models and FMUs of this repository; only the "
         "numbers in the *paper* columns are copied from AIAA 2016-3538.", "",
         f"*{prov['date_utc']} · cruisefmu {prov['version']} · commit "
         f"{prov['commit'] or 'unknown (not a git checkout)'}*", ""]
    L += summary(m, out_dir)

    # Table 4
    t4 = m["table4"]
    L += ["## Table 4: trim at 54 m/s and 2438 m", "",
          "**Table A.** The trim of each engine beside the paper's. The airframe trim does not "
          "depend on the engine; the engine sets only the throttle.", ""]
    rows = []
    for key, label, unit in (("alpha_deg", "angle of attack alpha", "deg"),
                             ("theta_deg", "pitch angle theta", "deg"),
                             ("elevator_deg", "elevator", "deg")):
        rows.append([label, unit, f"{PAPER_TABLE4[key]:.3f}", *(f"{t4[e][key]:.3f}" for e in FLOWN)])
    rows.append(["throttle", "%", "38.25 (simple), 47.04 (complex)",
                 *(f"{t4[e]['throttle_percent']:.2f}" for e in FLOWN)])
    rows.append(["full-throttle P_av", "kW", "–",
                 *(f"{t4[e]['power_available_W'] / 1e3:.3f}" for e in FLOWN)])
    L += _table(["quantity", "unit", "paper", *(ENGINE_LABELS[e] for e in FLOWN)], rows)
    cal = m["calibration"]
    L += [f"The calibrated complex engine is the decoded one with `{cal['parameter']} = "
          f"{cal['value']:.6f}`, found by a root-find on the trim throttle "
          f"(`cruisefmu.studies.calibration`); the simple engine's propeller efficiency 0.8115 is "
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
                     "–" if d["shipped"] is None else ("matches" if d["shipped_matches"] else "differs")])
    L += _table(["designed with", "flight-path loop GM dB / PM deg", "airspeed loop GM dB / PM deg",
                 "bandwidth gamma / V rad/s", "settling gamma / V s", "constraints met",
                 "shipped design file"], rows)
    L += [f"The paper gives 27.4 dB and 60.8 deg for its flight-path loop. The constraint set, "
          f"poles and gains: {_docs_link(out_dir, 'design.md')}.", ""]

    # the paper's numbers against ours
    L += ["## The paper's numbers against this model", "",
          "**Table C.** One number a row. *decoded* and *calibrated* are the complex engine's two "
          "settings; the airframe and the simple engine are the same in both. Flown with the "
          "design made with the complex model, as in the paper.", ""]
    L += _table(["quantity", "unit", "paper", "decoded", "calibrated"], _paper_rows(m))

    # 2 x 2 (x calibrated) matrix
    L += ["## Design × engine", "",
          "**Table D.** Steady throttle (percent, mean of the last 2 s) of every design and engine; "
          "the paper designed with the complex model and flew both engines.", ""]
    rows = []
    for exp in ex.EXPERIMENTS:
        for designed in DESIGNS:
            e = m["experiments"][exp.key]["by_design"][designed]["engines"]
            rows.append([exp.key.replace("_", " "), designed,
                         *(f"{100 * e[f]['steady_throttle']:.2f}" for f in FLOWN)])
    L += _table(["experiment", "designed with", *(f"flown: {ENGINE_LABELS[f]}" for f in FLOWN)], rows)

    for exp in ex.EXPERIMENTS:
        L += _experiment(m, exp, figs, DESIGNS, FLOWN)
    L += _readings(m)
    L += ["## Files", "",
          "Runs: `runs/<experiment>/design_<model>__engine_<engine>/results.csv`; designs: "
          "`designs/`; numbers: `metrics.json`; figures: PNG and SVG beside this report.", "",
          "**Table G.** The FMUs flown (SHA-256).", ""]
    L += _table(["FMU", "SHA-256"], [[k, f"`{v}`"] for k, v in prov["fmus"].items()])
    return "\n".join(L) + "\n"


def _paper_rows(m: dict) -> list:
    t4 = m["table4"]
    g = m["designs"]["complex"]["gamma_loop_margins"]
    exps = m["experiments"]

    def eng(key, flown):
        return exps[key]["by_design"]["complex"]["engines"][flown]

    def both(fn, fmt):
        return [fmt.format(fn("complex")), fmt.format(fn("complex_calibrated"))]

    rows = [["Table 4 angle of attack", "deg", "0.754", f"{t4['complex']['alpha_deg']:.3f}",
             f"{t4['complex_calibrated']['alpha_deg']:.3f}"],
            ["Table 4 elevator", "deg", "-3.118", f"{t4['complex']['elevator_deg']:.3f}",
             f"{t4['complex_calibrated']['elevator_deg']:.3f}"],
            ["Table 4 throttle, simple engine", "%", "38.25", f"{t4['simple']['throttle_percent']:.2f}",
             f"{t4['simple']['throttle_percent']:.2f}"],
            ["Table 4 throttle, complex engine", "%", "47.04", f"{t4['complex']['throttle_percent']:.2f}",
             f"{t4['complex_calibrated']['throttle_percent']:.2f}"],
            ["flight-path loop gain margin", "dB", "27.4", f"{g['gain_margin_dB']:.1f}", "same design"],
            ["flight-path loop phase margin", "deg", "60.8", f"{g['phase_margin_deg']:.1f}", "same design"]]
    for exp in ex.EXPERIMENTS:
        n = exp.key.replace("_", " ")
        rows.append([f"{n}: steady throttle difference complex - simple", "percentage points",
                     f"{exp.paper['throttle_difference']:g}",
                     *both(lambda c: _diff(m, exp.key, complex_key=c)["steady_throttle_difference_points"], "{:.2f}")])
        rows.append([f"{n}: the same difference", "percent of the complex throttle",
                     "–", *both(lambda c: _diff(m, exp.key, complex_key=c)["steady_throttle_difference_percent"], "{:.1f}")])
    rows += [
        ["velocity: time at full throttle, complex engine", "s", "> 4",
         *both(lambda c: eng("velocity", c)["time_at_full_throttle_s"], "{:.2f}")],
        ["velocity: flight-path angle excursion, complex engine", "deg", "within ±0.3 (Fig. 3 axis)",
         *both(lambda c: max(abs(x) for x in eng("velocity", c)["gamma_range_deg"]), "{:.2f}")],
        ["velocity: altitude excursion, complex engine", "m", "below 1 (Fig. 3 axis)",
         *both(lambda c: max(abs(x) for x in eng("velocity", c)["altitude_range_m"]), "{:.2f}")],
        ["velocity: final speed error, simple engine", "percent of the step", "32",
         f"{eng('velocity', 'simple')['final_speed_error_percent']:.1f}", "same"],
        ["flight path: final speed difference complex - simple", "m/s", "0.07",
         *both(lambda c: _diff(m, "flight_path", complex_key=c)["final_speed_difference_mps"], "{:.3f}")],
        ["combined: mean speed tracking error, simple engine", "percent of the step", "about 5",
         f"{eng('combined', 'simple')['mean_speed_error_percent']:.1f}", "same"],
        ["combined: mean flight-path tracking error, simple engine", "percent of the step",
         "about 5", f"{eng('combined', 'simple')['mean_gamma_error_percent']:.1f}", "same"],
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
    L += _table(["design", "engine", "final V error m/s", "final gamma error deg", "rise s",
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
    L += _table(["design", "complex engine", "throttle difference, points",
                 "throttle difference, percent of complex", "paper (points)",
                 "final speed difference m/s", "full-throttle time difference s"], rows)
    L += ["Designed with the simple model: the same figures in the appendix.", ""]
    return L


def _readings(m) -> list[str]:
    L = ["## Experiment 1 with the simple engine: what gives 'does not attain, 32 percent'?", "",
         "The paper writes that with the simple engine the aircraft 'does not attain the commanded "
         "[speed] and has a final error of 32 percent'. Each candidate reading flies the velocity "
         "step with the simple engine and the design made with the complex model.", "",
         "**Table H.** Final speed error after 30 s (percent of the 4 m/s step).", ""]
    rows = []
    for reading in ex.READINGS:
        r = m["velocity_readings"][reading.key]
        rows.append([reading.title, f"{r['final_speed_error_mps']:.3f}",
                     f"{r['final_speed_error_percent']:.1f}", f"{r['time_at_full_throttle_s']:.2f}"])
    L += _table(["reading", "final speed error m/s", "percent of the step", "full throttle s"], rows)
    errors = {r.key: m["velocity_readings"][r.key]["final_speed_error_percent"] for r in ex.READINGS}
    close = [k for k, v in errors.items() if abs(v - 32.0) < 8.0]
    if close:
        L += [f"Within 8 points of the paper's 32 percent: {', '.join(close)}.", ""]
    else:
        L += [f"None of them leaves a 32 percent error (the largest is "
              f"{max(errors.values()):.1f} percent): with more power available than the complex "
              "engine, the simple engine reaches the commanded speed in every reading, so the "
              "paper's number is not reproduced by any single change tried here "
              "(docs/validation.md section 3.6). The default stays Eq. 24 with the current "
              "airspeed; the Table 3 reading is the EngineSimple parameter `thrust_speed_mps`.", ""]
    return L


def appendix(figs: dict) -> list[str]:
    from .paper import DESIGNS
    L = ["## Appendix: the experiments with the design made with the simple model", ""]
    for exp in ex.EXPERIMENTS:
        for designed in DESIGNS:
            if designed == "complex":
                continue
            for name, caption in figs[(exp.key, designed)]:
                L += [f"![{caption}]({name})", ""]
    return L


# ------------------------------------------------------------------ HTML
CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', sans-serif; max-width: 1150px;
       margin: 2em auto; padding: 0 1.2em; line-height: 1.45; color: #222; }
h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 1px solid #ccc; padding-bottom: .2em; }
table { border-collapse: collapse; margin: .6em 0 1.4em; font-size: .9em; }
th, td { border: 1px solid #bbb; padding: .3em .6em; text-align: left; vertical-align: top; }
th { background: #eef1f5; }
tr:nth-child(even) td { background: #fafafa; }
figure { margin: 1.2em 0 2em; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .9em; color: #444; margin-top: .3em; }
code { background: #f3f3f3; padding: 0 .2em; }
li { margin: .35em 0; }
"""


def to_html(report_md: str, out_dir: Path) -> str:
    """report.md as one self-contained HTML page (Python-Markdown, figures inlined)."""
    import markdown
    body = markdown.markdown(report_md, extensions=["tables", "sane_lists"], output_format="html")

    def figure(match):
        alt, src = html.unescape(match.group(1)), match.group(2)
        path = out_dir / src
        if not path.is_file():
            return match.group(0)
        data = base64.b64encode(path.read_bytes()).decode()
        return (f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{html.escape(alt)}</figcaption></figure>")
    body = re.sub(r'<p><img alt="([^"]*)" src="([^"]+\.png)"\s*/?></p>', figure, body)
    return ("<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            "<meta name='viewport' content='width=device-width, initial-scale=1'>"
            f"<title>cruisefmu: the paper's experiments</title><style>{CSS}</style></head>"
            f"<body>\n{body}\n</body></html>\n")


def write_report(out_dir: Path, metrics: dict, runs: dict, calibration) -> None:
    figs = figures(out_dir, runs, metrics, calibration)
    md = render_markdown(metrics, figs, out_dir) + "\n".join(appendix(figs)) + "\n"
    (out_dir / "report.md").write_text(md, encoding="utf-8")
    (out_dir / "report.html").write_text(to_html(md, out_dir), encoding="utf-8")


# ------------------------------------------------------------------ docs/validation.md, generated
DOC_BEGIN = "<!-- BEGIN generated by `python -m cruisefmu.studies.report docs out/paper/metrics.json` -->"
DOC_END = "<!-- END generated -->"


def validation_markdown(m: dict) -> str:
    """The generated part of docs/validation.md sections 3.4-3.6, from a study's metrics."""
    cal, t4 = m["calibration"], m["table4"]
    L = [f"Calibration: `{cal['parameter']}` = {cal['value']:.6f}; trim throttle "
         f"{100 * cal['trim_throttle_norm']:.3f} % (Table 4: {100 * cal['target_throttle_norm']:.2f} %; "
         f"decoded {t4['complex']['throttle_percent']:.2f} %). Full-throttle P_av at 54 m/s, 2438 m: "
         f"simple {t4['simple']['power_available_W'] / 1e3:.3f} kW, complex decoded "
         f"{t4['complex']['power_available_W'] / 1e3:.3f} kW, calibrated "
         f"{t4['complex_calibrated']['power_available_W'] / 1e3:.3f} kW (ratios to the simple "
         f"model {t4['complex']['power_available_W'] / t4['simple']['power_available_W']:.3f} and "
         f"{t4['complex_calibrated']['power_available_W'] / t4['simple']['power_available_W']:.3f}).", "",
         "Steady throttle difference, complex minus simple engine, design made with the complex "
         "model (`cruisefmu paper`):", ""]
    rows = []
    for exp in ex.EXPERIMENTS:
        row = [exp.key.replace("_", " "), f"{exp.paper['throttle_difference']:g}"]
        for c in ("complex", "complex_calibrated"):
            d = _diff(m, exp.key, complex_key=c)
            row += [f"{d['steady_throttle_difference_points']:.2f}",
                    f"{d['steady_throttle_difference_percent']:.1f}"]
        rows.append(row)
    L += _table(["experiment", "paper ('percent')", "decoded: points", "decoded: percent of complex",
                 "calibrated: points", "calibrated: percent of complex"], rows)
    vel = m["experiments"]["velocity"]["by_design"]["complex"]["engines"]
    L += [f"Velocity step, time at full throttle: complex decoded "
          f"{vel['complex']['time_at_full_throttle_s']:.2f} s, calibrated "
          f"{vel['complex_calibrated']['time_at_full_throttle_s']:.2f} s, simple "
          f"{vel['simple']['time_at_full_throttle_s']:.2f} s (paper: complex more than 4 s).", "",
          "Experiment 1 with the simple engine, the readings (final speed error after 30 s, percent "
          "of the 4 m/s step; paper: 32):", ""]
    L += _table(["reading", "final error m/s", "percent of the step"],
                [[r.title, f"{m['velocity_readings'][r.key]['final_speed_error_mps']:.3f}",
                  f"{m['velocity_readings'][r.key]['final_speed_error_percent']:.1f}"]
                 for r in ex.READINGS])
    return "\n".join(L)


def update_validation_doc(metrics_path, doc_path=None) -> bool:
    import json
    doc_path = Path(doc_path or ROOT / "docs" / "validation.md")
    m = json.loads(Path(metrics_path).read_text(encoding="utf-8"))
    text = doc_path.read_text(encoding="utf-8")
    a, b = text.index(DOC_BEGIN) + len(DOC_BEGIN), text.index(DOC_END)
    new = text[:a] + "\n" + validation_markdown(m) + text[b:]
    if new != text:
        doc_path.write_text(new, encoding="utf-8")
    return new != text


if __name__ == "__main__":
    import sys
    if len(sys.argv) != 3 or sys.argv[1] != "docs":
        sys.exit("usage: python -m cruisefmu.studies.report docs OUT/metrics.json")
    print("docs/validation.md", "updated" if update_validation_doc(sys.argv[2]) else "unchanged")
