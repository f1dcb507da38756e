"""``trim``, ``linearize`` and ``table4``: the flight model about a steady point."""

from __future__ import annotations

import argparse
import json
import math

from cruisefmu_components.ports import CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M


def _flight_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--engine", choices=("simple", "complex"), default="complex", help="the engine model"
    )
    p.add_argument(
        "--speed", type=float, default=CRUISE_AIRSPEED_MPS, metavar="M_S", help="true airspeed, m/s"
    )
    p.add_argument(
        "--altitude", type=float, default=CRUISE_ALTITUDE_M, metavar="M", help="altitude, m"
    )
    p.add_argument("--gamma", type=float, default=0.0, metavar="DEG", help="flight-path angle, deg")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _trim(args):
    from ..flight.plant import Aircraft
    from ..flight.trim import trim

    aircraft = Aircraft.with_engine(args.engine)
    return aircraft, trim(aircraft, args.speed, args.altitude, math.radians(args.gamma))


def trim_record(point) -> dict:
    return {
        "alpha_deg": math.degrees(point.alpha_rad),
        "theta_deg": math.degrees(point.theta_rad),
        "elevator_deg": math.degrees(point.elevator_rad),
        "throttle_norm": point.throttle_norm,
        "thrust_N": point.thrust_N,
        "residual": point.residual,
    }


def cmd_trim(args) -> None:
    _, point = _trim(args)
    rec = trim_record(point)
    if args.json:
        print(json.dumps(rec))
        return
    print(
        f"trim, {args.engine} engine, V = {args.speed:g} m/s, H = {args.altitude:g} m, "
        f"gamma = {args.gamma:g} deg"
    )
    for key, value in rec.items():
        print(f"  {key:<13} {value: .6g}")


def cmd_linearize(args) -> None:
    from ..flight.linearize import linearize, modes

    aircraft, point = _trim(args)
    model = linearize(aircraft, point)
    found = [m.as_dict() for m in modes(model)]
    if args.json:
        print(
            json.dumps(
                {
                    "A": model.A.tolist(),
                    "B": model.B.tolist(),
                    "C": model.C.tolist(),
                    "D": model.D.tolist(),
                    "state_names": list(model.state_names),
                    "input_names": list(model.input_names),
                    "output_names": list(model.output_names),
                    "modes": found,
                }
            )
        )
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
        print(
            f"{m['name']:<22}{eig:>24}{m['natural_frequency_radps']:>11.4f}{m['zeta']:>8.3f}"
            f"{period:>10}"
        )


def cmd_table4(args) -> None:
    """Trim of both engines at the cruise point beside the paper's Table 4."""
    from ..flight.plant import Aircraft
    from ..flight.trim import trim
    from ..studies.paper_data import TABLE4

    v, h = CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M
    print(f"Trim at V = {v:g} m/s, H = {h:g} m (paper Table 4 beside this model)")
    print(f"{'quantity':<16}{'paper':>10}{'simple':>10}{'complex':>10}")
    points = {e: trim(Aircraft.with_engine(e), v, h) for e in ("simple", "complex")}
    for label, key in (
        ("alpha deg", "alpha_deg"),
        ("theta deg", "theta_deg"),
        ("elevator deg", "elevator_deg"),
    ):
        vals = [trim_record(points[e])[key] for e in ("simple", "complex")]
        print(f"{label:<16}{TABLE4[key]:>10.3f}{vals[0]:>10.3f}{vals[1]:>10.3f}")
    print(
        f"{'throttle % simple':<16}{100 * TABLE4['throttle_norm']['simple']:>10.2f}"
        f"{100 * points['simple'].throttle_norm:>10.2f}{'':>10}"
    )
    print(
        f"{'throttle % cmplx':<16}{100 * TABLE4['throttle_norm']['complex']:>10.2f}"
        f"{'':>10}{100 * points['complex'].throttle_norm:>10.2f}"
    )


def add_commands(sub) -> None:
    p = sub.add_parser("trim", help="steady wings-level trim")
    _flight_args(p)
    p.set_defaults(func=cmd_trim)
    p = sub.add_parser("linearize", help="linear model and modes about a trim")
    _flight_args(p)
    p.set_defaults(func=cmd_linearize)
    p = sub.add_parser(
        "table4",
        help="trim of both engines beside the paper's Table 4",
        description="The trim at the cruise point (54 m/s, 2438 m) with the simple "
        "and the complex engine, beside the paper's Table 4: angle of "
        "attack, pitch angle, elevator and throttle.",
    )
    p.set_defaults(func=cmd_table4)
