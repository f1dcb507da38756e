"""``build`` and ``env``: the FMUs, and the host settings of the fallback binary."""
from __future__ import annotations

from ..output_paths import writable_folder


def cmd_build(args) -> None:
    from ..fmu_build.build import build
    writable_folder(args.out, "--out")
    for path in build(args.out):
        print(path)


def cmd_env(args) -> None:
    from ..hostenv import shell_lines
    print("# the settings pythonfmu's fallback binary needs (a build without a C compiler); for")
    print("# cruisefmu's runtime only LD_PRELOAD matters, optionally: it then starts this libpython")
    print("# instead of the one the FMU carries (README: Loading the FMUs in another tool)")
    print("\n".join(shell_lines()))


def add_build(sub) -> None:
    p = sub.add_parser("build", help="build the four FMUs")
    p.add_argument("--out", default="fmus", metavar="DIR", help="output folder (default fmus/)")
    p.set_defaults(func=cmd_build)


def add_env(sub) -> None:
    p = sub.add_parser("env", help="host settings for pythonfmu's fallback binary (cruisefmu's "
                                   "own runtime needs none)",
                       description="Prints the shell lines (export ...) a host needs to run FMUs "
                                   "built with pythonfmu's fallback binary (a build without a C "
                                   "compiler): LD_PRELOAD of this Python's libpython, PYTHONHOME "
                                   "and PYTHONPATH. FMUs with cruisefmu's own runtime need none of "
                                   "them (with LD_PRELOAD they start that libpython instead of "
                                   "the one they carry).")
    p.set_defaults(func=cmd_env)
