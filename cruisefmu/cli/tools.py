"""``build`` and ``env``: the FMUs, and the host settings of the fallback binary."""

from __future__ import annotations

from ..output_paths import writable_folder


def cmd_build(args) -> None:
    from ..fmu_build.build import OUT_DIRS, build

    version = FMI_VERSIONS[args.fmi_version]
    out = args.out if args.out is not None else OUT_DIRS[version]
    writable_folder(out, "--out")
    for path in build(out, fmi_version=version):
        print(path)


def cmd_env(args) -> None:
    from ..hostenv import shell_lines

    print("# the settings pythonfmu's fallback binary needs (a build without a C compiler); for")
    print(
        "# cruisefmu's runtime only LD_PRELOAD matters, optionally: it then starts this libpython"
    )
    print("# instead of the one the FMU carries (README: Loading the FMUs in another tool)")
    print("\n".join(shell_lines()))


# --fmi-version: what the user types -> the version of the build
FMI_VERSIONS = {"2": "2.0", "2.0": "2.0", "3": "3.0", "3.0": "3.0"}


def add_build(sub) -> None:
    p = sub.add_parser(
        "build",
        help="build the four FMUs",
        description="Builds EngineSimple, EngineComplex, Airframe and Autopilot "
        "as FMI 2.0 (the default) or FMI 3.0 FMUs, each offering "
        "Co-Simulation and Model Exchange.",
    )
    p.add_argument(
        "--fmi-version",
        choices=sorted(FMI_VERSIONS),
        default="2",
        metavar="VERSION",
        help="the FMI version: 2 (default) or 3",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="output folder (default fmus/ for FMI 2.0, fmus/fmi3/ for FMI 3.0)",
    )
    p.set_defaults(func=cmd_build)


def add_env(sub) -> None:
    p = sub.add_parser(
        "env",
        help="host settings for pythonfmu's fallback binary (cruisefmu's own runtime needs none)",
        description="Prints the shell lines (export ...) a host needs to run FMUs "
        "built with pythonfmu's fallback binary (a build without a C "
        "compiler): LD_PRELOAD of this Python's libpython, PYTHONHOME "
        "and PYTHONPATH. FMUs with cruisefmu's own runtime need none of "
        "them (with LD_PRELOAD they start that libpython instead of "
        "the one they carry).",
    )
    p.set_defaults(func=cmd_env)
