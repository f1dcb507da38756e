"""Command line: ``cruisefmu trim|linearize|...``. Bad input exits 2 with one line."""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from components.atmosphere import AtmosphereRangeError
from components.engines import EngineInputError

from .errors import UserError

USER_ERRORS = (UserError, AtmosphereRangeError, EngineInputError)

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
    from .plant import Aircraft
    from .trim import trim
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
    from .linearize import linearize, modes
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
    from .plant import Aircraft
    from .trim import trim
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
    for path in build(args.out):
        print(path)


def cmd_env(args) -> None:
    from .hostenv import shell_lines
    print("# settings for a C/C++ FMI host loading the cruisefmu FMUs (see README)")
    print("\n".join(shell_lines()))


def cmd_design(args) -> None:
    from .design import design, write_design
    from .plant import Aircraft
    if args.engine_fmu:
        from .fmu_engine import FmuEngine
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
    print(f"  slowest closed-loop pole: {max(z.real for z in d.poles):.4f} 1/s;"
          f" constraints met: {d.optimizer['constraints_met']}")


def cmd_paper(args) -> None:
    from pathlib import Path
    from .paper import run_study
    out = Path(args.out)
    metrics = run_study(out, Path(args.fmus), Path(args.scenarios))
    print(f"report: {out / 'report.md'} and {out / 'report.html'}; metrics: {out / 'metrics.json'} "
          f"({metrics['wall_time_s']:.0f} s)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cruisefmu", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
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
    p.set_defaults(func=cmd_paper)
    p = sub.add_parser("env", help="environment a non-Python FMI host needs for the FMUs")
    p.set_defaults(func=cmd_env)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except USER_ERRORS as exc:
        print(f"cruisefmu {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cruisefmu {args.command}: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
