"""The figures of a sweep: every metric against each axis with more than one value
(DIR/summary_<axis>.png), with the units from the names. Matplotlib's Agg canvas is used
directly (no pyplot: the caller's backend is left alone), imported when a figure is drawn."""

from __future__ import annotations

import math
from pathlib import Path

from .spec import Sweep
from .summary import latest_rows

UNITS = (
    ("_percent", "percent"),
    ("_mps", "m/s"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_kg", "kg"),
    ("_norm", "0..1"),
    ("_N", "N"),
    ("_s", "s"),
    ("_m", "m"),
)


def axis_label(name: str, fallback: str = "") -> str:
    """'speed_settling_time_s' -> 'speed settling time [s]'; a throttle without a suffix is a
    fraction of full throttle; a name without a unit takes the unit of ``fallback`` (the
    axis target)."""
    for suffix, unit in UNITS:
        if name.endswith(suffix):
            return f"{name[: -len(suffix)].replace('_', ' ')} [{unit}]"
    if "throttle" in name:
        return f"{name.replace('_', ' ')} [fraction of full throttle]"
    for suffix, unit in UNITS:
        if fallback.endswith(suffix):
            return f"{name.replace('_', ' ')} [{unit}]"
    return name.replace("_", " ")


FAILURE_MARKS = {
    "failed": ("x", "red", "failed run"),
    "crashed": ("*", "purple", "crashed run (killed its worker)"),
    "terminated": ("v", "darkorange", "terminated run (e.g. ground contact)"),
    "empty": ("|", "grey", "metric not computed (see message)"),
}
LINESTYLES = ("-", "--", ":", "-.")
MARKERS = ("o", "s", "^", "D", "v", "P")


def _plotted_axes(sweep: Sweep) -> list:
    """The axes that get a figure: varied, not an FMU axis (that one is a line style)."""
    return [a for a in sweep.axes if len(set(a.labels)) > 1 and not a.target.startswith("fmu:")]


def plot_paths(sweep: Sweep, out_dir: Path) -> list[Path]:
    """The figure files ``write_plots`` draws for the sweep (when it has rows to draw)."""
    return [out_dir / f"summary_{axis.name}.png" for axis in _plotted_axes(sweep)]


def write_plots(sweep: Sweep, out_dir: Path) -> list[Path]:
    """One figure per axis with more than one value: every metric against it. The other
    axes with more than one value are series: the FMU axes as line style and marker, the
    other grid axes as colour, named in one legend shared by the panels. Runs that failed
    or were terminated, and completed runs without the metric, are marked along the
    bottom of each panel. No figure for a single-valued axis."""
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.transforms import blended_transform_factory

    rows = list(latest_rows(out_dir / "summary.csv").values())
    varied = [a for a in sweep.axes if len(set(a.labels)) > 1]
    metrics = [m for m in sweep.metrics if any(r.get(m) not in (None, "") for r in rows)]
    if not rows or not metrics:
        return []
    written = []
    for axis in _plotted_axes(sweep):
        styled = [a for a in varied if a.target.startswith("fmu:")]
        coloured = [a for a in varied if a is not axis and not a.random and a not in styled]
        style_keys = sorted({tuple(r[a.name] for a in styled) for r in rows})
        colour_keys = sorted(
            {tuple(r[a.name] for a in coloured) for r in rows}, key=lambda k: [float(v) for v in k]
        )
        cmap = colormaps["viridis"] if len(colour_keys) > 1 else None
        colour = {
            k: (cmap(i / max(1, len(colour_keys) - 1) * 0.9) if cmap else "tab:blue")
            for i, k in enumerate(colour_keys)
        }
        style = {
            k: (LINESTYLES[i % len(LINESTYLES)], MARKERS[i % len(MARKERS)])
            for i, k in enumerate(style_keys)
        }
        n = len(metrics)
        cols = min(3, n)
        fig = Figure(figsize=(4.6 * cols + 2.6, 3.1 * math.ceil(n / cols)))
        FigureCanvasAgg(fig)
        axs = fig.subplots(math.ceil(n / cols), cols, squeeze=False)
        marks_used = set()
        for ax, metric in zip(axs.flat, metrics, strict=False):
            bottom = blended_transform_factory(ax.transData, ax.transAxes)
            groups: dict = {}
            for r in rows:
                groups.setdefault(
                    (tuple(r[a.name] for a in styled), tuple(r[a.name] for a in coloured)), []
                ).append(r)
            for (skey, ckey), group in sorted(groups.items()):
                pts = sorted(
                    (float(g[axis.name]), float(g[metric]))
                    for g in group
                    if g["status"] == "completed" and g.get(metric) not in (None, "")
                )
                line, marker = style[skey]
                if pts:
                    x, y = zip(*pts, strict=True)
                    ax.plot(
                        x,
                        y,
                        marker=marker,
                        ls="none" if axis.random else line,
                        color=colour[ckey],
                        ms=3.5,
                        lw=1.2,
                    )
                for g in group:
                    kind = (
                        g["status"]
                        if g["status"] != "completed"
                        else "empty"
                        if g.get(metric) in (None, "")
                        else None
                    )
                    if kind is not None:
                        m, c, _ = FAILURE_MARKS.get(kind, FAILURE_MARKS["failed"])
                        ax.plot(
                            [float(g[axis.name])],
                            [0.03],
                            marker=m,
                            color=c,
                            ls="none",
                            ms=7,
                            transform=bottom,
                            clip_on=False,
                        )
                        marks_used.add(kind if kind in FAILURE_MARKS else "failed")
            ax.set_xlabel(axis_label(axis.name, axis.target))
            ax.set_ylabel(axis_label(metric))
            ax.grid(True, alpha=0.3)
        for ax in list(axs.flat)[n:]:
            ax.set_visible(False)
        handles = []
        if len(style_keys) > 1:
            title = ", ".join(a.name for a in styled)
            handles.append(Line2D([], [], ls="none", label=f"{title}:"))
            handles += [
                Line2D(
                    [],
                    [],
                    color="black",
                    ls=style[k][0],
                    marker=style[k][1],
                    ms=4,
                    label=" ".join(k),
                )
                for k in style_keys
            ]
        if len(colour_keys) > 1:
            title = ", ".join(axis_label(a.name, a.target) for a in coloured)
            handles.append(Line2D([], [], ls="none", label=f"{title}:"))
            handles += [
                Line2D([], [], color=colour[k], lw=2, label=", ".join(f"{float(v):g}" for v in k))
                for k in colour_keys
            ]
        handles += [
            Line2D(
                [],
                [],
                ls="none",
                marker=FAILURE_MARKS[k][0],
                color=FAILURE_MARKS[k][1],
                ms=7,
                label=FAILURE_MARKS[k][2],
            )
            for k in FAILURE_MARKS
            if k in marks_used
        ]
        fig.suptitle(f"{sweep.name}: metrics against {axis_label(axis.name, axis.target)}")
        # the panels below a band of 0.5 in for the title (tight_layout alone lets the title
        # run into the top panels' labels), the legend in a band on the right
        fig.tight_layout(rect=(0, 0, 1 - 2.4 / fig.get_figwidth(), 1 - 0.5 / fig.get_figheight()))
        if handles:
            fig.legend(handles=handles, loc="upper right", fontsize=8, frameon=False)
        path = out_dir / f"summary_{axis.name}.png"  # as plot_paths names it
        fig.savefig(path, dpi=90)
        written.append(path)
    return written
