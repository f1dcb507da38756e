"""Command line of cruisefmu. Bad input exits 2 with one line naming the cause."""
from __future__ import annotations

import argparse
import json
import math
import sys

from .errors import UserError
from .outputs import writable_file, writable_folder

DESCRIPTION = """\
The ANCE UAV cruise-autopilot study of AIAA 2016-3538 as FMI 2.0 co-simulation FMUs
(EngineSimple, EngineComplex, Airframe, Autopilot) and a co-simulation master.
Typical use: `cruisefmu build`, then `cruisefmu run scenarios/velocity_step.toml`
(README.md; the scenario format is docs/scenarios.md, the Python API docs/api.md)."""


def _user_errors() -> tuple:
    """The exception types that mean bad input (the model's own are imported only
    when an error is being reported, so the CLI starts without numpy)."""
    from components.atmosphere import AtmosphereRangeError
    from components.engines import EngineInputError
    return (UserError, AtmosphereRangeError, EngineInputError)

# Paper Table 4 (54 m/s, 2438 m)
PAPER_TABLE4 = {"alpha_deg": 0.754, "theta_deg": 0.754, "elevator_deg": -3.118,
                "throttle": {"simple": 0.3825, "complex": 0.4704}}


def _flight_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--engine", choices=("simple", "complex"), default="complex")
    p.add_argument("--speed", type=float, default=54.0, metavar="M_S", help="true airspeed, m/s")
    p.add_argument("--altitude", type=float, default=2438.0, metavar="M", help="altitude, m")
    p.add_argument("--gamma", type=float, default=0.0, metavar="DEG", help="flight-path angle, deg")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _trim(args):
    from .flight.plant import Aircraft
    from .flight.trim import trim
    aircraft = Aircraft.with_engine(args.engine)
    return aircraft, trim(aircraft, args.speed, args.altitude, math.radians(args.gamma))


def trim_record(point) -> dict:
    return {"alpha_deg": math.degrees(point.alpha_rad), "theta_deg": math.degrees(point.theta_rad),
            "elevator_deg": math.degrees(point.elevator_rad), "throttle": point.throttle_norm,
            "thrust_N": point.thrust_N, "residual": point.residual}


def cmd_trim(args) -> None:
    _, point = _trim(args)
    rec = trim_record(point)
    if args.json:
        print(json.dumps(rec))
        return
    print(f"trim, {args.engine} engine, V = {args.speed:g} m/s, H = {args.altitude:g} m, "
          f"gamma = {args.gamma:g} deg")
    for key, value in rec.items():
        print(f"  {key:<13} {value: .6g}")


def cmd_linearize(args) -> None:
    from .flight.linearize import linearize, modes
    aircraft, point = _trim(args)
    model = linearize(aircraft, point)
    found = [m.as_dict() for m in modes(model)]
    if args.json:
        print(json.dumps({"A": model.A.tolist(), "B": model.B.tolist(),
                          "C": model.C.tolist(), "D": model.D.tolist(),
                          "state_names": list(model.state_names),
                          "input_names": list(model.input_names),
                          "output_names": list(model.output_names), "modes": found}))
        return
    import numpy as np
    np.set_printoptions(precision=4, suppress=True, linewidth=160)
    print(f"linear model, {args.engine} engine, V = {args.speed:g} m/s, H = {args.altitude:g} m")
    print("states:", " ".join(model.state_names))
    print("inputs:", " ".join(model.input_names))
    print("A =\n", model.A, "\nB =\n", model.B, sep="")
    print(f"{'mode':<22}{'eigenvalue':>24}{'wn rad/s':>11}{'zeta':>8}{'period s':>10}")
    for m in found:
        eig = f"{m['eigenvalue_real']:.4f} +- {m['eigenvalue_imag']:.4f}j"
        period = f"{m['period_s']:.2f}" if m["period_s"] else "-"
        print(f"{m['name']:<22}{eig:>24}{m['wn']:>11.4f}{m['zeta']:>8.3f}{period:>10}")


def cmd_table4(args) -> None:
    """Trim of both engines at 54 m/s, 2438 m beside the paper's Table 4."""
    from .flight.plant import Aircraft
    from .flight.trim import trim
    print("Trim at V = 54 m/s, H = 2438 m (paper Table 4 beside this model)")
    print(f"{'quantity':<16}{'paper':>10}{'simple':>10}{'complex':>10}")
    points = {e: trim(Aircraft.with_engine(e), 54.0, 2438.0) for e in ("simple", "complex")}
    rows = [("alpha deg", "alpha_deg", 1), ("theta deg", "theta_deg", 1),
            ("elevator deg", "elevator_deg", 1)]
    for label, key, _ in rows:
        vals = [trim_record(points[e])[key] for e in ("simple", "complex")]
        print(f"{label:<16}{PAPER_TABLE4[key]:>10.3f}{vals[0]:>10.3f}{vals[1]:>10.3f}")
    print(f"{'throttle % simple':<16}{100 * PAPER_TABLE4['throttle']['simple']:>10.2f}"
          f"{100 * points['simple'].throttle_norm:>10.2f}{'':>10}")
    print(f"{'throttle % cmplx':<16}{100 * PAPER_TABLE4['throttle']['complex']:>10.2f}"
          f"{'':>10}{100 * points['complex'].throttle_norm:>10.2f}")


def cmd_build(args) -> None:
    from .build import build
    writable_folder(args.out, "--out")
    for path in build(args.out):
        print(path)


def cmd_env(args) -> None:
    from .hostenv import shell_lines
    print("# optional: settings that make the cruisefmu FMUs use this interpreter instead of the")
    print("# one recorded at build time (README: Loading the FMUs in another tool)")
    print("\n".join(shell_lines()))


def cmd_inspect(args) -> None:
    from .api import inspect_fmu
    rows = inspect_fmu(args.fmu)
    if args.json:
        print(json.dumps(rows))
        return
    widths = {"name": max(len(r["name"]) for r in rows), "causality": 15, "variability": 11,
              "unit": max(4, *(len(r["unit"]) for r in rows))}
    print(f"{'name':<{widths['name']}}  {'causality':<15}  {'variability':<11}  "
          f"{'unit':<{widths['unit']}}  {'start':>12}  description")
    for r in rows:
        start = "" if r["start"] is None else str(r["start"])
        print(f"{r['name']:<{widths['name']}}  {r['causality']:<15}  {r['variability']:<11}  "
              f"{r['unit']:<{widths['unit']}}  {start:>12}  {r['description']}")


def cmd_design(args) -> None:
    from .studies.design import design, write_design
    from .flight.plant import Aircraft
    if args.engine_fmu:
        from .flight.fmu_engine import FmuEngine
        engine = FmuEngine(args.engine_fmu)
        aircraft, name = Aircraft(engine), str(args.engine_fmu)
    else:
        engine, aircraft, name = None, Aircraft.with_engine(args.engine), args.engine
    try:
        d = design(aircraft, name, args.speed, args.altitude)
    finally:
        if engine is not None:
            engine.close()
    write_design(d, args.out)
    gm, sm = d.gamma_margins, d.speed_margins
    print(f"autopilot design for the {name} engine at {args.speed:g} m/s, {args.altitude:g} m -> {args.out}")
    print(f"  flight-path loop: gain margin {gm.gain_margin_dB:.1f} dB, phase margin {gm.phase_margin_deg:.1f} deg")
    print(f"  airspeed loop:    gain margin {sm.gain_margin_dB:.1f} dB, phase margin {sm.phase_margin_deg:.1f} deg")
    print(f"  gamma step: overshoot {100 * d.gamma_step.overshoot:.1f} percent, settling {d.gamma_step.settling_time_s:.2f} s")
    print(f"  speed step: overshoot {100 * d.speed_step.overshoot:.1f} percent, settling {d.speed_step.settling_time_s:.2f} s")
    vs = d.velocity_step
    print(f"  velocity step (+4 m/s, linear, throttle limited): gamma {vs.gamma_min_deg:+.2f} .. "
          f"{vs.gamma_max_deg:+.2f} deg, altitude {vs.altitude_min_m:+.2f} .. {vs.altitude_max_m:+.2f} m, "
          f"full throttle {vs.full_throttle_s:.2f} s")
    print(f"  slowest closed-loop pole: {max(z.real for z in d.poles):.4f} 1/s;"
          f" constraints met: {d.optimizer['constraints_met']}"
          + (f" (unmet: {', '.join(d.optimizer['unmet'])})" if d.optimizer["unmet"] else ""))


def cmd_paper(args) -> None:
    from pathlib import Path
    from .studies.paper import run_study
    out = Path(args.out)
    designs = None if args.redesign else Path(args.designs or Path(args.scenarios) / "designs")
    metrics = run_study(out, Path(args.fmus), Path(args.scenarios), designs_dir=designs,
                        progress=not args.quiet)
    print(f"report: {out / 'report.md'} and {out / 'report.html'}; metrics: {out / 'metrics.json'} "
          f"({metrics['wall_time_s']:.0f} s)")


def cmd_sweep(args) -> int:
    from pathlib import Path
    from .studies.sweep import load_sweep, run_sweep
    if args.workers < 1:
        raise UserError(f"--workers {args.workers}: expected a whole number >= 1")
    if not (args.connect_timeout > 0 and math.isfinite(args.connect_timeout)):
        raise UserError(f"--connect-timeout {args.connect_timeout:g}: expected a number of seconds > 0")
    sweep = load_sweep(args.sweep)
    out = Path(args.out) if args.out else Path("out") / "sweeps" / sweep.name
    counts = run_sweep(sweep, out, workers=args.workers, scheduler=args.scheduler,
                       progress=not args.quiet, retry_failed=args.retry_failed,
                       connect_timeout_s=args.connect_timeout)
    summary = out / "summary.csv"
    print(f"summary: {summary} ({counts['total']} runs: {counts['completed']} completed, "
          f"{counts['failed']} failed, {counts['terminated']} terminated; {counts['ran']} run now, "
          f"{counts['skipped']} already done; {counts['wall_time_s']:.1f} s)")
    bad = counts["failed"] + counts["terminated"]
    if bad:
        print(f"cruisefmu sweep: {counts['failed']} of {counts['total']} runs failed and "
              f"{counts['terminated']} terminated (ground contact or another end set by an FMU); "
              f"why is in the status and message columns of {summary}"
              + ("; rerun the failed ones with --retry-failed" if counts["failed"] else "")
              + ("" if args.allow_failures else " (exit 1; --allow-failures exits 0)"),
              file=sys.stderr)
        return 0 if args.allow_failures else 1
    return 0


# ----------------------------------------------------------------- scenarios: run, compare, export-ssp
def _split(item: str, option: str, form: str, sep: str = "=") -> tuple[str, str]:
    left, found, right = item.partition(sep)
    if not found or not left or not right:
        raise UserError(f"{option} {item!r}: expected {form}")
    return left, right


def _scenario_from_args(args):
    """The scenario (TOML or .ssp) with --swap, --set and --stop-time applied (file untouched)."""
    from .api import load_scenario
    from .cosim.scenario import parse_port
    sc = load_scenario(args.scenario)
    for item in args.swap or ():
        instance, path = _split(item, "--swap", "INSTANCE=PATH.fmu")
        sc = sc.with_fmu(instance, path)
    for item in args.set or ():
        lhs, text = _split(item, "--set", "INSTANCE.VARIABLE=VALUE")
        port = parse_port(lhs, f"--set {item}")
        try:
            value = float(text)
        except ValueError:
            raise UserError(f"--set {item}: {text!r} is not a number") from None
        sc = sc.with_setting(port, value)
    if args.stop_time is not None:
        sc = sc.with_stop_time(args.stop_time)
    return sc


def _checked_system(sc, args, command: str):
    """The checked system; inputs nobody connects, sets or drives are a warning each
    (an error with --strict)."""
    from .cosim.system import build_system
    system = build_system(sc)
    unset = [f"{port} (keeps its start value {start})" for port, start in system.unset_inputs]
    if unset and getattr(args, "strict", False):
        raise UserError(f"--strict: {len(unset)} input(s) neither connected, set nor driven: "
                        f"{', '.join(unset)}")
    for text in unset:
        print(f"cruisefmu {command}: warning: input {text} is neither connected, set nor "
              f"driven", file=sys.stderr)
    return system


def variant_folder(sc) -> str:
    """out/<this> for a scenario: its name, plus each --swap (instance-FMU stem) and a
    digest of the --set values, so variants never overwrite each other's results."""
    import hashlib
    parts = [sc.name]
    parts += [f"{n}-{spec.fmu.stem}" for n, spec in sc.instances.items() if spec.original_fmu]
    if sc.settings:
        text = ";".join(f"{p}={v!r}" for p, v in sorted(sc.settings.items(), key=lambda i: str(i[0])))
        parts.append("set-" + hashlib.sha256(text.encode()).hexdigest()[:8])
    return ".".join(parts)


FIGURES = ("outputs.png", "commands.png")


def _draw_run(out, label: str) -> list:
    """outputs.png and commands.png of one run (nothing if fewer than two samples)."""
    from .studies.plots import commands_figure, outputs_figure
    from .cosim.results import read_results
    data = read_results(out / "results.csv")
    if len(data["time_s"]) < 2:
        return []
    outputs, commands = (out / name for name in FIGURES)
    return [outputs_figure({label: data}, outputs, title=f"{label}: measured outputs"),
            commands_figure({label: data}, commands, title=f"{label}: commands")]


def _status_line(sc, state) -> str:
    return (f"status: {state.status} at t = {state.time_s:g} s of {sc.algorithm.stop_time_s:g} s "
            f"({state.steps} steps of {sc.algorithm.step_s:g} s, {state.wall_time_s:.1f} s wall)")


def _exit_status(state) -> int:
    return {"completed": 0, "interrupted": 130}.get(state.status, 1)


def cmd_run(args) -> int:
    from pathlib import Path
    from .cosim.results import run_scenario
    sc = _scenario_from_args(args)
    system = _checked_system(sc, args, "run")
    out = writable_folder(args.out if args.out else Path("out") / variant_folder(sc), "--out")
    state, out = run_scenario(system, out, progress=not args.quiet)
    for warning in state.warnings:
        print(f"cruisefmu run: warning: {warning}", file=sys.stderr)
    swapped = [f"{n}={spec.fmu.stem}" for n, spec in sc.instances.items() if spec.original_fmu]
    label = sc.name + (f" ({', '.join(swapped)})" if swapped else "")
    if args.no_plots:
        figures = []
        for name in FIGURES:  # an earlier run's figures would no longer match results.csv
            (out / name).unlink(missing_ok=True)
    else:
        figures = _draw_run(out, label)
    print(f"results: {out / 'results.csv'}, record: {out / 'run.json'}"
          + (f", figures: {', '.join(str(f) for f in figures)}" if figures else ""))
    print(_status_line(sc, state))
    if state.status != "completed":
        print(f"cruisefmu run: {state.status}: {state.message}", file=sys.stderr)
    return _exit_status(state)


def _variant_names(paths) -> list[str]:
    from pathlib import Path
    names = []
    for p in paths:
        stem, name, k = Path(p).stem, Path(p).stem, 2
        while name in names:
            name, k = f"{stem}_{k}", k + 1
        names.append(name)
    return names


def cmd_compare(args) -> int:
    from pathlib import Path
    from .studies.plots import compare_figure
    from .cosim.results import read_results, run_scenario
    from .cosim.system import build_system
    sc = _scenario_from_args(args)
    instance, files = _split(args.swap_each, "--swap-each", "INSTANCE=A.fmu,B.fmu")
    paths = [f for f in files.split(",") if f.strip()]
    if not paths:
        raise UserError(f"--swap-each {args.swap_each!r}: expected INSTANCE=A.fmu,B.fmu")
    variants = {name: sc.with_fmu(instance, path) for name, path in zip(_variant_names(paths), paths)}
    for variant in variants.values():  # every user error before the first run
        build_system(variant)
    out = writable_folder(args.out if args.out else Path("out") / f"{sc.name}_compare", "--out")
    data, status = {}, 0
    for name, variant in variants.items():
        state, run_dir = run_scenario(variant, out / name, progress=not args.quiet)
        print(f"{name}: {run_dir / 'results.csv'}; {_status_line(variant, state)}")
        if state.status != "completed":
            print(f"cruisefmu compare: {name}: {state.status}: {state.message}", file=sys.stderr)
            status = max(status, _exit_status(state))
        result = read_results(run_dir / "results.csv")
        if len(result["time_s"]) >= 2:
            data[name] = result
    if data:
        figure = compare_figure(data, out / "compare.png",
                                title=f"{sc.name}: {instance} = {', '.join(data)}")
        print(f"figure: {figure}")
    return status


def cmd_export_ssp(args) -> int:
    from .cosim.master import SimulationError
    from .cosim.ssp import export_ssp
    sc = _scenario_from_args(args)
    writable_file(args.out, "OUT.ssp")
    try:
        path = export_ssp(sc, args.out)
    except SimulationError as exc:
        print(f"cruisefmu export-ssp: failed while computing the start values: {exc}",
              file=sys.stderr)
        return 1
    print(f"{path}: SSP 1.0 package of {sc.name} ({len(sc.instances)} components, "
          f"start {sc.algorithm.start_time_s:g} s, stop {sc.algorithm.stop_time_s:g} s)")
    return 0


def _scenario_args(p: argparse.ArgumentParser, out_help: str | None) -> None:
    p.add_argument("scenario", metavar="SCENARIO",
                   help="scenario file (TOML, docs/scenarios.md) or SSP 1.0 package (.ssp)")
    p.add_argument("--swap", action="append", metavar="INSTANCE=PATH.fmu",
                   help="run an instance from another FMU file (repeatable)")
    p.add_argument("--set", action="append", metavar="INSTANCE.VARIABLE=VALUE",
                   help="set a parameter or an unconnected input's start value; it wins over the "
                        "scenario, the parameter file and the trim (repeatable)")
    p.add_argument("--stop-time", type=float, metavar="S", help="stop time instead of the scenario's")
    if out_help is not None:
        p.add_argument("--out", metavar="DIR", help=out_help)
        p.add_argument("--quiet", action="store_true", help="no progress bar")


def add_scenario_commands(sub) -> None:
    p = sub.add_parser("run", help="run a scenario: results.csv, run.json, outputs.png, commands.png")
    _scenario_args(p, "output folder (default out/<scenario name>, with .<instance>-<FMU> per "
                      "--swap and .set-<digest> for --set values)")
    p.add_argument("--no-plots", action="store_true",
                   help="skip the figures (and remove an earlier run's from the folder)")
    p.add_argument("--strict", action="store_true",
                   help="refuse inputs that are neither connected, set nor driven")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("compare", help="run a scenario once per FMU of one instance, overlay figure")
    _scenario_args(p, "output folder (default out/<scenario name>_compare)")
    p.add_argument("--swap-each", required=True, metavar="INSTANCE=A.fmu,B.fmu",
                   help="the instance and the FMU files to run it from, one run each")
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser("export-ssp", help="write the scenario as an SSP 1.0 package")
    _scenario_args(p, None)
    p.add_argument("out", metavar="OUT.ssp")
    p.set_defaults(func=cmd_export_ssp)


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Shows every option's default (unless its help already does, or it has none)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if (action.option_strings and "default" not in text
                and not any(action.default is v for v in (None, False, True, argparse.SUPPRESS))):
            text += (" " if text else "") + "(default: %(default)s)"
        return text


def version() -> str:
    """The package version, with the commit when run from a git checkout."""
    import subprocess
    from pathlib import Path

    from . import __version__
    root = Path(__file__).resolve().parent.parent
    if (root / ".git").exists():
        try:
            res = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty",
                                  "--abbrev=12"], capture_output=True, text=True, timeout=5)
            if res.returncode == 0 and res.stdout.strip():
                return f"{__version__} (commit {res.stdout.strip()})"
        except (OSError, subprocess.SubprocessError):
            pass
    return __version__


class _Version(argparse.Action):
    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="print the version (and the git commit in a checkout) and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"cruisefmu {version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cruisefmu", description=DESCRIPTION,
                                     formatter_class=_Formatter)
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("trim", help="steady wings-level trim")
    _flight_args(p)
    p.set_defaults(func=cmd_trim)
    p = sub.add_parser("linearize", help="linear model and modes about a trim")
    _flight_args(p)
    p.set_defaults(func=cmd_linearize)
    p = sub.add_parser("table4", help="trim of both engines beside the paper's Table 4")
    p.set_defaults(func=cmd_table4)
    p = sub.add_parser("build", help="build the four FMUs")
    p.add_argument("--out", default="fmus", metavar="DIR", help="output folder (default fmus/)")
    p.set_defaults(func=cmd_build)
    p = sub.add_parser("design", help="design the cruise autopilot for an engine")
    p.add_argument("--engine", choices=("simple", "complex"), default="complex")
    p.add_argument("--engine-fmu", metavar="PATH.fmu", help="design against an engine FMU instead")
    p.add_argument("--speed", type=float, default=54.0, metavar="M_S")
    p.add_argument("--altitude", type=float, default=2438.0, metavar="M")
    p.add_argument("--out", required=True, metavar="DESIGN.toml")
    p.set_defaults(func=cmd_design)
    p = sub.add_parser("paper", help="the paper's three experiments with both engines, and a report")
    p.add_argument("--out", default="out/paper", metavar="DIR")
    p.add_argument("--fmus", default="fmus", metavar="DIR", help="folder of the built FMUs")
    p.add_argument("--scenarios", default="scenarios", metavar="DIR")
    p.add_argument("--designs", metavar="DIR",
                   help="folder of autopilot_<complex|simple>.toml to fly (default SCENARIOS/designs)")
    p.add_argument("--redesign", action="store_true",
                   help="design both autopilots afresh (a few minutes) instead of reading --designs;"
                        " the report says whether they equal the shipped ones")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_paper)
    add_scenario_commands(sub)
    p = sub.add_parser("sweep", help="many runs of a scenario on Dask: summary.csv and plots")
    p.add_argument("sweep", metavar="SWEEP.toml", help="sweep file (docs/sweeps.md)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler instead, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the scheduler and its first worker (default 10)")
    p.add_argument("--out", metavar="DIR", help="output folder (default out/sweeps/<name>)")
    p.add_argument("--retry-failed", action="store_true",
                   help="run the failed runs of an earlier sweep into the same folder again")
    p.add_argument("--allow-failures", action="store_true",
                   help="exit 0 even when runs failed or were terminated")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("env", help="settings that override the Python an FMU recorded at build "
                                   "time (not needed on the machine that built it)")
    p.set_defaults(func=cmd_env)
    p = sub.add_parser("inspect", help="list an FMU's variables: causality, variability, unit, "
                                       "start, description")
    p.add_argument("fmu", metavar="FMU", help="an FMI 2.0 .fmu file")
    p.add_argument("--json", action="store_true", help="print one JSON array")
    p.set_defaults(func=cmd_inspect)
    for p in sub.choices.values():
        p.formatter_class = _Formatter
        for action in p._actions:  # argparse writes no help line for an option without help
            if action.help is None and action.option_strings:
                action.help = "(default: %(default)s)" if not any(
                    action.default is v for v in (None, False, True)) else ""
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = args.func(args)
    except Exception as exc:
        if not isinstance(exc, _user_errors()):
            raise
        print(f"cruisefmu {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into e.g. head
        sys.stderr.close()
        return 0
    except OSError as exc:  # a file system failure while writing (disk full, removed folder)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"cruisefmu {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cruisefmu {args.command}: interrupted", file=sys.stderr)
        return 130
    return status or 0


if __name__ == "__main__":
    sys.exit(main())
