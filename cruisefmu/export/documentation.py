"""``documentation/index.html`` of the exported FMU: what it is, its inputs and outputs
with units and start values, the start state (the initializer's record, e.g. the trim)
and every value baked in, the inner step and algorithm, the child FMUs, and how it was
made. One self-contained page, no script, no external resource."""

from __future__ import annotations

import html
import math

from ..provenance import commit
from ..version import __version__
from .container import child_file
from .plan import ExportPlan

STYLE = (
    "body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}"
    "table{border-collapse:collapse;margin:.5em 0 1.5em}"
    "td,th{border:1px solid #bbb;padding:.2em .6em;text-align:left;vertical-align:top}"
    "th{background:#eee}code{background:#f4f4f4}"
)


def _e(value) -> str:
    return html.escape(str(value), quote=True)


def _num(value: float) -> str:
    return repr(float(value)) if isinstance(value, float) and math.isfinite(value) else _e(value)


def _table(head, rows) -> str:
    out = ["<table>", "<tr>" + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr>"]
    out += ["<tr>" + "".join(f"<td>{cell}</td>" for cell in row) + "</tr>" for row in rows]
    return "\n".join(out + ["</table>"])


def _ports(exposed, start_title: str) -> str:
    return _table(
        ("name", "unit", start_title, "inside", "description"),
        [
            (
                f"<code>{_e(e.name)}</code>",
                _e(e.unit),
                _num(e.start),
                f"<code>{_e(e.port)}</code>",
                _e(e.description),
            )
            for e in exposed
        ],
    )


MODES = {
    ("gauss-seidel", False): "sequential (Gauss-Seidel: each child, in the call order, takes "
    "the latest outputs of those before it)",
    ("jacobi", False): "parallel, one thread (Jacobi: every child takes the outputs of "
    "the start of the step)",
    ("jacobi", True): "parallel, one thread per child (Jacobi: every child takes the "
    "outputs of the start of the step)",
}


PLATFORMS = {"2.0": "linux64", "3.0": "x86_64-linux"}  # the container's binaries folder


def index_html(
    plan: ExportPlan,
    identifier: str,
    threads: bool,
    toolbox: str,
    build_messages=(),
    fmi_version: str = "2.0",
) -> str:
    sc, system = plan.scenario, plan.system
    alg = sc.algorithm
    h = alg.step_s
    do_step = f"fmi{fmi_version[0]}DoStep"
    fmus = ", ".join(f"<code>{_e(n)}</code>" for n in system.order)
    parts = [
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{_e(identifier)}</title><style>{STYLE}</style></head><body>",
        f"<h1>{_e(identifier)}: the scenario <code>{_e(sc.name)}</code> as one FMU</h1>",
        f"<p>{_e(sc.description)}</p>" if sc.description else "",
        f"<p>An FMI {fmi_version} Co-Simulation FMU holding the closed loop of the cruisefmu "
        "scenario "
        f"<code>{_e(sc.name)}</code>: the FMUs {fmus} "
        "wired as in the scenario, stepped inside with the scenario's algorithm and step, and "
        "starting from the state the scenario's initialization computed. The host drives the "
        "inputs and reads the outputs like those of any FMU.</p>",
        "<h2>Using it</h2><ul>",
        f"<li>Inner step <b>h = {_num(h)} s</b>. Each <code>{do_step}</code> runs whole inner "
        f"steps: use a communication step that is a multiple of {_num(h)} s "
        f"(the default experiment: {_num(alg.start_time_s)} s to {_num(alg.stop_time_s)} s, "
        f"step {_num(h)} s).</li>",
        f"<li>Start at <b>t = {_num(alg.start_time_s)} s</b>: the start values below are the "
        "state there. An input set between two communication points acts from the next "
        f"<code>{do_step}</code> on.</li>",
        "<li>With the inputs held at their start values the outputs stay at their start "
        "values (a steady start, when the initialization below is a trim).</li></ul>",
        "<h2>Inputs</h2>",
        _ports(plan.inputs, "start value") if plan.inputs else "<p>None.</p>",
        "<h2>Outputs</h2>",
        _ports(plan.outputs, "value at the start"),
        "<h2>Start state</h2>",
    ]
    if plan.initialization:
        default = sc.initializer.key if sc.initializer else ""
        initializer = plan.initialization.get("initializer", default)
        parts.append(
            f"<p>Computed at export by the scenario's initializer "
            f"<code>{_e(initializer)}</code> "
            "and baked into the child FMUs as start values (the FMU does not compute it "
            "again: another start point is another export, e.g. with <code>--set</code> or "
            "another <code>[initial]</code> table):</p>"
        )
        parts.append(
            _table(
                ("quantity", "value"), [(_e(k), _num(v)) for k, v in plan.initialization.items()]
            )
        )
    else:
        parts.append("<p>The scenario has no initializer: the start values below are its own.</p>")
    parts.append(
        "<p>Every value set in the child FMUs before they start (parameters, start "
        "values, and each connected input at the value it holds after the "
        "initialization):</p>"
    )
    parts.append(
        _table(
            ("variable", "value", "unit"),
            [
                (
                    f"<code>{_e(p)}</code>",
                    _num(v),
                    _e(system.fmus[p.instance].unit(p.variable) or ""),
                )
                for p, v in plan.start_values.items()
            ],
        )
    )
    parts.append("<h2>Inside</h2>")
    parts.append(
        f"<p>An FMU container of fmu-manipulation-toolbox {_e(toolbox)} "
        f"(its C runtime is <code>binaries/{PLATFORMS[fmi_version]}/{_e(identifier)}.so"
        "</code>; the children "
        f"are unpacked in <code>resources/00</code>, <code>01</code>, ... in call order). "
        f"Scheduling: {_e(MODES[(alg.method, threads)])}; call order "
        f"{' &rarr; '.join(f'<code>{_e(n)}</code>' for n in system.order)}; "
        f"inner step {_num(h)} s.</p>"
    )
    rows = []
    for i, name in enumerate(system.order):
        info, spec = system.fmus[name], sc.instances[name]
        swapped = f" (swapped for {_e(spec.original_fmu.name)})" if spec.original_fmu else ""
        rows.append(
            (
                f"<code>{_e(name)}</code>",
                f"resources/{i:02x} ({_e(child_file(name))})",
                _e(info.path.name) + swapped,
                _e(info.description.modelName),
                f"<code>{_e(info.guid)}</code>",
                f"<code>{_e(info.sha256)}</code>",
            )
        )
    parts.append(_table(("instance", "inside", "FMU file", "model", "GUID", "SHA-256"), rows))
    parts.append(
        "<p>Connections:</p><ul>"
        + "".join(
            f"<li><code>{_e(c.source)}</code> &rarr; "
            f"{', '.join(f'<code>{_e(t)}</code>' for t in c.targets)}</li>"
            for c in sc.connections
        )
        + "</ul>"
    )
    parts.append("<h2>The scenario's experiment</h2>")
    if sc.references:
        parts.append(
            "<p>Not part of the FMU (its host drives the inputs): the scenario's "
            "references, to reproduce its run.</p><ul>"
        )
        names = {e.port: e.name for e in plan.inputs}
        for r in sc.references:
            target = f"to {_num(r.value)}" if r.value is not None else f"by {_num(r.delta)}"
            where = (
                f"input <code>{_e(names[r.port])}</code>"
                if r.port in names
                else f"<code>{_e(r.port)}</code> (not an input of this FMU)"
            )
            length = f" over {_num(r.duration_s)} s" if r.kind == "ramp" else ""
            parts.append(
                f"<li>{_e(r.kind)} of {where} {target} at t = {_num(r.time_s)} s{length}</li>"
            )
        parts.append("</ul>")
    else:
        parts.append("<p>The scenario changes no input during its run.</p>")
    parts.append("<h2>How it was made</h2><ul>")
    made = commit()
    parts.append(
        f"<li><code>cruisefmu export-fmu</code>, cruisefmu {_e(__version__)}"
        + (f" (commit <code>{_e(made)}</code>)" if made else "")
        + "</li>"
    )
    parts.append(f"<li>Scenario: <code>{_e(sc.path.name)}</code> (<code>{_e(sc.name)}</code>)</li>")
    swaps = [
        f"<code>{_e(n)}={_e(s.fmu.name)}</code>" for n, s in sc.instances.items() if s.original_fmu
    ]
    if swaps:
        parts.append(f"<li>--swap {', '.join(swaps)}</li>")
    if sc.settings:
        parts.append(
            "<li>--set "
            + ", ".join(f"<code>{_e(p)}={_num(v)}</code>" for p, v in sc.settings.items())
            + "</li>"
        )
    parts.append(
        "<li>Container built with fmu-manipulation-toolbox's FMUContainer "
        f"{_e(toolbox)}; the model description and this page written by cruisefmu.</li></ul>"
    )
    if build_messages:
        parts.append(
            "<p>Messages of the container build (a child in a loop of links starts "
            "from the baked link values above; an input neither exposed nor linked keeps "
            "its baked or declared value, an output neither is not read):</p><ul>"
            + "".join(f"<li>{_e(m)}</li>" for m in build_messages)
            + "</ul>"
        )
    parts.append(
        "<h2>Licences</h2><p>The container runtime is part of fmu-manipulation-toolbox, "
        "Copyright Renault SAS, under the 2-Clause BSD licence: "
        "<code>documentation/licenses/fmu-manipulation-toolbox.txt</code>. Each child FMU "
        "keeps its own licence (its <code>modelDescription.xml</code> in "
        "<code>resources/</code>).</p>"
    )
    parts.append("</body></html>\n")
    return "\n".join(p for p in parts if p)
