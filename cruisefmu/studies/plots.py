"""Figures of the engine models for the paper report: ``propeller_figure`` (paper Fig. 2,
the chart as used, with the fits) and ``power_available_figure`` (P_av(V) of each engine
with the power required and the trim points). Styles as the run figures
(``cruisefmu.flight.figures``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..flight.figures import STYLES, _save, _style


# ------------------------------------------------------------------ the engine models
def propeller_figure(path, params=None, altitude_m: float = 2438.0, svg: bool = False) -> Path:
    """Paper Fig. 2 as used: the chart's C_T, C_P and eta against J, the fitted range and
    the cubics f1 (J of C_P) and f2 (eta of J), and the engine points at ``altitude_m``."""
    from components.engines import (ComplexEngineParams, engine_points, fit_propeller,
                                    read_table)
    params = params or ComplexEngineParams()
    chart = read_table(params.propeller_chart)
    fits = fit_propeller(params)
    points = engine_points(params, fits, read_table(params.engine_table), altitude_m)
    j, ct, cp, eta = chart[:, 0], chart[:, 1], chart[:, 2], chart[:, 3]
    fig = Figure(figsize=(10, 4.4))
    ax_c, ax_e = fig.subplots(1, 2)
    ax_c.plot(j, ct, "o", color=STYLES[0][0], ms=3, mfc="none", label="C_T (chart)")
    ax_c.plot(j, cp, "s", color=STYLES[1][0], ms=3, mfc="none", label="C_P (chart)")
    cps = np.linspace(fits.cp_min, fits.cp_max, 100)
    ax_c.plot(np.polyval(fits.advance_ratio_of_cp, cps), cps, color=STYLES[1][0], lw=1.4,
              label="f1: J(C_P) fit (Eqs 5, 7)")
    ax_e.plot(j, eta, "o", color=STYLES[0][0], ms=3, mfc="none", label="eta (chart)")
    js = np.linspace(params.fit_advance_ratio_min, params.fit_advance_ratio_max, 100)
    ax_e.plot(js, np.polyval(fits.efficiency_of_j, js), color=STYLES[2][0], lw=1.4,
              label="f2: eta(J) fit (Eqs 6, 8)")
    used = points.weight > 0
    n = np.asarray(read_table(params.engine_table)[:, 0]) / 60.0
    j_points = points.speed_mps / (n * params.propeller_diameter_m)
    ax_e.plot(j_points[used], points.efficiency[used], "^", color=STYLES[3][0], ms=6,
              label=f"engine points at {altitude_m:g} m")
    for ax in (ax_c, ax_e):
        ax.axvspan(params.fit_advance_ratio_min, params.fit_advance_ratio_max, color="0.92",
                   zorder=0, label="fitted range of J")
        ax.set_xlabel("advance ratio J")
        ax.grid(True, lw=0.4, alpha=0.6)
        ax.legend(fontsize=8, loc="best")
    ax_c.set_ylabel("coefficient")
    ax_c.set_title("Thrust and power coefficients", fontsize=10)
    ax_e.set_ylabel("propeller efficiency eta")
    ax_e.set_title("Efficiency", fontsize=10)
    fig.suptitle("Fig. 2: propeller 5868-9, Clark Y, 20 deg (NACA TR-640), as used", fontsize=11)
    fig.tight_layout()
    return _save(fig, path, svg)


def power_available_figure(path, engines: dict, power_required, trims: dict,
                           altitude_m: float = 2438.0, svg: bool = False) -> Path:
    """Full-throttle P_av(V) of each engine at ``altitude_m`` with the power required.

    engines: {label: model with power_available_W(V, H)}; power_required:
    (speeds m/s, power W) of level flight; trims: {label: (V, P_required W,
    throttle)} marked on the curves."""
    speeds = np.linspace(20.0, 90.0, 141)
    fig = Figure(figsize=(8, 5))
    ax = fig.subplots()
    labels = list(engines)
    for k, label in enumerate(labels):
        p = [engines[label].power_available_W(v, altitude_m) / 1e3 for v in speeds]
        ax.plot(speeds, p, label=f"P_av, {label}", **_style(k, len(labels)))
    v_req, p_req = power_required
    ax.plot(v_req, np.asarray(p_req) / 1e3, gid="reference", color="0.45", lw=1.2,
            ls=(0, (6, 3)), label="power required, level flight")
    for k, label in enumerate(labels):
        if label in trims:
            v, p_w, throttle = trims[label]
            full = engines[label].power_available_W(v, altitude_m)
            color = STYLES[k % len(STYLES)][0]
            ax.plot([v], [full / 1e3], "o", color=color, ms=6)
            ax.annotate(f"trim throttle {100 * throttle:.2f} %", (v, full / 1e3),
                        textcoords="offset points", xytext=(8, (6, -14, 8)[k % 3]), fontsize=8,
                        color=color)
    if trims:
        v, p_w, _ = next(iter(trims.values()))
        ax.plot([v], [p_w / 1e3], "D", color="0.3", ms=6, label="trim point, 54 m/s")
    ax.set_xlabel("true airspeed V (m/s)")
    ax.set_ylabel("power (kW)")
    ax.set_title(f"Full-throttle power available and power required at {altitude_m:g} m",
                 fontsize=10)
    ax.grid(True, lw=0.4, alpha=0.6)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return _save(fig, path, svg)
