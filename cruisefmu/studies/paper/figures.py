"""The paper report's figures, PNG and SVG: the engine models (``propeller_figure``,
paper Fig. 2, the chart as used with the fits; ``power_available_figure``, P_av(V) of each
engine with the power required and the trim points) and each experiment's runs (Figs 3-8,
the run figures of ``cruisefmu.flight.figures``). ``figures`` draws them all.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cruisefmu_components.airframe import AirframeParams
from cruisefmu_components.engines import ComplexEngineParams, make_engine

from ...flight.engine_fits import engine_points, fit_propeller, table
from ...flight.figures import (
    STYLES,
    commands_figure,
    line_style,
    outputs_figure,
    propulsion_figure,
    save_figure,
)
from ...flight.trim import TrimError, trim_airframe
from .. import experiments as ex
from ..paper_data import CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M, DESIGNS, ENGINE_LABELS, FLOWN


# ------------------------------------------------------------------ figures
def _references(exp: ex.Experiment, data: dict) -> dict:
    """The commanded references of an experiment as step lines (t, value)."""
    t = data["time_s"]
    v0 = data[ex.V][0]
    g0 = data[ex.GAMMA][0]
    after = t >= ex.STEP_TIME_S - 1e-9
    return {
        "airspeed_mps": (t, np.where(after, v0 + exp.speed_step_mps, v0)),
        "flight_path_rad": (t, np.where(after, g0 + math.radians(exp.gamma_step_deg), g0)),
    }


def figures(out_dir: Path, runs: dict, metrics: dict, calibration) -> dict:
    """All figures (PNG + SVG); returns {key: [(file name, caption), ...]}: "engines", and
    (experiment, design) for each experiment flown with each design."""
    out: dict[str | tuple[str, str], list[tuple[str, str]]] = {}
    v, h = CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M
    propeller_figure(out_dir / "fig2_propeller.png", svg=True)
    engines = {
        ENGINE_LABELS["simple"]: make_engine("simple"),
        ENGINE_LABELS["complex"]: make_engine("complex"),
        ENGINE_LABELS["complex_calibrated"]: make_engine(
            "complex", **{calibration.parameter: calibration.value}
        ),
    }
    t4 = metrics["table4"]
    trims = {
        ENGINE_LABELS[k]: (v, e["power_required_W"], e["throttle_percent"] / 100)
        for k, e in t4.items()
    }
    power_available_figure(
        out_dir / "fig2b_power_available.png", engines, _power_required(), trims, h, svg=True
    )
    out["engines"] = [
        (
            "fig2_propeller.png",
            "Fig. 2: the propeller chart as used (NACA TR-640 5868-9, 20 deg), "
            f"the fitted range of J, the fits f1 and f2, and the engine points at {h:g} m.",
        ),
        (
            "fig2b_power_available.png",
            f"Full-throttle power available P_av(V) at {h:g} m of the "
            "three engines, the power required in level flight, and the trim throttles at "
            f"{v:g} m/s.",
        ),
    ]
    for designed in DESIGNS:
        number = 3
        suffix = "" if designed == "complex" else "_simple_design"
        for exp in ex.EXPERIMENTS:
            variants = {
                f"{ENGINE_LABELS[f]} engine": runs[(exp.key, designed, f)]["results"] for f in FLOWN
            }
            refs = _references(exp, next(iter(variants.values())))
            what = f"{exp.title}, designed with the {designed} model"
            names = (
                f"fig{number}_{exp.key}_outputs{suffix}.png",
                f"fig{number + 1}_{exp.key}_commands{suffix}.png",
                f"fig{number}b_{exp.key}_propulsion{suffix}.png",
            )
            outputs_figure(
                variants,
                out_dir / names[0],
                title=f"Fig. {number}: {what}",
                references=refs,
                svg=True,
            )
            commands_figure(
                variants, out_dir / names[1], title=f"Fig. {number + 1}: {what}, commands", svg=True
            )
            propulsion_figure(
                variants,
                out_dir / names[2],
                title=f"Fig. {number}b: {what}, thrust and power",
                svg=True,
            )
            out[(exp.key, designed)] = [
                (
                    names[0],
                    f"Fig. {number}: measured outputs. {what}; the dashed grey line is "
                    "the commanded reference.",
                ),
                (
                    names[1],
                    f"Fig. {number + 1}: elevator and throttle, actuator position (thick) "
                    "and autopilot command (thin, x). The throttle axis is the actuator's range.",
                ),
                (
                    names[2],
                    f"Fig. {number}b: thrust, and power at the throttle (thick) and at full "
                    "throttle (thin): where the complex engine's P_av(V) limits the manoeuvre.",
                ),
            ]
            number += 2
    return out


def _power_required(speeds=None):
    """Level-flight power required T V at the cruise altitude from the airframe trim
    (``speeds``, m/s: default 25 to 90 by 1)."""
    if speeds is None:
        speeds = np.linspace(25.0, 90.0, 66)
    v_ok, p_ok = [], []
    for v in speeds:
        try:
            a = trim_airframe(AirframeParams(), float(v), CRUISE_ALTITUDE_M)
        except TrimError:
            continue
        v_ok.append(float(v))
        p_ok.append(a.thrust_N * float(v))
    return v_ok, p_ok


# ------------------------------------------------------------------ the engine models
def propeller_figure(
    path, params=None, altitude_m: float = CRUISE_ALTITUDE_M, svg: bool = False
) -> Path:
    """Paper Fig. 2 as used: the chart's C_T, C_P and eta against J, the fitted range and
    the cubics f1 (J of C_P) and f2 (eta of J), and the engine points at ``altitude_m``."""
    params = params or ComplexEngineParams()
    chart = table(params.propeller_chart)
    fits = fit_propeller(params)
    points = engine_points(params, fits, table(params.engine_table), altitude_m)
    j, ct, cp, eta = chart[:, 0], chart[:, 1], chart[:, 2], chart[:, 3]
    fig = Figure(figsize=(10, 4.4))
    ax_c, ax_e = fig.subplots(1, 2)
    ax_c.plot(j, ct, "o", color=STYLES[0][0], ms=3, mfc="none", label="C_T (chart)")
    ax_c.plot(j, cp, "s", color=STYLES[1][0], ms=3, mfc="none", label="C_P (chart)")
    cps = np.linspace(fits.cp_min, fits.cp_max, 100)
    ax_c.plot(
        np.polyval(fits.advance_ratio_of_cp, cps),
        cps,
        color=STYLES[1][0],
        lw=1.4,
        label="f1: J(C_P) fit (Eqs 5, 7)",
    )
    ax_e.plot(j, eta, "o", color=STYLES[0][0], ms=3, mfc="none", label="eta (chart)")
    js = np.linspace(params.fit_advance_ratio_min, params.fit_advance_ratio_max, 100)
    ax_e.plot(
        js,
        np.polyval(fits.efficiency_of_j, js),
        color=STYLES[2][0],
        lw=1.4,
        label="f2: eta(J) fit (Eqs 6, 8)",
    )
    used = points.weight > 0
    n = table(params.engine_table)[:, 0] / 60.0
    j_points = points.speed_mps / (n * params.propeller_diameter_m)
    ax_e.plot(
        j_points[used],
        points.efficiency[used],
        "^",
        color=STYLES[3][0],
        ms=6,
        label=f"engine points at {altitude_m:g} m",
    )
    for ax in (ax_c, ax_e):
        ax.axvspan(
            params.fit_advance_ratio_min,
            params.fit_advance_ratio_max,
            color="0.92",
            zorder=0,
            label="fitted range of J",
        )
        ax.set_xlabel("advance ratio J")
        ax.grid(True, lw=0.4, alpha=0.6)
        ax.legend(fontsize=8, loc="best")
    ax_c.set_ylabel("coefficient")
    ax_c.set_title("Thrust and power coefficients", fontsize=10)
    ax_e.set_ylabel("propeller efficiency eta")
    ax_e.set_title("Efficiency", fontsize=10)
    fig.suptitle("Fig. 2: propeller 5868-9, Clark Y, 20 deg (NACA TR-640), as used", fontsize=11)
    fig.tight_layout()
    return save_figure(fig, path, svg)


def power_available_figure(
    path,
    engines: dict,
    power_required,
    trims: dict,
    altitude_m: float = CRUISE_ALTITUDE_M,
    svg: bool = False,
) -> Path:
    """Full-throttle P_av(V) of each engine at ``altitude_m`` with the power required.

    engines: {label: model with power_available_W(V, H)}; power_required:
    (speeds m/s, power W) of level flight; trims: {label: (V m/s, P_required W,
    throttle 0..1)} marked on the curves."""
    speeds = np.linspace(20.0, 90.0, 141)
    fig = Figure(figsize=(8, 5))
    ax = fig.subplots()
    labels = list(engines)
    for k, label in enumerate(labels):
        p = [engines[label].power_available_W(v, altitude_m) / 1e3 for v in speeds]
        ax.plot(speeds, p, label=f"P_av, {label}", **line_style(k, len(labels)))
    v_req, p_req = power_required
    ax.plot(
        v_req,
        np.asarray(p_req) / 1e3,
        gid="reference",
        color="0.45",
        lw=1.2,
        ls=(0, (6, 3)),
        label="power required, level flight",
    )
    for k, label in enumerate(labels):
        if label in trims:
            v, p_w, throttle_norm = trims[label]
            full = engines[label].power_available_W(v, altitude_m)
            color = STYLES[k % len(STYLES)][0]
            ax.plot([v], [full / 1e3], "o", color=color, ms=6)
            ax.annotate(
                f"trim throttle {100 * throttle_norm:.2f} %",
                (v, full / 1e3),
                textcoords="offset points",
                xytext=(8, (6, -14, 8)[k % 3]),
                fontsize=8,
                color=color,
            )
    if trims:
        v, p_w, _ = next(iter(trims.values()))
        ax.plot([v], [p_w / 1e3], "D", color="0.3", ms=6, label=f"trim point, {v:g} m/s")
    ax.set_xlabel("true airspeed V (m/s)")
    ax.set_ylabel("power (kW)")
    ax.set_title(
        f"Full-throttle power available and power required at {altitude_m:g} m", fontsize=10
    )
    ax.grid(True, lw=0.4, alpha=0.6)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return save_figure(fig, path, svg)
