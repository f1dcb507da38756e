"""Figures in the layout of the paper's Figs 3-8, from results.csv data.

* ``outputs_figure``: the six measured outputs, V (m/s), gamma (deg), h (m),
  q (deg/s), alpha (deg), theta (deg), in a 3 x 2 grid;
* ``commands_figure``: elevator (deg) and throttle; the command where it was
  recorded (an autopilot output), solid, and the actuator position dashed;
* ``compare_figure``: both on one page (what ``cruisefmu compare`` draws).

Each takes ``variants``: {legend label: results dict} as returned by
``cruisefmu.cosim.results.read_results`` (column name without unit -> array), one
curve per variant. Signals are found by variable name whatever the
instance is called. Matplotlib's Agg canvas is used directly (no pyplot, no
display needed).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DEG = math.degrees(1.0)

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


def find_column(data: dict, candidates) -> str | None:
    """The first column whose variable name (after 'instance.') is a candidate."""
    for name in candidates:
        for column in data:
            if column.split(".", 1)[-1] == name:
                return column
    return None


def _colors(n: int):
    cycle = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#17becf",
             "#7f7f7f"]
    return [cycle[i % len(cycle)] for i in range(n)]


def _missing(ax, what: str) -> None:
    ax.text(0.5, 0.5, f"{what} not recorded", transform=ax.transAxes, ha="center",
            va="center", color="0.5")


def _draw_outputs(axes, variants: dict) -> None:
    colors = _colors(len(variants))
    for ax, (title, ylabel, names, factor) in zip(axes, OUTPUT_PANELS):
        drawn = False
        for color, (label, data) in zip(colors, variants.items()):
            col = find_column(data, names)
            if col is None:
                continue
            ax.plot(data["time_s"], np.asarray(data[col]) * factor, color=color, lw=1.4, label=label)
            drawn = True
        if not drawn:
            _missing(ax, title)
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(ylabel)


def _draw_commands(axes, variants: dict) -> None:
    colors = _colors(len(variants))
    for ax, (title, ylabel, commands, positions, factor) in zip(axes, COMMAND_PANELS):
        drawn = both = False
        for color, (label, data) in zip(colors, variants.items()):
            cmd, pos = find_column(data, commands), find_column(data, positions)
            if cmd is not None:
                ax.plot(data["time_s"], np.asarray(data[cmd]) * factor, color=color, lw=1.4,
                        label=label)
                if pos is not None:
                    ax.plot(data["time_s"], np.asarray(data[pos]) * factor, color=color, lw=0.9,
                            ls="--")
                    both = True
                drawn = True
            elif pos is not None:
                ax.plot(data["time_s"], np.asarray(data[pos]) * factor, color=color, lw=1.4,
                        label=label)
                drawn = True
        if not drawn:
            _missing(ax, title)
        ax.set_title(title + (" (command solid, actuator dashed)" if both else ""), fontsize=10)
        ax.set_ylabel(ylabel)


def _finish(fig: Figure, axes, path, title: str | None, n_variants: int) -> Path:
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
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path


def outputs_figure(variants: dict, path, title: str | None = None) -> Path:
    """Six panels of measured outputs, one curve per variant; returns the path."""
    fig = Figure(figsize=(10, 8.5))
    axes = list(fig.subplots(3, 2).ravel())
    _draw_outputs(axes, variants)
    return _finish(fig, axes, path, title, len(variants))


def commands_figure(variants: dict, path, title: str | None = None) -> Path:
    """Elevator and throttle, one curve per variant; returns the path."""
    fig = Figure(figsize=(10, 4.2))
    axes = list(fig.subplots(1, 2).ravel())
    _draw_commands(axes, variants)
    return _finish(fig, axes, path, title, len(variants))


def compare_figure(variants: dict, path, title: str | None = None) -> Path:
    """Outputs and commands on one page (4 x 2 panels), one curve per variant."""
    fig = Figure(figsize=(10, 11))
    axes = list(fig.subplots(4, 2).ravel())
    _draw_outputs(axes[:6], variants)
    _draw_commands(axes[6:], variants)
    return _finish(fig, axes, path, title, len(variants))
