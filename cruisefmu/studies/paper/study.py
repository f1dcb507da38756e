"""The paper's study end to end (``cruisefmu paper``).

1. calibrates the complex engine to Table 4 (``studies.calibration``);
2. designs the autopilot with each engine model (two processes), or reads the
   designs of ``designs_dir`` (a file missing there: the shipped one);
3. flies the paper's three experiments with every design x engine pair: the
   simple engine, the decoded complex engine and the calibrated complex engine
   (the same FMU with ``power_available_scale`` set);
4. runs the candidate readings of experiment 1's "the simple model does not
   attain the speed (32 percent)";
5. writes DIR/report.md, a self-contained DIR/report.html, DIR/metrics.json and
   the figures, PNG and SVG (``report``).

Progress goes to stderr: one line per stage, a bar over the runs (on a terminal; in a
log, one line per 10 % of the runs).
"""

from __future__ import annotations

import json
import math
import multiprocessing
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from cruisefmu_components.autopilot import AutopilotParams
from cruisefmu_components.engines import make_engine

from ...cosim.observers import ProgressLine
from ...cosim.records import Port
from ...cosim.run_folder import run_into
from ...cosim.scenario_file import load
from ...cosim.system import build_system
from ...errors import UserError
from ...flight import INITIALIZERS
from ...flight.linearize import linearize
from ...flight.plant import Aircraft
from ...flight.trim import trim
from ...provenance import REPOSITORY_ROOT, commit, sha256_of, utc_now
from ...shipped import find
from ...shipped import root as shipped_root
from ...version import __version__
from .. import experiments as ex
from ..calibration import Calibration, calibrate
from ..design.design_file import (
    SHIPPED_DESIGNS,
    compare_designs,
    comparison_text,
    design_record,
    file_name,
    read_design_record,
    read_parameters,
    write_design,
)
from ..design.loop import LoopAnalysis
from ..design.optimizer import Criteria, design
from ..design.tuning import longitudinal_measured
from ..paper_data import CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M, DESIGNS, ENGINE_FMUS, FLOWN
from .report import write_report


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _with_design(sc, design_file: Path):
    for name, value in read_parameters(design_file).items():
        sc = sc.with_parameter(Port("autopilot", name), value)
    return sc


def _design_pool():
    """A pool of one "spawn" process per design whose processes ignore SIGINT: a terminal's
    Ctrl-C reaches the whole process group, and it is this process's to act on (leaving the
    pool terminates them at once). They inherit the ignored signal from their start on (a
    handler set later would leave their start-up open to it), so SIGINT is ignored here while
    they are made, a few milliseconds."""
    import signal

    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return multiprocessing.get_context("spawn").Pool(len(DESIGNS))
    finally:
        signal.signal(signal.SIGINT, previous)


def _design_for(engine: str):
    return design(Aircraft.with_engine(engine), engine, criteria=Criteria.for_engine(engine))


def _engine_settings(flown: str, calibration: Calibration) -> tuple[str, dict]:
    if flown == "complex_calibrated":
        return ENGINE_FMUS["complex"], {calibration.parameter: calibration.value}
    return ENGINE_FMUS[flown], {}


def _designs(out_dir: Path, designs_dir: Path | None, log) -> dict:
    """{engine: {"file", "record", "source", "shipped", "shipped_comparison",
    "shipped_matches"}}: designed here, and then compared with the shipped design, or read
    from ``designs_dir`` (``source`` "read": nothing to compare, the report says where from)."""
    designs: dict[str, dict[str, Any]] = {}
    if designs_dir is None:
        # independent: one process each ("spawn": no state of this process, e.g. a
        # loaded FMU, is copied into the children); each reports on stderr
        log(
            f"designing the autopilot with the {' and '.join(DESIGNS)} engine models "
            "(two processes)"
        )
        # the children leave Ctrl-C to this process, which ends them (Pool's exit) at once
        with _design_pool() as pool:
            done = dict(zip(DESIGNS, pool.map(_design_for, DESIGNS), strict=True))
        for engine in DESIGNS:
            path = out_dir / "designs" / file_name(engine)
            write_design(done[engine], path)
            designs[engine] = {
                "file": path,
                "record": design_record(done[engine]),
                "source": "designed",
            }
    else:
        for engine in DESIGNS:
            path = find(Path(designs_dir) / file_name(engine), "design").path
            if not path.is_file():
                raise UserError(
                    f"{path}: no design file for the {engine} engine "
                    f"(write it with: cruisefmu design --engine {engine} --out {path})"
                )
            designs[engine] = {"file": path, "record": read_design_record(path), "source": "read"}
    for engine, d in designs.items():
        shipped = SHIPPED_DESIGNS / file_name(engine)
        d["shipped"] = str(shipped.relative_to(shipped_root())) if shipped.is_file() else None
        compared = d["source"] == "designed" and shipped.is_file()  # a file read is the file
        c = d["shipped_comparison"] = (
            compare_designs(read_design_record(d["file"]), read_design_record(shipped))
            if compared
            else None
        )
        d["shipped_matches"] = None if c is None else c["same"]
        m = d["record"]["gamma_loop_margins"]
        where = (
            f"read from {_shown(d['file'])}"
            if d["source"] == "read"
            else f"shipped {d['shipped']} {comparison_text(c)}"
            if c is not None
            else "no shipped design to compare"
        )
        log(
            f"design with the {engine} engine: flight-path loop {m['gain_margin_dB']:.1f} dB / "
            f"{m['phase_margin_deg']:.1f} deg; {where}"
        )
    return designs


def _shown(path: Path) -> str:
    """A path as the report shows it: relative to the repository when inside it."""
    try:
        return str(Path(path).resolve().relative_to(REPOSITORY_ROOT))
    except ValueError:
        return str(path)


def provenance(fmu_dir: Path) -> dict:
    """Date, version, commit (when in a git checkout) and the FMU files' SHA-256."""
    return {
        "date_utc": utc_now(),
        "version": __version__,
        "commit": commit(),
        "fmus": {p.name: sha256_of(p) for p in sorted(Path(fmu_dir).glob("*.fmu"))},
    }


def run_study(
    out_dir: Path,
    fmu_dir: Path,
    scenarios_dir: Path,
    stop_time_s: float | None = None,
    log=_stderr,
    designs_dir: Path | None = None,
    progress: bool = True,
) -> dict:
    """The whole study into out_dir; returns the metrics (also in metrics.json)."""
    out_dir, fmu_dir = Path(out_dir), Path(fmu_dir)
    missing = [
        n
        for n in (*ENGINE_FMUS.values(), "Airframe.fmu", "Autopilot.fmu")
        if not (fmu_dir / n).is_file()
    ]
    if missing:
        raise UserError(f"{fmu_dir}: missing {', '.join(missing)} (run 'cruisefmu build' first)")
    started = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    log("calibrating the complex engine to Table 4's trim throttle")
    calibration = calibrate("complex")
    log(
        f"  {calibration.parameter} = {calibration.value:.6f} "
        f"(trim throttle {100 * calibration.trim_throttle_norm:.3f} %)"
    )
    designs = _designs(out_dir, designs_dir, log)

    jobs = [
        (exp, designed, flown) for exp in ex.EXPERIMENTS for designed in DESIGNS for flown in FLOWN
    ]
    extra = list(ex.READINGS)
    log(
        f"flying {len(jobs)} runs (3 experiments x {len(DESIGNS)} designs x {len(FLOWN)} engines) "
        f"and {len(extra)} readings of experiment 1"
    )
    bar = None
    if progress:
        bar = ProgressLine(len(jobs) + len(extra), "paper runs", "run")
    bases = {}

    def base(exp):
        if exp.key not in bases:
            sc = load(find(ex.scenario_path(scenarios_dir, exp)).path, INITIALIZERS)
            if stop_time_s is not None:
                sc = sc.with_stop_time(stop_time_s)
            bases[exp.key] = sc.with_fmu("airframe", fmu_dir / "Airframe.fmu").with_fmu(
                "autopilot", fmu_dir / "Autopilot.fmu"
            )
        return bases[exp.key]

    def fly(exp, designed, fmu, settings, run_dir):
        sc = _with_design(base(exp).with_fmu("engine", fmu_dir / fmu), designs[designed]["file"])
        for name, value in settings.items():
            sc = sc.with_parameter(Port("engine", name), value)
        result = run_into(build_system(sc), run_dir, progress=False)
        if result.status != "completed":
            raise UserError(f"{run_dir.name}: {result.status}: {result.message}")
        if bar is not None:
            bar.update()
        return result

    runs = {}
    for exp, designed, flown in jobs:
        fmu, settings = _engine_settings(flown, calibration)
        run_dir = out_dir / "runs" / exp.key / f"design_{designed}__engine_{flown}"
        r = fly(exp, designed, fmu, settings, run_dir)
        runs[(exp.key, designed, flown)] = {
            "dir": run_dir,
            "results": r,
            "metrics": ex.run_metrics(r, exp),
        }
    velocity = next(e for e in ex.EXPERIMENTS if e.key == "velocity")
    readings = {}
    for reading in extra:
        if reading.key == "default":  # the matrix run
            readings[reading.key] = runs[("velocity", "complex", "simple")]["metrics"]
        elif reading.engine_parameters is None:  # in-process, linear plant
            readings[reading.key] = linear_reading(reading, designs["complex"]["file"], velocity)
        else:
            run_dir = out_dir / "runs" / "velocity_readings" / reading.key
            r = fly(velocity, "complex", ENGINE_FMUS["simple"], reading.engine_parameters, run_dir)
            readings[reading.key] = ex.run_metrics(r, velocity)
            runs[("velocity_reading", reading.key, "simple")] = {"dir": run_dir, "results": r}
        if (reading.key == "default" or reading.engine_parameters is None) and bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    metrics = _metrics(designs, runs, calibration, readings)
    metrics["provenance"] = provenance(fmu_dir)
    log("drawing the figures and writing the report")
    write_report(out_dir, metrics, runs, calibration)
    metrics["wall_time_s"] = time.perf_counter() - started
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2, default=str) + "\n")
    return metrics


def linear_reading(reading: ex.Reading, design_file: Path, exp: ex.Experiment) -> dict:
    """Experiment 1 on the simple engine's linear model, flown with a design file."""
    aircraft = Aircraft.with_engine("simple")
    point = trim(aircraft, CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M)
    A, B = longitudinal_measured(linearize(aircraft, point), point)
    p = replace(
        AutopilotParams(**read_parameters(design_file)),
        alpha_trim_rad=point.alpha_rad,
        theta_trim_rad=point.theta_rad,
        elevator_trim_rad=point.elevator_rad,
        throttle_trim_norm=point.throttle_norm,
    )
    if not reading.throttle_limited:
        p = replace(p, throttle_cmd_min_norm=-math.inf, throttle_cmd_max_norm=math.inf)
    v = LoopAnalysis(A, B, p, point).velocity_step(exp.speed_step_mps, duration_s=29.0)
    return {
        "final_speed_error_mps": v.final_speed_error_mps,
        "final_speed_error_percent": 100 * v.final_speed_error_mps / exp.speed_step_mps,
        "time_at_full_throttle_s": v.full_throttle_s,
        "gamma_range_deg": [v.gamma_min_deg, v.gamma_max_deg],
        "peak_throttle_command": v.peak_throttle_command_unlimited,
    }


def trims(calibration: Calibration) -> dict:
    """Table 4: the trim of each engine (the calibrated complex one included)."""
    engines = {
        "simple": make_engine("simple"),
        "complex": make_engine("complex"),
        "complex_calibrated": make_engine("complex", **{calibration.parameter: calibration.value}),
    }
    out = {}
    for name, engine in engines.items():
        point = trim(Aircraft(engine), CRUISE_AIRSPEED_MPS, CRUISE_ALTITUDE_M)
        out[name] = {
            "alpha_deg": math.degrees(point.alpha_rad),
            "theta_deg": math.degrees(point.theta_rad),
            "elevator_deg": math.degrees(point.elevator_rad),
            "throttle_percent": 100 * point.throttle_norm,
            "thrust_N": point.thrust_N,
            "power_required_W": point.thrust_N * point.airspeed_mps,
            "power_available_W": engine.power_available_W(point.airspeed_mps, point.altitude_m),
        }
    return out


def _metrics(designs, runs, calibration: Calibration, readings: dict) -> dict:
    out = {
        "calibration": {
            "parameter": calibration.parameter,
            "value": calibration.value,
            "target_throttle_norm": calibration.target_throttle_norm,
            "trim_throttle_norm": calibration.trim_throttle_norm,
        },
        "table4": trims(calibration),
        "designs": {
            e: {
                **d["record"],
                "source": d["source"],
                "file": _shown(d["file"]),
                "shipped": d["shipped"],
                "shipped_matches": d["shipped_matches"],
                "shipped_comparison": d["shipped_comparison"],
            }
            for e, d in designs.items()
        },
        "experiments": {},
        "velocity_readings": readings,
    }
    for exp in ex.EXPERIMENTS:
        entry: dict[str, Any] = {"title": exp.title, "paper": exp.paper, "by_design": {}}
        for designed in DESIGNS:
            by_engine = {flown: runs[(exp.key, designed, flown)]["metrics"] for flown in FLOWN}
            entry["by_design"][designed] = {
                "engines": by_engine,
                "differences": {
                    c: ex.engine_differences(by_engine, c)
                    for c in ("complex", "complex_calibrated")
                },
            }
        out["experiments"][exp.key] = entry
    return out
