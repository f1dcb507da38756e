"""``design``, ``paper`` and ``sweep``: the autopilot design and the studies built on it."""

from __future__ import annotations

import argparse
import math
import sys

from cruisefmu_components.ports import CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M

from ..errors import UserError
from .scenarios import fmu_dir_arg


def cmd_design(args) -> None:
    from ..flight.plant import Aircraft
    from ..output_paths import writable_file
    from ..studies.design.design_file import write_design
    from ..studies.design.optimizer import design

    writable_file(args.out, "--out")  # before the optimization, not after it
    if args.engine_fmu:
        from ..flight.fmu_engine import FmuEngine
        from ..fmu_build.folder import stand_in

        engine = FmuEngine(stand_in(args.engine_fmu))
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
    print(
        f"autopilot design for the {name} engine at {args.speed:g} m/s, {args.altitude:g} m "
        f"-> {args.out}"
    )
    print(
        f"  flight-path loop: gain margin {gm.gain_margin_dB:.1f} dB, "
        f"phase margin {gm.phase_margin_deg:.1f} deg"
    )
    print(
        f"  airspeed loop:    gain margin {sm.gain_margin_dB:.1f} dB, "
        f"phase margin {sm.phase_margin_deg:.1f} deg"
    )
    print(
        f"  gamma step: overshoot {100 * d.gamma_step.overshoot:.1f} percent, "
        f"settling {d.gamma_step.settling_time_s:.2f} s"
    )
    print(
        f"  speed step: overshoot {100 * d.speed_step.overshoot:.1f} percent, "
        f"settling {d.speed_step.settling_time_s:.2f} s"
    )
    vs = d.velocity_step
    print(
        f"  velocity step (+{d.criteria.velocity_step_mps:g} m/s, linear, throttle limited): "
        f"gamma {vs.gamma_min_deg:+.2f} .. "
        f"{vs.gamma_max_deg:+.2f} deg, altitude {vs.altitude_min_m:+.2f} .. "
        f"{vs.altitude_max_m:+.2f} m, "
        f"full throttle {vs.full_throttle_s:.2f} s"
    )
    print(
        f"  slowest closed-loop pole: {max(z.real for z in d.poles):.4f} 1/s;"
        f" constraints met: {d.optimizer['constraints_met']}"
        + (f" (unmet: {', '.join(d.optimizer['unmet'])})" if d.optimizer["unmet"] else "")
    )


def cmd_paper(args) -> None:
    from pathlib import Path

    from ..fmu_build.folder import default_folder
    from ..output_paths import writable_folder
    from ..studies.paper.study import run_study

    out = writable_folder(args.out, "--out")
    designs = None if args.redesign else Path(args.designs or Path(args.scenarios) / "designs")
    fmus = Path(args.fmu_dir) if args.fmu_dir else default_folder()
    metrics = run_study(
        out, fmus, Path(args.scenarios), designs_dir=designs, progress=not args.quiet
    )
    print(
        f"report: {out / 'report.md'} and {out / 'report.html'}; metrics: {out / 'metrics.json'} "
        f"({metrics['wall_time_s']:.0f} s)"
    )


def _seconds(option: str, value: float, low_ok: bool = False) -> None:
    if not (math.isfinite(value) and (value >= 0 if low_ok else value > 0)):
        raise UserError(
            f"{option} {value:g}: expected a number of seconds {'>= 0' if low_ok else '> 0'}"
        )


def cmd_sweep(args) -> int:
    from pathlib import Path

    from ..shipped import find
    from ..studies.sweep.executor import run_sweep
    from ..studies.sweep.security import cluster_security, open_network_warning
    from ..studies.sweep.spec import load_sweep

    if args.workers < 1:
        raise UserError(f"--workers {args.workers}: expected a whole number >= 1")
    if args.batch is not None and args.batch < 1:
        raise UserError(f"--batch {args.batch}: expected a whole number of cases per task >= 1")
    if args.crash_retries < 0:
        raise UserError(f"--crash-retries {args.crash_retries}: expected a whole number >= 0")
    _seconds("--connect-timeout", args.connect_timeout)
    _seconds("--reconnect-timeout", args.reconnect_timeout, low_ok=True)
    security = cluster_security(args.scheduler, args.tls_ca_file, args.tls_cert, args.tls_key)
    warning = open_network_warning(args.scheduler)
    if warning:
        print(f"cruisefmu sweep: {warning}", file=sys.stderr)
    sweep = load_sweep(find(args.sweep, "sweep").path, fmu_dir=args.fmu_dir)
    out = Path(args.out) if args.out else Path("out") / "sweeps" / sweep.name
    counts = run_sweep(
        sweep,
        out,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.quiet,
        retry_failed=args.retry_failed,
        connect_timeout_s=args.connect_timeout,
        security=security,
        batch=args.batch,
        crash_retries=args.crash_retries,
        reconnect_timeout_s=args.reconnect_timeout,
        on_note=lambda line: print(f"cruisefmu sweep: {line}", file=sys.stderr),
    )
    summary = out / "summary.csv"
    print(
        f"summary: {summary} ({counts['total']} runs: {counts['completed']} completed, "
        f"{counts['failed']} failed, {counts['crashed']} crashed, {counts['terminated']} "
        f"terminated; {counts['ran']} run now, {counts['skipped']} already done; "
        f"{counts['wall_time_s']:.1f} s)"
    )
    retried = counts["failed"] + counts["crashed"]
    if retried + counts["terminated"]:
        print(
            f"cruisefmu sweep: {counts['failed']} of {counts['total']} runs failed, "
            f"{counts['crashed']} crashed (killed their worker) and {counts['terminated']} "
            f"terminated (ground contact or another end set by an FMU); why is in the status "
            f"and message columns of {summary}"
            + ("; rerun the failed and crashed ones with --retry-failed" if retried else "")
            + ("" if args.allow_failures else " (exit 1; --allow-failures exits 0)"),
            file=sys.stderr,
        )
        return 0 if args.allow_failures else 1
    return 0


def add_design(sub) -> None:
    p = sub.add_parser("design", help="design the cruise autopilot for an engine")
    p.add_argument(
        "--engine",
        choices=("simple", "complex"),
        default="complex",
        help="the engine model to design with",
    )
    p.add_argument("--engine-fmu", metavar="PATH.fmu", help="design against an engine FMU instead")
    p.add_argument(
        "--speed",
        type=float,
        default=CRUISE_AIRSPEED_MPS,
        metavar="M_S",
        help="true airspeed of the design point, m/s",
    )
    p.add_argument(
        "--altitude",
        type=float,
        default=CRUISE_ALTITUDE_M,
        metavar="M",
        help="altitude of the design point, m",
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="DESIGN.toml",
        help="the design file to write: the Autopilot FMU's parameters (a scenario "
        "takes it as parameter_file) and how they were made",
    )
    p.set_defaults(func=cmd_design)


def add_paper(sub) -> None:
    p = sub.add_parser(
        "paper", help="the paper's three experiments with both engines, and a report"
    )
    p.add_argument(
        "--out",
        default="out/paper",
        metavar="DIR",
        help="folder of report.md, report.html, metrics.json, the figures and the runs",
    )
    fmu_dir_arg(
        p,
        "folder of the built FMUs (default: ./fmus where it holds the four, else "
        "the per-user cache, built on first use); --fmus is the old spelling",
    )
    p.add_argument("--fmus", dest="fmu_dir", metavar="DIR", help=argparse.SUPPRESS)
    p.add_argument(
        "--scenarios",
        default="scenarios",
        metavar="DIR",
        help="folder of the experiments' scenario files (velocity_step.toml, "
        "flight_path_step.toml, combined_step.toml); each file missing here is "
        "the shipped one",
    )
    p.add_argument(
        "--designs",
        metavar="DIR",
        help="folder of autopilot_<complex|simple>.toml to fly (default "
        "SCENARIOS/designs; a file missing there is the shipped one)",
    )
    p.add_argument(
        "--redesign",
        action="store_true",
        help="design both autopilots afresh (a few minutes) instead of reading --designs;"
        " the report says how they stand to the shipped ones",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_paper)


def add_sweep(sub) -> None:
    p = sub.add_parser("sweep", help="many runs of a scenario on Dask: summary.csv and plots")
    p.add_argument(
        "sweep",
        metavar="SWEEP.toml",
        help="sweep file (docs/sweeps.md), or the name of one in ./scenarios/sweeps or "
        "shipped (cruisefmu scenarios)",
    )
    fmu_dir_arg(p)
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="an existing Dask scheduler instead, e.g. tls://HOST:8786 (with the "
        "--tls options) or tcp://127.0.0.1:8786 (docs/security.md)",
    )
    p.add_argument(
        "--tls-ca-file",
        metavar="CA.pem",
        help="the CA that signed the cluster's certificates (tls:// only)",
    )
    p.add_argument("--tls-cert", metavar="CERT.pem", help="this client's certificate (tls:// only)")
    p.add_argument(
        "--tls-key",
        metavar="KEY.pem",
        help="this client's private key (tls:// only; default: in --tls-cert); "
        "without the --tls options, Dask's distributed.comm.tls configuration",
    )
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to wait for the scheduler's answer (the whole handshake) "
        "and for its first worker (default 10)",
    )
    p.add_argument(
        "--reconnect-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to wait for a scheduler whose connection broke, or for a "
        "worker when the cluster has none left, before giving up with the "
        "rows kept (default 10; 0: give up at once)",
    )
    p.add_argument(
        "--crash-retries",
        type=int,
        default=2,
        metavar="N",
        help="workers more a run that kills its worker is tried on (Dask's "
        "allowed-failures, for this sweep; default 2) before it runs alone "
        "in a child process and is recorded crashed if it crashes there too",
    )
    p.add_argument("--out", metavar="DIR", help="output folder (default out/sweeps/<name>)")
    p.add_argument(
        "--batch",
        type=int,
        metavar="N",
        help="cases per Dask task (default: chosen from the first runs' time so the "
        "scheduler's cost per task stays small, docs/sweeps.md)",
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="run the failed and crashed runs of an earlier sweep into the same folder again",
    )
    p.add_argument(
        "--allow-failures",
        action="store_true",
        help="exit 0 even when runs failed, crashed or were terminated",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
