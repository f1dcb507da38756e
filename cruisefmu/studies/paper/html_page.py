"""report.html: report.md as one self-contained page. The Markdown is rendered by
Python-Markdown (``tables`` extension: header rows are <th>); figures are embedded as data
URIs with their captions, so the page is one file.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

import markdown

CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', sans-serif; max-width: 1150px;
       margin: 2em auto; padding: 0 1.2em; line-height: 1.45; color: #222; }
h1 { font-size: 1.6em; } \
h2 { margin-top: 2em; border-bottom: 1px solid #ccc; padding-bottom: .2em; }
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
    body = markdown.markdown(report_md, extensions=["tables", "sane_lists"], output_format="html")

    def figure(match):
        alt, src = html.unescape(match.group(1)), match.group(2)
        path = out_dir / src
        if not path.is_file():
            return match.group(0)
        data = base64.b64encode(path.read_bytes()).decode()
        return (
            f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(alt)}</figcaption></figure>"
        )

    body = re.sub(r'<p><img alt="([^"]*)" src="([^"]+\.png)"\s*/?></p>', figure, body)
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>cruisefmu: the paper's experiments</title><style>{CSS}</style></head>"
        f"<body>\n{body}\n</body></html>\n"
    )
