"""``build`` and ``env``: the FMUs and the host settings that override what they recorded."""
from __future__ import annotations

from ..output_paths import writable_folder


def cmd_build(args) -> None:
    from ..build import build
    writable_folder(args.out, "--out")
    for path in build(args.out):
        print(path)


def cmd_env(args) -> None:
    from ..hostenv import shell_lines
    print("# optional: settings that make the cruisefmu FMUs use this interpreter instead of the")
    print("# one recorded at build time (README: Loading the FMUs in another tool)")
    print("\n".join(shell_lines()))


def add_build(sub) -> None:
    p = sub.add_parser("build", help="build the four FMUs")
    p.add_argument("--out", default="fmus", metavar="DIR", help="output folder (default fmus/)")
    p.set_defaults(func=cmd_build)


def add_env(sub) -> None:
    p = sub.add_parser("env", help="settings that override the Python an FMU recorded at build "
                                   "time (not needed on the machine that built it)")
    p.set_defaults(func=cmd_env)
