"""The files an FMI 3.0 archive holds beyond the FMI 2.0 one (FMI 3.0 section 2.5):

* ``terminalsAndIcons/terminalsAndIcons.xml``: the ports grouped into terminals (the slave's
  ``terminals``, components/ports.py);
* ``documentation/index.html``: the FMU as a host sees it, made from its model description
  and its slave (interfaces, how they are called, variables with units, starts and ranges,
  states, event indicators, terminals), so it matches the binary it ships with;
* ``documentation/externalDependencies.txt``: none beyond the C library (the FMU carries
  its CPython);
* ``documentation/licenses/license.txt`` with the licenses of what the FMU carries
  (cruisefmu's model code and runtime, pythonfmu's slave framework, CPython), each license
  text as installed.
"""

from __future__ import annotations

import html
import importlib.metadata
import sys
import sysconfig
import xml.etree.ElementTree as ET
from pathlib import Path

PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{model}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:2px 6px;text-align:left}}
</style></head><body>
<h1>{model}</h1>
<p>{description}</p>
<p>An FMI 3.0 FMU with both interfaces, Co-Simulation and Model Exchange, made by {tool}
on {date} (instantiationToken <code>{token}</code>). It carries the CPython {python} it
runs in, so it needs no Python on the machine; in a Python host (CPython 3.9 or later) it
joins the host's interpreter. One binary, <code>binaries/x86_64-linux/{model}.so</code>,
links only the C library.</p>
<h2>Calling it</h2>
<ul>
<li><b>Co-Simulation</b> (fmi3InstantiateCoSimulation with eventModeUsed false): the FMU
integrates itself with RK4 in internal steps of at most its <code>integration_step_s</code>
(where it has one). fmi3DoStep never returns early (earlyReturn is always false) and the
event mode is not used (hasEventMode is false). A step the model refuses is fmi3Discard,
the FMU left where it was; the end of the simulation by the model (ground contact) is
fmi3OK with terminateSimulation true.</li>
<li><b>Model Exchange</b> (fmi3InstantiateModelExchange): {n_states} continuous states and
{n_indicators} event indicators below; the discontinuities of the model are modes held
between events and switched by fmi3UpdateDiscreteStates; no time events.</li>
<li>A call in a state that does not allow it returns fmi3Error with one message naming the
call and the state; every refused call changes nothing.</li>
</ul>
<h2>Variables</h2>
<table><tr><th>name</th><th>value reference</th><th>causality</th><th>variability</th>
<th>unit</th><th>start</th><th>range</th><th>description</th></tr>
{variables}
</table>
<h2>Continuous states (Model Exchange)</h2>
<table><tr><th>#</th><th>state</th><th>unit</th><th>nominal</th><th>derivative</th></tr>
{states}
</table>
<h2>Event indicators (Model Exchange)</h2>
<table><tr><th>#</th><th>indicator</th><th>value</th></tr>
{indicators}
</table>
<h2>Terminals</h2>
<table><tr><th>terminal</th><th>members</th><th>description</th></tr>
{terminals}
</table>
</body></html>
"""
EXTERNAL = (
    "None beyond the C library (glibc 2.34 or later: libc, libdl, libpthread). The FMU "
    "carries the CPython it runs in (resources/python/) and finds it by itself; no "
    "Python, environment variable or setting is needed on the machine.\n"
)


def _row(cells) -> str:
    return "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + "</tr>"


def _range(var) -> str:
    low, high = var.get("min"), var.get("max")
    if low is None and high is None:
        return ""
    return f"{low if low is not None else ''} .. {high if high is not None else ''}"


def index_html(slave, xml: ET.Element) -> bytes:
    """documentation/index.html of ``slave``'s FMI 3.0 model description ``xml``."""
    model_variables = xml.find("ModelVariables")
    assert model_variables is not None  # the slave's to_xml3 writes it
    variables = list(model_variables)
    name_of = {v.get("valueReference"): v.get("name") for v in variables}
    rows = [
        _row(
            (
                v.get("name"),
                v.get("valueReference"),
                v.get("causality"),
                v.get("variability"),
                v.get("unit") or "",
                v.get("start") or "",
                _range(v),
                v.get("description") or "",
            )
        )
        for v in variables
    ]
    derivatives = xml.findall("ModelStructure/ContinuousStateDerivative")
    by_vr = {v.get("valueReference"): v for v in variables}
    states = []
    for k, (state, unknown) in enumerate(zip(slave.states, derivatives, strict=True), 1):
        derivative = by_vr[unknown.get("valueReference")]
        states.append(
            _row(
                (
                    k,
                    name_of[derivative.get("derivative")],
                    state.unit,
                    repr(state.nominal),
                    derivative.get("name"),
                )
            )
        )
    indicators = [_row((k, name, text)) for k, (name, text) in enumerate(slave.indicators, 1)]
    terminals = [_row((name, ", ".join(ports), text)) for name, text, ports in slave.terminals]
    python = f"{sys.version_info[0]}.{sys.version_info[1]}"
    page = PAGE.format(
        model=html.escape(xml.attrib["modelName"]),
        description=html.escape(xml.get("description") or ""),
        tool=html.escape(xml.get("generationTool") or ""),
        date=html.escape(xml.get("generationDateAndTime") or ""),
        token=html.escape(xml.attrib["instantiationToken"]),
        python=python,
        n_states=len(slave.states),
        n_indicators=len(slave.indicators),
        variables="\n".join(rows),
        states="\n".join(states),
        indicators="\n".join(indicators),
        terminals="\n".join(terminals),
    )
    return page.encode()


def _license_file(distribution: str) -> bytes | None:
    """The license text an installed distribution ships, or None."""
    try:
        dist = importlib.metadata.distribution(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None
    for path in dist.files or ():
        if Path(str(path)).name.upper().startswith(("LICENSE", "LICENCE", "COPYING")):
            located = Path(str(dist.locate_file(path)))  # a Path (typeshed: SimplePath)
            if located.is_file():
                return located.read_bytes()
    return None


def licenses() -> dict[str, bytes]:
    """documentation/licenses/: license.txt naming what the FMU carries, and their texts."""
    parts = [
        ("cruisefmu", "the model code and the FMI runtime", "MIT License"),
        (
            "pythonfmu",
            "pythonfmu's slave framework (resources/cruisefmu_pythonfmu_*)",
            "MIT License",
        ),
        (
            "CPython",
            "the carried CPython (resources/python/)",
            "Python Software Foundation License Version 2",
        ),
    ]
    texts = {"cruisefmu": _license_file("cruisefmu"), "pythonfmu": _license_file("pythonfmu")}
    stdlib_license = Path(sysconfig.get_paths()["stdlib"]) / "LICENSE.txt"
    texts["CPython"] = stdlib_license.read_bytes() if stdlib_license.is_file() else None
    lines = ["This FMU carries:", ""]
    out = {}
    for name, what, kind in parts:
        text = texts[name]
        where = f"; its text: {name}-LICENSE.txt" if text else ""
        lines.append(f"* {what}: {name}, {kind}{where}")
        if text:
            out[f"documentation/licenses/{name}-LICENSE.txt"] = text
    out["documentation/licenses/license.txt"] = ("\n".join(lines) + "\n").encode()
    return out


def fmi3_files(slave, xml: ET.Element, terminals: bytes) -> dict[str, bytes]:
    """Archive path -> content of the files above, for ``slave`` and its model description."""
    return {
        "terminalsAndIcons/terminalsAndIcons.xml": terminals,
        "documentation/index.html": index_html(slave, xml),
        "documentation/externalDependencies.txt": EXTERNAL.encode(),
        **licenses(),
    }
