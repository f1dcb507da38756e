"""``scenarios`` and ``init``: the shipped files (``cruisefmu.shipped``) as a user meets them:
listed by name, and copied into a starter project to edit."""

from __future__ import annotations

import shutil
from pathlib import Path

from ..errors import UserError

STARTER_README = """\
# {name}

A cruisefmu project, written by `cruisefmu init` (cruisefmu {version}).

- `scenarios/`: scenario files (docs/scenarios.md), `designs/` the autopilot designs they fly,
  `sweeps/` a sweep file. A file here wins over the shipped one of the same name.
- `examples/`: scripts of the Python API (`python examples/swap_engine.py`).

From this folder: `cruisefmu run velocity_step`, `cruisefmu paper --out paper`,
`cruisefmu sweep envelope_trim`; `cruisefmu scenarios` lists what is here and what is
shipped. The FMUs are built on first use into the per-user cache (`cruisefmu build` writes
them to `fmus/` instead).
"""


def cmd_scenarios(args) -> None:
    """Every scenario and sweep of the working folder and shipped with cruisefmu, one line each."""
    from ..shipped import available, summary

    rows = [
        (name, kind, found) for kind in ("scenario", "sweep") for name, found in available(kind)
    ]
    width = max((len(name) for name, _, _ in rows), default=0)
    for name, kind, found in rows:
        where = "shipped" if found.shipped else str(found.path)
        print(
            f"{name:<{width}}  {kind:<8}  {where:<{len('shipped')}}  {summary(found.path)}".rstrip()
        )


def cmd_init(args) -> None:
    """A starter project in DIR: the shipped scenarios, designs, one sweep, the examples and a
    README; a file that exists is kept as it is."""
    from ..shipped import starter_files
    from ..version import __version__

    folder = Path(args.dir)
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{folder}: is a file, expected a folder for the project")
    files = starter_files()
    kept, written = [], []
    readme = folder / "README.md"
    for target in [folder / rel for _, rel in files] + [readme]:
        if target.parent.exists() and not target.parent.is_dir():
            raise UserError(f"{target.parent}: is a file, expected a folder")
    for source, rel in files:
        target = folder / rel
        if target.exists():
            kept.append(target)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, target)
        written.append(target)
    if readme.exists():
        kept.append(readme)
    else:
        readme.write_text(
            STARTER_README.format(name=folder.resolve().name, version=__version__), encoding="utf-8"
        )
        written.append(readme)
    if not written:
        print(
            f"{folder}: every file of the starter project is there already ({len(kept)} kept "
            f"as they are)"
        )
    else:
        print(
            f"{folder}: {len(written)} files written"
            + (
                f", {len(kept)} kept as they were: {', '.join(str(k) for k in kept)}"
                if kept
                else ""
            )
        )
    print(f"next: cd {folder} && cruisefmu run velocity_step")


def add_commands(sub) -> None:
    p = sub.add_parser(
        "scenarios",
        help="list the scenarios and sweeps of ./scenarios and those "
        "shipped with cruisefmu, one line each",
    )
    p.set_defaults(func=cmd_scenarios)
    p = sub.add_parser(
        "init",
        help="write a starter project: scenarios, designs, a sweep, the "
        "examples and a README (never overwrites a file)",
    )
    p.add_argument("dir", metavar="DIR", help="the project folder (made if it does not exist)")
    p.set_defaults(func=cmd_init)
