"""``run``, ``compare``, ``export-ssp``, ``export-fmu`` and ``inspect``: scenarios and FMUs,
through the Python API (``cruisefmu.api``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..cosim.algorithms import ALGORITHMS
from ..errors import UserError

#: the algorithms' options as flags: flag -> (``[algorithm]`` key, type, metavar, help). A
#: flag comes with the first algorithm that takes its key; each means the same for every
#: algorithm that takes it (docs/master.md, "Options").
ALGORITHM_FLAGS: dict[str, tuple] = {
    "--rtol": (
        "rtol",
        float,
        "R",
        "the algorithm's relative error tolerance (algorithm.rtol; "
        "what each algorithm holds to it: docs/scenarios.md)",
    ),
    "--atol": (
        "atol",
        float,
        "A",
        "the algorithm's absolute error tolerance (algorithm.atol; "
        "what each algorithm holds to it: docs/scenarios.md)",
    ),
    "--extrapolation": (
        "extrapolation",
        str,
        "constant|linear|quadratic",
        "how inputs are extrapolated over a step (algorithm.extrapolation; "
        "gauss-seidel, jacobi, adaptive)",
    ),
}

#: how the API's changes are called on this command line (in error messages)
CLI_NAMES = {
    "swap": "--swap",
    "set": "--set",
    "stop_time": "--stop-time",
    "signals": "signals",
    "record": "record",
    "algorithm": "--algorithm",
    **{f"option:{key}": flag for flag, (key, *_) in ALGORITHM_FLAGS.items()},
}


def cmd_inspect(args) -> None:
    """An FMU's variables, or (given a scenario) every instance's, with what the scenario
    sets and connects; which file was read (a shipped one, or the working folder's, and
    the FMUs') is said on stderr."""
    from ..api import inspect_fmu

    if str(args.fmu).lower().endswith(".fmu"):
        from ..fmu_build.folder import stand_in

        path = Path(args.fmu_dir) / Path(args.fmu).name if args.fmu_dir else stand_in(args.fmu)
        if path != Path(args.fmu):
            print(f"cruisefmu inspect: {args.fmu} is not built there: {path}", file=sys.stderr)
        rows = inspect_fmu(path)
        from ..cosim.system import read_fmu

        print(
            f"cruisefmu inspect: {path.name}: {read_fmu(path, path.stem, '').interfaces()}",
            file=sys.stderr,
        )
        columns = ["name", "causality", "variability", "unit", "start", "description"]
    else:
        from ..api import load_scenario
        from ..cosim.system import build_system
        from ..shipped import find

        found = find(args.fmu) if not str(args.fmu).lower().endswith(".ssp") else None
        sc = load_scenario(found.path if found else args.fmu, fmu_dir=args.fmu_dir)
        if found is not None:
            print(
                f"cruisefmu inspect: scenario {sc.name}: {found.path} ({found.origin()})",
                file=sys.stderr,
            )
        folders = sorted({str(spec.fmu.parent) for spec in sc.instances.values()})
        print(f"cruisefmu inspect: FMUs from {', '.join(folders)}", file=sys.stderr)
        system = build_system(sc)
        for name, info in system.fmus.items():
            print(
                f"cruisefmu inspect: instance {name} ({info.path.name}): {info.interfaces()}",
                file=sys.stderr,
            )
        rows = system.variables()
        columns = ["port", "causality", "variability", "unit", "start", "value", "connected_from"]
    if args.json:
        print(json.dumps(rows))
        return
    text = [[("" if r[c] is None else str(r[c])) for c in columns] for r in rows]
    widths = [max(len(c), *(len(t[i]) for t in text)) for i, c in enumerate(columns)]
    widths[-1] = 0  # the last column is not padded

    def line(cells):
        return "  ".join(f"{cell:<{w}}" for cell, w in zip(cells, widths, strict=True)).rstrip()

    print(line(columns))
    for cells in text:
        print(line(cells))


def _split(item: str, option: str, form: str, sep: str = "=") -> tuple[str, str]:
    left, found, right = item.partition(sep)
    if not found or not left or not right:
        raise UserError(f"{option} {item!r}: expected {form}")
    return left, right


def _scenario_from_args(args):
    """The scenario (TOML or .ssp) with --swap, --set, --stop-time, --algorithm and the
    algorithm's option flags applied (file untouched)."""
    from ..api import load_scenario, with_changes

    swap = dict(_split(item, "--swap", "INSTANCE=PATH.fmu") for item in args.swap or ())
    settings = {}
    for item in args.set or ():
        lhs, text = _split(item, "--set", "INSTANCE.VARIABLE=VALUE")
        try:
            settings[lhs] = float(text)
        except ValueError:
            raise UserError(f"--set {item}: {text!r} is not a number") from None
    options = {
        key: getattr(args, f"option_{key}")
        for key, *_ in ALGORITHM_FLAGS.values()
        if getattr(args, f"option_{key}", None) is not None
    }
    return with_changes(
        load_scenario(args.scenario, fmu_dir=args.fmu_dir),
        swap=swap,
        set=settings,
        stop_time=args.stop_time,
        algorithm=args.algorithm,
        algorithm_options=options,
        names=CLI_NAMES,
    )


def _checked_system(sc, args, command: str):
    """The checked system; what the scenario's reader assumed, and inputs nobody connects,
    sets or drives, are a warning each (the inputs an error with --strict)."""
    from ..cosim.system import build_system

    system = build_system(sc)
    for note in sc.notes:
        print(f"cruisefmu {command}: warning: {note}", file=sys.stderr)
    unset = [f"{port} (keeps its start value {start})" for port, start in system.unset_inputs]
    if unset and getattr(args, "strict", False):
        raise UserError(
            f"--strict: {len(unset)} input(s) neither connected, set nor driven: {', '.join(unset)}"
        )
    for text in unset:
        print(
            f"cruisefmu {command}: warning: input {text} is neither connected, set nor driven",
            file=sys.stderr,
        )
    return system


def _status_line(sc, state) -> str:
    return (
        f"status: {state.status} at t = {state.time_s:g} s of {sc.algorithm.stop_time_s:g} s "
        f"({state.steps} steps of {sc.algorithm.step_s:g} s, {state.wall_time_s:.1f} s wall)"
        + _error_text(sc, state.algorithm_report)
    )


def _error_text(sc, report: dict) -> str:
    """What the algorithm says of its error, for the status line ('' without a report)."""
    if "largest_local_error" not in report:
        return ""
    own = (
        f"{report['steps']} steps of its own, {report['rejected']} rejected, "
        if sc.algorithm.method == "adaptive"
        else ""
    )
    iterated = f"{report['iterated']} iterated, " if report.get("iterated") else ""
    return (
        f"; {sc.algorithm.method}: {own}{iterated}largest local error "
        f"{report['largest_local_error']:.2g} x (atol + rtol |y|), rtol {report['rtol']:g}, "
        f"atol {report['atol']:g}"
    )


def _exit_status(state) -> int:
    return {"completed": 0, "interrupted": 130}.get(state.status, 1)


def cmd_run(args) -> int:
    from ..output_paths import writable_folder
    from ..runs import check_size, run_to_folder, variant_folder

    sc = _scenario_from_args(args)
    system = _checked_system(sc, args, "run")
    check_size(system, args.allow_large, "--allow-large")
    out = writable_folder(args.out if args.out else Path("out") / variant_folder(sc), "--out")
    run = run_to_folder(
        system, out, progress=not args.quiet, figures=not args.no_plots, option="--out"
    )
    state = run.result.state
    for warning in state.warnings:
        print(f"cruisefmu run: warning: {warning}", file=sys.stderr)
    print(
        f"results: {out / 'results.csv'}, record: {out / 'run.json'}"
        + (f", figures: {', '.join(str(f) for f in run.figures)}" if run.figures else "")
    )
    print(_status_line(sc, state))
    if state.status != "completed":
        print(f"cruisefmu run: {state.status}: {state.message}", file=sys.stderr)
    return _exit_status(state)


def cmd_compare(args) -> int:
    from ..fmu_build.folder import located
    from ..runs import compare_variants, variant_folder, variant_names

    sc = _scenario_from_args(args)
    instance, files = _split(args.swap_each, "--swap-each", "INSTANCE=A.fmu,B.fmu")
    paths = [f for f in files.split(",") if f.strip()]
    if not paths:
        raise UserError(f"--swap-each {args.swap_each!r}: expected INSTANCE=A.fmu,B.fmu")
    variants = {
        name: located(sc.with_fmu(instance, path, "--swap-each"))
        for name, path in zip(variant_names(paths), paths, strict=True)
    }
    out = Path(args.out) if args.out else Path("out") / f"{variant_folder(sc)}_compare"
    status = 0

    def report(name, run):
        nonlocal status
        state = run.result.state
        print(f"{name}: {run.out_dir / 'results.csv'}; {_status_line(variants[name], state)}")
        if state.status != "completed":
            print(f"cruisefmu compare: {name}: {state.status}: {state.message}", file=sys.stderr)
            status = max(status, _exit_status(state))

    comparison = compare_variants(
        variants,
        instance,
        out,
        sc.name,
        progress=not args.quiet,
        on_run=report,
        out_option="--out",
        allow_large=args.allow_large,
        allow="--allow-large",
    )
    if comparison.figure is not None:
        print(f"figure: {comparison.figure}")
    return status


def cmd_export_ssp(args) -> int:
    from ..cosim.instance import SimulationError
    from ..cosim.ssp.write import export_ssp
    from ..output_paths import writable_file

    sc = _scenario_from_args(args)
    writable_file(args.out, "OUT.ssp")
    try:
        path = export_ssp(sc, args.out)
    except SimulationError as exc:
        print(
            f"cruisefmu export-ssp: failed while computing the start values: {exc}", file=sys.stderr
        )
        return 1
    print(
        f"{path}: SSP 1.0 package of {sc.name} ({len(sc.instances)} components, "
        f"start {sc.algorithm.start_time_s:g} s, stop {sc.algorithm.stop_time_s:g} s)"
    )
    return 0


def _value(value: float, unit: str) -> str:
    return f"{value:.6g}{' ' + unit if unit and unit != '1' else ''}"


def cmd_export_fmu(args) -> int:
    from ..api import export_fmu
    from ..cosim.instance import SimulationError
    from ..output_paths import writable_file

    sc = _scenario_from_args(args)
    writable_file(args.out, "OUT.fmu")
    try:
        exported = export_fmu(
            sc, args.out, threads=args.threads, fmi_version=f"{args.fmi_version}.0"
        )
    except SimulationError as exc:
        print(
            f"cruisefmu export-fmu: failed while computing the start state: {exc}", file=sys.stderr
        )
        return 1
    plan, alg = exported.plan, sc.algorithm
    for warning in plan.warnings:
        print(f"cruisefmu export-fmu: warning: {warning}", file=sys.stderr)
    for port in plan.not_carried:
        print(
            f"cruisefmu export-fmu: warning: the scenario drives {port}, which the FMU does "
            f"not expose: its run cannot be reproduced with this FMU",
            file=sys.stderr,
        )
    print(
        f"{exported.path}: FMI {args.fmi_version}.0 Co-Simulation FMU {exported.identifier} "
        f"of {sc.name} "
        f"({', '.join(plan.system.order)} inside, {alg.method}, inner step {alg.step_s:g} s)"
    )
    inputs = ", ".join(f"{e.name} = {_value(e.start, e.unit)}" for e in plan.inputs) or "none"
    print(f"inputs (start values): {inputs}")
    print(
        f"outputs: {len(plan.outputs)} ({', '.join(e.name for e in plan.outputs[:6])}"
        f"{', ...' if len(plan.outputs) > 6 else ''})"
    )
    if plan.initialization:
        shown = ", ".join(
            f"{k} {_value(v, '')}" for k, v in plan.initialization.items() if isinstance(v, float)
        )
        print(f"start state ({plan.initialization.get('initializer', 'initializer')}): {shown}")
    names = {e.port: e.name for e in plan.inputs}
    for r in sc.references:
        if r.port in names:
            level = f"to {r.value:g}" if r.value is not None else f"by {r.delta:g}"
            print(
                f"the scenario's {r.kind} of {r.port} {level} at t = {r.time_s:g} s is the "
                f"host's to apply, on input {names[r.port]}"
            )
    print("documentation: documentation/index.html in the FMU")
    return 0


FMU_DIR_HELP = (
    "take every instance's FMU (by its file name) from DIR (default: where the "
    "scenario points; our FMUs not built there: ./fmus, else the per-user cache, "
    "built on first use)"
)


def fmu_dir_arg(p, help_text: str = FMU_DIR_HELP) -> None:
    p.add_argument("--fmu-dir", metavar="DIR", help=help_text)


def _scenario_args(p, out_help: str | None) -> None:
    """SCENARIO, --swap, --set, --stop-time, and (``out_help``: a command that runs) --out,
    --quiet, --allow-large."""
    p.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="scenario file (TOML, docs/scenarios.md) or SSP 1.0 package (.ssp), or "
        "the name of one in ./scenarios or shipped (cruisefmu scenarios)",
    )
    fmu_dir_arg(p)
    p.add_argument(
        "--swap",
        action="append",
        metavar="INSTANCE=PATH.fmu",
        help=(
            "run an instance from another FMU file"
            if out_help is not None
            else "take an instance's FMU from another file"
        )
        + " (repeatable)",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="INSTANCE.VARIABLE=VALUE",
        help="set a parameter or an unconnected input's start value; it wins over the "
        "scenario, the parameter file and the trim; initial.KEY=VALUE changes "
        "the trim (initial.airspeed_mps, altitude_m, flight_path_deg) (repeatable)",
    )
    p.add_argument(
        "--stop-time",
        type=float,
        metavar="S",
        help="stop time instead of the "
        "scenario's (the run goes to a folder of its own, .stop-<S>s)",
    )
    p.add_argument(
        "--algorithm",
        metavar="NAME",
        help=f"co-simulation algorithm instead of the scenario's algorithm.method: "
        f"{', '.join(ALGORITHMS)} (docs/master.md)",
    )
    for flag, (key, kind, metavar, text) in ALGORITHM_FLAGS.items():
        p.add_argument(flag, dest=f"option_{key}", type=kind, metavar=metavar, help=text)
    if out_help is not None:
        p.add_argument("--out", metavar="DIR", help=out_help)
        p.add_argument("--quiet", action="store_true", help="no progress bar")
        p.add_argument(
            "--allow-large",
            action="store_true",
            help="run beyond 1e7 steps or 5e7 recorded values (about 1 GB of "
            "results.csv), which is refused otherwise",
        )


def add_commands(sub) -> None:
    p = sub.add_parser(
        "run", help="run a scenario: results.csv, run.json, outputs.png, commands.png"
    )
    _scenario_args(
        p,
        "output folder (default out/<scenario name>, with .<instance>-<FMU> per "
        "--swap, .set-<digest> for --set values and .stop-<S>s for --stop-time)",
    )
    p.add_argument(
        "--no-plots",
        action="store_true",
        help="skip the figures (and remove an earlier run's from the folder)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="refuse inputs that are neither connected, set nor driven",
    )
    p.set_defaults(func=cmd_run)
    p = sub.add_parser(
        "compare", help="run a scenario once per FMU of one instance, overlay figure"
    )
    _scenario_args(
        p,
        "output folder (default out/<scenario name>_compare, the name with the "
        "suffixes of run for --swap, --set and --stop-time)",
    )
    p.add_argument(
        "--swap-each",
        required=True,
        metavar="INSTANCE=A.fmu,B.fmu",
        help="the instance and the FMU files to run it from, one run each",
    )
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser("export-ssp", help="write the scenario as an SSP 1.0 package")
    _scenario_args(p, None)
    p.add_argument("out", metavar="OUT.ssp")
    p.set_defaults(func=cmd_export_ssp)
    p = sub.add_parser(
        "export-fmu",
        help="write the scenario's system as one FMI 2.0 (or "
        "3.0) Co-Simulation FMU, starting from its trim",
    )
    _scenario_args(p, None)
    p.add_argument(
        "out", metavar="OUT.fmu", help="the FMU file; its name without .fmu is the model identifier"
    )
    p.add_argument(
        "--fmi-version",
        choices=("2", "3"),
        default="2",
        metavar="VERSION",
        help="the FMI version of the FMU: 2 (default) or 3; its children are the "
        "scenario's FMUs, of either version (--fmu-dir fmus/fmi3: FMI 3.0 ones)",
    )
    p.add_argument(
        "--threads",
        action="store_true",
        help="with method jacobi: each child FMU steps in a thread of its own",
    )
    p.set_defaults(func=cmd_export_fmu)


def add_inspect(sub) -> None:
    p = sub.add_parser(
        "inspect",
        help="list the variables of an FMU, or of every instance of a "
        "scenario: causality, variability, unit, start",
    )
    p.add_argument(
        "fmu",
        metavar="FMU|SCENARIO",
        help="an FMI 2.0 or 3.0 .fmu file, or a scenario (TOML or .ssp, or its name): "
        "every instance's variables with the value the scenario sets and the "
        "connection",
    )
    fmu_dir_arg(p)
    p.add_argument("--json", action="store_true", help="print one JSON array")
    p.set_defaults(func=cmd_inspect)
