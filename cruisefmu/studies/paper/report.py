"""``write_report``: the paper study's report into its folder: the figures (PNG and SVG),
report.md and the self-contained report.html."""

from __future__ import annotations

from pathlib import Path

from .figures import figures
from .html_page import to_html
from .markdown_report import appendix, render_markdown


def write_report(out_dir: Path, metrics: dict, runs: dict, calibration) -> None:
    figs = figures(out_dir, runs, metrics, calibration)
    md = render_markdown(metrics, figs) + "\n".join(appendix(figs)) + "\n"
    (out_dir / "report.md").write_text(md, encoding="utf-8")
    (out_dir / "report.html").write_text(to_html(md, out_dir), encoding="utf-8")
