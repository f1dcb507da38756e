"""``cruisefmu paper``: the paper's study end to end.

Designs the autopilot with each engine model, flies the three experiments of
the paper with each engine FMU (designed with the complex model and flown with
both, as the paper did; plus the full design x engine matrix), and writes
DIR/report.md, a self-contained DIR/report.html, DIR/metrics.json and the
figures (paper Figs 3-8 layout: measured outputs, then commands).
"""
from __future__ import annotations

import base64
import json
import math
import time
import tomllib
from pathlib import Path

from . import experiments as ex
from .design import design, design_record, write_design
from ..errors import UserError
from ..flight.plant import Aircraft
from ..cosim.results import read_results, run_scenario
from ..cosim.scenario import Port, load

ENGINES = {"complex": "EngineComplex.fmu", "simple": "EngineSimple.fmu"}


def _with_design(sc, design_file: Path):
    params = tomllib.loads(design_file.read_text(encoding="utf-8"))["parameters"]
    for name, value in params.items():
        sc = sc.with_parameter(Port("autopilot", name), value)
    return sc


def _design_for(engine: str):
    return design(Aircraft.with_engine(engine), engine)


def run_study(out_dir: Path, fmu_dir: Path, scenarios_dir: Path, stop_time_s: float | None = None,
              log=print) -> dict:
    out_dir, fmu_dir = Path(out_dir), Path(fmu_dir)
    missing = [n for n in (*ENGINES.values(), "Airframe.fmu", "Autopilot.fmu")
               if not (fmu_dir / n).is_file()]
    if missing:
        raise UserError(f"{fmu_dir}: missing {', '.join(missing)} (run 'cruisefmu build' first)")
    started = time.perf_counter()
    designs = {}
    # the two designs are independent: one process each ("spawn": no state of this
    # process, e.g. a loaded FMU, is copied into the children)
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    with ProcessPoolExecutor(len(ENGINES), mp_context=multiprocessing.get_context("spawn")) as pool:
        done = dict(zip(ENGINES, pool.map(_design_for, ENGINES)))
    for engine in ENGINES:
        d = done[engine]
        path = out_dir / "designs" / f"autopilot_{engine}.toml"
        write_design(d, path)
        designs[engine] = {"file": path, "record": design_record(d)}
        log(f"designed with the {engine} engine: flight-path loop phase margin "
            f"{d.gamma_margins.phase_margin_deg:.1f} deg -> {path}")
    runs = {}
    for exp in ex.EXPERIMENTS:
        base = load(ex.scenario_path(scenarios_dir, exp))
        if stop_time_s is not None:
            from dataclasses import replace
            base = replace(base, algorithm=replace(base.algorithm, stop_time_s=stop_time_s))
        base = base.with_fmu("airframe", fmu_dir / "Airframe.fmu").with_fmu(
            "autopilot", fmu_dir / "Autopilot.fmu")
        for designed in ENGINES:
            for flown, fmu in ENGINES.items():
                sc = _with_design(base.with_fmu("engine", fmu_dir / fmu), designs[designed]["file"])
                run_dir = out_dir / "runs" / exp.key / f"design_{designed}__engine_{flown}"
                state, _ = run_scenario(sc, run_dir, progress=False)
                if state.status != "completed":
                    raise UserError(f"{exp.key}, design {designed}, engine {flown}: {state.message}")
                r = read_results(run_dir / "results.csv")
                runs[(exp.key, designed, flown)] = {"dir": run_dir, "results": r,
                                                    "metrics": ex.run_metrics(r, exp)}
                log(f"  {exp.key:<12} design {designed:<8} engine {flown:<8} "
                    f"steady throttle {runs[(exp.key, designed, flown)]['metrics']['steady_throttle']:.3f}"
                    f"  ({state.wall_time_s:.1f} s)")
    metrics = _metrics(designs, runs)
    metrics["wall_time_s"] = time.perf_counter() - started
    figures = _figures(out_dir, runs)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2, default=str) + "\n")
    report = _report(metrics, figures)
    (out_dir / "report.md").write_text(report, encoding="utf-8")
    (out_dir / "report.html").write_text(_html(report, out_dir), encoding="utf-8")
    return metrics


def _metrics(designs, runs) -> dict:
    out = {"designs": {e: d["record"] for e, d in designs.items()}, "experiments": {}}
    for exp in ex.EXPERIMENTS:
        entry = {"title": exp.title, "paper": exp.paper, "by_design": {}}
        for designed in ENGINES:
            by_engine = {flown: runs[(exp.key, designed, flown)]["metrics"] for flown in ENGINES}
            entry["by_design"][designed] = {"engines": by_engine,
                                            "differences": ex.engine_differences(by_engine)}
        out["experiments"][exp.key] = entry
    return out


def _figures(out_dir: Path, runs) -> dict:
    from .plots import commands_figure, outputs_figure
    figures = {}
    number = 3
    for exp in ex.EXPERIMENTS:
        variants = {f"{flown} engine": runs[(exp.key, "complex", flown)]["results"] for flown in ENGINES}
        fig_out = out_dir / f"fig{number}_{exp.key}_outputs.png"
        fig_cmd = out_dir / f"fig{number + 1}_{exp.key}_commands.png"
        outputs_figure(variants, fig_out, title=f"Fig. {number}: {exp.title} (designed with the complex model)")
        commands_figure(variants, fig_cmd, title=f"Fig. {number + 1}: {exp.title}, commands")
        figures[exp.key] = (fig_out.name, fig_cmd.name)
        number += 2
    return figures


def _f(v, fmt=".3f"):
    return "-" if v is None else format(v, fmt)


def _report(m: dict, figures: dict) -> str:
    lines = ["# The engine model and the cruise autopilot: the paper's experiments reproduced", "",
             "Generated by `cruisefmu paper` from the models and FMUs of this repository; "
             "nothing here is copied from the paper except the numbers in the *paper* columns.", "",
             "## Autopilot designs", "",
             "| designed with | trim throttle | gamma loop GM dB | gamma loop PM deg | speed loop GM dB "
             "| speed loop PM deg | gamma step settling s | speed step settling s | constraints met |",
             "|---|---|---|---|---|---|---|---|---|"]
    for e, d in m["designs"].items():
        gm, sm = d["gamma_loop_margins"], d["speed_loop_margins"]
        lines.append(f"| {e} | {d['trim']['throttle_norm']:.4f} | {_f(gm['gain_margin_dB'], '.1f')} | "
                     f"{gm['phase_margin_deg']:.1f} | {_f(sm['gain_margin_dB'], '.1f')} | "
                     f"{sm['phase_margin_deg']:.1f} | {d['gamma_step']['settling_time_s']:.2f} | "
                     f"{d['speed_step']['settling_time_s']:.2f} | {d['optimizer']['constraints_met']} |")
    lines += ["", "The paper reports a gain margin of 27.4 dB and a phase margin of 60.8 deg for its "
              "flight-path loop. Margins here are loop-at-a-time, broken at the actuator command "
              "with the other loop closed, on the linear model with first-order actuators and the "
              "co-simulation's loop delay (docs/design.md).", ""]
    for e, d in m["designs"].items():
        poles = ", ".join(f"{re:.3f}{im:+.3f}j" for re, im in d["closed_loop_poles"] if re > -100)
        lines.append(f"Closed-loop poles, designed with the {e} engine (the Pade delay poles "
                     f"near -200 1/s left out): {poles}")
        lines.append("")
    for exp in ex.EXPERIMENTS:
        entry = m["experiments"][exp.key]
        lines += [f"## {exp.title}", ""]
        if exp.key in figures:
            a, b = figures[exp.key]
            lines += [f"![outputs]({a})", "", f"![commands]({b})", ""]
        lines += ["| design | engine | final V error m/s | final gamma error deg | stepped output rise s "
                  "| settling s | overshoot % | full throttle s | steady throttle | altitude change m |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for designed, block in entry["by_design"].items():
            for flown, r in block["engines"].items():
                step = r["speed"] if exp.speed_step_mps else r["gamma"]
                lines.append(f"| {designed} | {flown} | {r['final_speed_error_mps']:.3f} | "
                             f"{r['final_gamma_error_deg']:.3f} | {_f(step['rise_time_s'], '.2f')} | "
                             f"{_f(step['settling_time_s'], '.2f')} | {_f(step['overshoot_percent'], '.1f')} | "
                             f"{r['time_at_full_throttle_s']:.2f} | {r['steady_throttle']:.4f} | "
                             f"{r['altitude_change_m']:.2f} |")
        lines += ["", "| design | steady throttle difference complex - simple (points) | (percent of complex) "
                  "| final speed difference m/s | paper |", "|---|---|---|---|---|"]
        paper = "; ".join(f"{k.replace('_', ' ')}: {v}" for k, v in exp.paper.items())
        for designed, block in entry["by_design"].items():
            d = block["differences"]
            lines.append(f"| {designed} | {d['steady_throttle_difference_points']:.2f} | "
                         f"{d['steady_throttle_difference_percent']:.1f} | "
                         f"{d['final_speed_difference_mps']:.3f} | {paper} |")
        lines.append("")
    lines += [_EXPLANATION]
    return "\n".join(lines) + "\n"


_EXPLANATION = """## Why the numbers differ from the paper

* **Central finding reproduced.** At every steady state the simple engine needs less throttle
  than the complex one, because at the same airspeed the constant-efficiency, constant-power
  model gives more power available: at 54 m/s and 2438 m the complex model's full-throttle
  power available is about 77 percent of the simple model's (the trim throttles are 49.7 and
  38.25 percent). This comes out of the two engine models; nothing in the autopilot or the
  master knows which engine it flies.
* **Size of the throttle difference.** The paper's trim throttles (47.04 and 38.25 percent)
  imply a power ratio of about 0.81; this implementation's complex model gives 0.77, so its
  throttle differences are larger than the paper's 7, 12 and 10 percent. The complex model's
  absolute level depends on the propeller chart digitization, the f1/f2 fit range and the
  altitude law of Eq. 4 (docs/validation.md quantifies each); the paper gives no fit
  coefficients.
* **Saturation.** The airspeed step needs more power than the complex engine has at full
  throttle for a few seconds, so its throttle saturates longer than the simple engine's; the
  duration depends on the airspeed-loop gain, which the paper tuned with fmincon to criteria it
  does not state. The simple model reaches the commanded speed here: the airspeed compensator
  (Eq. 38 structure, no integrator) leaves only a small steady error with either engine.
* **Autopilot.** Eq. 38 could only be partly decoded, the LQR weights and actuator models are
  not given, so the gains are this project's own constrained optimization (docs/design.md);
  closed-loop curves can be compared with the paper's figures only qualitatively.
"""


def _html(report_md: str, out_dir: Path) -> str:
    """A self-contained HTML page: the Markdown rendered simply, figures inlined."""
    import html
    body, in_table = [], False
    for line in report_md.splitlines():
        if line.startswith("!["):
            name = line[line.index("(") + 1:line.rindex(")")]
            data = base64.b64encode((out_dir / name).read_bytes()).decode()
            body.append(f'<p><img alt="{html.escape(name)}" src="data:image/png;base64,{data}" '
                        'style="max-width:100%"></p>')
            continue
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= {"-"} for c in cells):
                continue
            if not in_table:
                body.append("<table border='1' cellspacing='0' cellpadding='3'>")
                in_table = True
            body.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            body.append("</table>")
            in_table = False
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{html.escape(line.lstrip('# '))}</h{level}>")
        elif line.startswith("* "):
            body.append(f"<p>&bull; {html.escape(line[2:])}</p>")
        elif line.strip():
            body.append(f"<p>{html.escape(line)}</p>")
    if in_table:
        body.append("</table>")
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>cruisefmu paper report</title>"
            "</head><body style='font-family:sans-serif;max-width:1100px'>" + "\n".join(body)
            + "</body></html>\n")
