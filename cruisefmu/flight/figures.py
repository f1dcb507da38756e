"""Figures of a flight run in the layout of the paper's Figs 3-8.

* ``outputs_figure``: the six measured outputs, V (m/s), gamma (deg), h (m),
  q (deg/s), alpha (deg), theta (deg), in a 3 x 2 grid, with the commanded
  references where given;
* ``commands_figure``: elevator (deg) and throttle; the actuator position thick,
  the autopilot's command thin with markers. The throttle axis is the actuator's
  range 0..1: a command beyond it is clipped on the plot and its peak marked;
* ``propulsion_figure``: thrust (N) and power (kW): at the current throttle, and
  the full-throttle power available P_av(V, H);
* ``compare_figure``: outputs and commands on one page (``cruisefmu compare``).

Each figure takes ``variants``: {legend label: results}, where results map a column
name (``time_s``, ``instance.variable``) to an array (a ``cruisefmu.cosim.results.Result``),
one curve per variant. Signals are found by variable name whatever the
instance is called. Variants differ in line style and marker as well as
colour (Okabe-Ito, distinct in grayscale), the first drawn widest so later
ones stay visible on top of it. Reference lines carry the gid 'reference'
(an id in the SVG). ``svg=True`` writes an SVG beside the PNG. Matplotlib's
Agg canvas is used directly (no pyplot, no display needed).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DEG = math.degrees(1.0)
THROTTLE_AXIS = (-0.04, 1.08)  # the actuator's 0..1 with room for the marks

# (panel title, y label, candidate variable names, factor)
OUTPUT_PANELS = (
    ("Airspeed", "V (m/s)", ("airspeed_mps",), 1.0),
    ("Flight-path angle", "gamma (deg)", ("flight_path_rad",), DEG),
    ("Altitude", "h (m)", ("altitude_m",), 1.0),
    ("Pitch rate", "q (deg/s)", ("q_radps",), DEG),
    ("Angle of attack", "alpha (deg)", ("alpha_rad",), DEG),
    ("Pitch angle", "theta (deg)", ("theta_rad",), DEG),
)
# (panel title, y label, command candidates, actuator position candidates, factor)
COMMAND_PANELS = (
    ("Elevator", "elevator (deg)", ("elevator_cmd_rad",), ("elevator_rad",), DEG),
    ("Throttle", "throttle (fraction)", ("throttle_cmd_norm",), ("throttle_position_norm",), 1.0),
)
STYLES = (  # colour, line style, marker: Okabe-Ito colours of distinct lightness
    ("#000000", "-", None),
    ("#D55E00", "--", "o"),
    ("#0072B2", "-.", "s"),
    ("#009E73", ":", "^"),
    ("#CC79A7", (0, (5, 1, 1, 1)), "v"),
    ("#E69F00", (0, (1, 1)), "D"),
)
# a fixed title height: matplotlib otherwise measures the top tick labels of every panel at
# every draw to place its title above them (no panel has top tick labels)
TITLE = {"fontsize": 10, "y": 1.0, "pad": 4.0}
REFERENCE_STYLE = {
    "color": "0.45",
    "lw": 1.0,
    "ls": (0, (6, 3)),
    "gid": "reference",
    "label": "reference",
    "zorder": 1,
}


def find_column(data: dict, candidates) -> str | None:
    """The first column whose variable name (after 'instance.') is a candidate."""
    for name in candidates:
        for column in data:
            if column.split(".", 1)[-1] == name:
                return column
    return None


def reference_lines(data) -> dict:
    """The recorded reference inputs of a run as ``references`` for the figures:
    {output variable: (time_s, values)}, ``x_ref_unit`` drawn on the panel of ``x_unit``
    (``autopilot.airspeed_ref_mps`` on the airspeed panel)."""
    refs: dict[str, tuple] = {}
    for column in data:
        variable = column.split(".", 1)[-1]
        if "_ref_" in variable:
            refs.setdefault(variable.replace("_ref_", "_", 1), (data["time_s"], data[column]))
    return refs


def line_style(k: int, n: int, thin: bool = False) -> dict:
    """Matplotlib line keywords for curve k of n: colour, dash and marker from STYLES, the
    first curve widest so that curves drawn over it stay visible."""
    color, ls, marker = STYLES[k % len(STYLES)]
    width = 0.8 if thin else 1.2 + 1.2 * (n - 1 - k) / max(n - 1, 1)  # first widest
    return {
        "color": color,
        "ls": ls,
        "lw": width,
        "marker": marker,
        "markevery": 0.1 + 0.013 * k,
        "markersize": 4,
        "markerfacecolor": "none",
    }


def _missing(ax, what: str) -> None:
    ax.text(
        0.5,
        0.5,
        f"{what} not recorded",
        transform=ax.transAxes,
        ha="center",
        va="center",
        color="0.5",
    )


def _draw_references(ax, names, factor: float, references: dict | None) -> None:
    for name in names:
        if references and name in references:
            t, y = references[name]
            ax.plot(t, np.asarray(y) * factor, drawstyle="steps-post", **REFERENCE_STYLE)


def _draw_outputs(axes, variants: dict, references: dict | None = None) -> None:
    n = len(variants)
    for ax, (title, ylabel, names, factor) in zip(axes, OUTPUT_PANELS, strict=True):
        drawn = False
        for k, (label, data) in enumerate(variants.items()):
            col = find_column(data, names)
            if col is None:
                continue
            ax.plot(data["time_s"], np.asarray(data[col]) * factor, label=label, **line_style(k, n))
            drawn = True
        _draw_references(ax, names, factor, references)
        if not drawn:
            _missing(ax, title)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.set_title(title, **TITLE)
        ax.set_ylabel(ylabel)


def _draw_commands(axes, variants: dict, references: dict | None = None) -> None:
    n = len(variants)
    for ax, (title, ylabel, commands, positions, factor) in zip(axes, COMMAND_PANELS, strict=True):
        throttle = title == "Throttle"
        drawn = both = False
        peaks = []
        for k, (label, data) in enumerate(variants.items()):
            cmd, pos = find_column(data, commands), find_column(data, positions)
            t = data["time_s"]
            if pos is not None:
                ax.plot(t, np.asarray(data[pos]) * factor, label=label, **line_style(k, n))
                drawn = True
            if cmd is not None:
                y = np.asarray(data[cmd]) * factor
                if throttle:
                    peaks.append(
                        (
                            k,
                            float(y.max()),
                            float(t[int(np.argmax(y))]),
                            float(y.min()),
                            float(t[int(np.argmin(y))]),
                        )
                    )
                    y = np.clip(y, 0.0, 1.0)
                style = line_style(k, n, thin=True)
                style.update(ls="-", marker="x", markevery=0.07 + 0.011 * k, alpha=0.9)
                ax.plot(t, y, label=None if pos is not None else label, **style)
                both = both or pos is not None
                drawn = True
        if throttle:
            ax.set_ylim(*THROTTLE_AXIS)
            for lim in (0.0, 1.0):
                ax.axhline(lim, color="0.6", lw=0.6, zorder=0)
            _mark_excursions(ax, peaks, n)
        if not drawn:
            _missing(ax, title)
        ax.set_title(title + (" (actuator: thick; command: thin, x)" if both else ""), **TITLE)
        ax.set_ylabel(ylabel)


def _mark_excursions(ax, peaks, n: int) -> None:
    """Triangles on the axis edge where a command leaves 0..1, labelled with its extreme."""
    lines = []
    for k, high, t_high, low, t_low in peaks:
        color = STYLES[k % len(STYLES)][0]
        if high > 1.0 + 1e-9:
            ax.plot([t_high], [1.045], marker="^", color=color, ms=6, clip_on=False)
            lines.append((color, f"command peak {high:.2f} at {t_high:.1f} s"))
        if low < -1e-9:
            ax.plot([t_low], [-0.02], marker="v", color=color, ms=6, clip_on=False)
            lines.append((color, f"command minimum {low:.2f} at {t_low:.1f} s"))
    for i, (color, text) in enumerate(lines):
        ax.text(
            0.99, 0.60 - 0.08 * i, text, transform=ax.transAxes, ha="right", fontsize=7, color=color
        )


def _power_columns(data: dict):
    thrust = find_column(data, ("thrust_N",))
    power = find_column(data, ("power_available_W",))
    throttle = find_column(data, ("throttle_position_norm",))
    return thrust, power, throttle


def _draw_propulsion(axes, variants: dict) -> None:
    n = len(variants)
    ax_t, ax_p = axes
    for k, (label, data) in enumerate(variants.items()):
        thrust, power, throttle = _power_columns(data)
        t = data["time_s"]
        if thrust is not None:
            ax_t.plot(t, data[thrust], label=label, **line_style(k, n))
        if power is not None:
            ax_p.plot(t, np.asarray(data[power]) / 1e3, label=label, **line_style(k, n))
            if throttle is not None:
                position = np.asarray(data[throttle])
                with np.errstate(divide="ignore", invalid="ignore"):
                    full = np.where(position > 1e-3, np.asarray(data[power]) / position, np.nan)
                style = line_style(k, n, thin=True)
                style.update(marker=None, alpha=0.8)
                ax_p.plot(t, full / 1e3, **style)
    ax_t.set_title("Thrust", **TITLE)
    ax_t.set_ylabel("T (N)")
    ax_p.set_title("Power: at the throttle (thick), full-throttle P_av(V, H) (thin)", **TITLE)
    ax_p.set_ylabel("power (kW)")


def save_figure(fig: Figure, path, svg: bool) -> Path:
    """Write fig as PNG at path (folders made), and beside it as a reproducible SVG if svg."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    # zlib level 1: a third of the PNG encoder's time at level 6, files about 1.3 x larger
    fig.savefig(path, dpi=110, pil_kwargs={"compress_level": 1})
    if svg:
        fig.savefig(path.with_suffix(".svg"), metadata={"Date": None})  # reproducible file
    return path


def _finish(fig: Figure, axes, path, title: str | None, svg: bool = False) -> Path:
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.6)
        ax.margins(x=0)
    for ax in axes[-2:]:
        ax.set_xlabel("time (s)")
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        axes[0].legend(handles, labels, fontsize=8, loc="best")
    if title:
        fig.suptitle(title, fontsize=11)
    _layout(fig, axes, bool(title))
    return save_figure(fig, path, svg)


# Fixed margins, inches: tick labels and a y label on the left of each panel, its title
# above, the time label under the last row. tight_layout would measure every text first,
# a whole extra draw of the figure (a third of the time a run's figures take).
MARGINS_IN = {
    "left": 0.9,
    "right": 0.15,
    "bottom": 0.55,
    "top": 0.35,
    "suptitle": 0.3,
    "wspace": 0.95,
    "hspace": 0.6,
}


def _layout(fig: Figure, axes, title: bool) -> None:
    rows, cols = axes[0].get_subplotspec().get_gridspec().get_geometry()
    w, h = fig.get_size_inches()
    m = MARGINS_IN
    top = m["top"] + (m["suptitle"] if title else 0.0)
    axis_w = (w - m["left"] - m["right"] - (cols - 1) * m["wspace"]) / cols
    axis_h = (h - m["bottom"] - top - (rows - 1) * m["hspace"]) / rows
    fig.subplots_adjust(
        left=m["left"] / w,
        right=1.0 - m["right"] / w,
        bottom=m["bottom"] / h,
        top=1.0 - top / h,
        wspace=m["wspace"] / axis_w,
        hspace=m["hspace"] / axis_h,
    )


def build_outputs(variants: dict, references: dict | None = None):
    fig = Figure(figsize=(10, 8.5))
    axes = list(fig.subplots(3, 2).ravel())
    _draw_outputs(axes, variants, references)
    return fig, axes


def build_commands(variants: dict, references: dict | None = None):
    fig = Figure(figsize=(10, 4.2))
    axes = list(fig.subplots(1, 2).ravel())
    _draw_commands(axes, variants, references)
    return fig, axes


def outputs_figure(
    variants: dict,
    path,
    title: str | None = None,
    references: dict | None = None,
    svg: bool = False,
) -> Path:
    """Six panels of measured outputs, one curve per variant; ``references``:
    {variable name: (time_s, value)} drawn as reference lines. Returns the path."""
    fig, axes = build_outputs(variants, references)
    return _finish(fig, axes, path, title, svg)


def commands_figure(
    variants: dict,
    path,
    title: str | None = None,
    references: dict | None = None,
    svg: bool = False,
) -> Path:
    """Elevator and throttle, one curve per variant; returns the path."""
    fig, axes = build_commands(variants, references)
    return _finish(fig, axes, path, title, svg)


def propulsion_figure(variants: dict, path, title: str | None = None, svg: bool = False) -> Path:
    """Thrust and power (at the throttle and at full throttle), one curve per variant."""
    fig = Figure(figsize=(10, 4.2))
    axes = list(fig.subplots(1, 2).ravel())
    _draw_propulsion(axes, variants)
    return _finish(fig, axes, path, title, svg)


def compare_figure(
    variants: dict,
    path,
    title: str | None = None,
    references: dict | None = None,
    svg: bool = False,
) -> Path:
    """Outputs and commands on one page (4 x 2 panels), one curve per variant."""
    fig = Figure(figsize=(10, 11))
    axes = list(fig.subplots(4, 2).ravel())
    _draw_outputs(axes[:6], variants, references)
    _draw_commands(axes[6:], variants, references)
    return _finish(fig, axes, path, title, svg)
