"""Accuracy of the co-simulation against its cost; writes its sections of docs/master.md
and docs/benchmarks.md and the figure benchmarks/accuracy.png (not a test;
tests/test_accuracy_doc.py checks the numbers of the sections).

    .venv/bin/cruisefmu build && .venv/bin/python benchmarks/accuracy.py [--rounds 3]

1. docs/master.md, "Communication step of the shipped scenarios": the closed-loop velocity
   step (10 s, its shipped design) through the master with Gauss-Seidel at h = 0.04 ..
   0.0025 s against the same run at 0.0005 s (``cruisefmu.studies.convergence.closed_loop``).
2. docs/benchmarks.md, "Accuracy against cost": the velocity step and the combined step
   (10 s) against the closed loop as one system (``cruisefmu.studies.accuracy.Reference``:
   RK4 at 0.0005 s), for Gauss-Seidel and Jacobi at 0.04 .. 0.0025 s with constant, linear
   and quadratic extrapolation, the adaptive step at rtol 1e-2 .. 1e-6, and OSP libcosim's
   fixed-step and ECCO algorithms on the same FMU files (``libcosim_run.py``): the largest
   error of each signal at the samples of each run and its wall time (from the FMU files to
   the samples in memory). The runs of a round alternate; the wall times are medians over
   ``--rounds`` rounds; the errors do not depend on the machine (a round that gives other
   errors stops the script).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from bench_env import fmus_missing, load_average, machine, rounds_of  # noqa: E402

from cruisefmu.api import load_scenario  # noqa: E402
from cruisefmu.cosim.records import parse_port  # noqa: E402
from cruisefmu.studies.accuracy import SIGNALS, Reference, e3, run, table_head, table_row  # noqa: E402
from cruisefmu.studies.convergence import closed_loop, closed_loop_markdown  # noqa: E402
from cruisefmu.studies.docs_sections import write_section  # noqa: E402

DOC = ROOT / "docs" / "master.md"
SECTION = "accuracy-closed-loop"
BENCHMARKS = ROOT / "docs" / "benchmarks.md"
COST_SECTION = "accuracy-cost"
FIGURE = Path(__file__).with_name("accuracy.png")
SCENARIO = ROOT / "scenarios" / "velocity_step.toml"
SCENARIOS = {"velocity step": ROOT / "scenarios" / "velocity_step.toml",
             "combined step": ROOT / "scenarios" / "combined_step.toml"}
STEPS = (0.04, 0.02, 0.01, 0.005, 0.0025)
RTOLS = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
ECCO_TOLERANCES = (1e-1, 1e-2, 1e-3)
ECCO_MAX_STEP_S = 0.01
REFERENCE_STEP_S = 0.0005
DURATION_S = 10.0
BASELINE = ("Gauss-Seidel, constant", "0.01")
V, GAMMA = "airframe.airspeed_mps", "airframe.flight_path_rad"


@dataclass(frozen=True)
class Method:
    """One run of the comparison: its family (a curve of the figure), its parameter (the
    step or the tolerance) and how to run it."""
    family: str
    parameter: str
    kind: str            # "cruisefmu", "libcosim", "ecco"
    method: str = ""
    options: dict = field(default_factory=dict)
    step_s: float | None = None
    tolerance: float | None = None


def methods() -> list:
    found = []
    for name, label in (("gauss-seidel", "Gauss-Seidel"), ("jacobi", "Jacobi")):
        for extrapolation in ("constant", "linear", "quadratic"):
            found += [Method(f"{label}, {extrapolation}", f"{h:g}", "cruisefmu", name,
                             {"extrapolation": extrapolation}, h) for h in STEPS]
    found += [Method("adaptive", f"rtol {r:g}", "cruisefmu", "adaptive", {"rtol": r})
              for r in RTOLS]
    found += [Method("libcosim, fixed step", f"{h:g}", "libcosim", step_s=h) for h in STEPS]
    found += [Method("libcosim, ECCO", f"tol {t:g}", "ecco", tolerance=t)
              for t in ECCO_TOLERANCES]
    return found


def ecco_params(tolerance: float):
    from libcosimpy.CosimAlgorithm import EccoParams
    return EccoParams(safety_factor=0.8, step_size=ECCO_MAX_STEP_S, min_step_size=1e-4,
                      max_step_size=ECCO_MAX_STEP_S, min_change_rate=0.2, max_change_rate=1.5,
                      abs_tolerance=tolerance, rel_tolerance=tolerance, p_gain=0.2, i_gain=0.15)


def measure(m: Method, sc, reference: Reference, libcosim) -> tuple:
    """(errors {port: error in the reported unit}, steps, wall time s) of one run."""
    if m.kind == "cruisefmu":
        result, wall = run(sc, m.method, m.options, m.step_s, DURATION_S)
        return reference.errors(result), result.algorithm_report["steps"], wall
    samples = libcosim.run(step_s=m.step_s) if m.kind == "libcosim" else \
        libcosim.run(ecco=ecco_params(m.tolerance))
    # a reference step applied late (ECCO's step ended after its time): the reference moved
    # by as much, exact for a system at rest before it (the trim)
    shift = samples.applied_s[0] - 1.0
    t = np.array(samples.time_s)
    errors = {}
    for port, values in samples.values.items():
        name, _, _, factor = SIGNALS[str(port)]
        expected = np.interp(t - shift, reference.data["time_s"], reference.data[name])
        errors[str(port)] = float(np.max(np.abs(np.array(values) - expected))) * factor
    return errors, len(t), samples.wall_time_s


def best_within(points, wall_s: float, port: str):
    """The least error of ``port`` among the runs that take at most ``wall_s``."""
    return min((p["errors"][port] for p in points if p["wall"] <= wall_s), default=None)


def cheapest_reaching(points, errors: dict):
    """The least wall time among the runs whose V and gamma errors are within ``errors``."""
    return min((p["wall"] for p in points if p["errors"][V] <= errors[V]
                and p["errors"][GAMMA] <= errors[GAMMA]), default=None)


def targets(name: str, rows: list) -> list:
    """The issue's targets on one scenario, from the runs: at the baseline's wall time, the
    least error of each family; at its error, the least wall time; ECCO against adaptive."""
    base = next(r for r in rows if (r["family"], r["parameter"]) == BASELINE)
    families = {}
    for r in rows:
        families.setdefault(r["family"], []).append(r)
    lines = [f"**{name}** (Gauss-Seidel at 0.01 s: {e3(base['errors'][V])} m/s, "
             f"{e3(base['errors'][GAMMA])} deg, {base['wall']:.2f} s):", ""]
    better, cheaper = [], []
    for family, points in families.items():
        if family == BASELINE[0]:
            continue
        v, g = (best_within(points, base["wall"], p) for p in (V, GAMMA))
        if v is not None:
            better.append((min(base["errors"][V] / v, base["errors"][GAMMA] / g), family, v, g))
        w = cheapest_reaching(points, base["errors"])
        if w is not None:
            cheaper.append((base["wall"] / w, family, w))
    better.sort(reverse=True)
    cheaper.sort(reverse=True)
    shown = [b for k, b in enumerate(better) if k < 4 or b[1] == "adaptive"]
    met = better and better[0][0] >= 10.0
    lines.append(f"- 10 x less error in V and γ at its wall time: **{'met' if met else 'not met'}"
                 "**; the least error within it (the best four, and the adaptive step): "
                 + "; ".join(f"{family} {base['errors'][V] / v:.3g} x and "
                             f"{base['errors'][GAMMA] / g:.3g} x less"
                             for _, family, v, g in shown) + ".")
    if not met:  # what the same step gives, and at what cost
        same = [r for r in rows if r["parameter"] == BASELINE[1] and r["family"] != BASELINE[0]
                and not r["family"].startswith("libcosim")]
        if same:
            b = max(same, key=lambda r: min(base["errors"][V] / r["errors"][V],
                                            base["errors"][GAMMA] / r["errors"][GAMMA]))
            ratio_v = base["errors"][V] / b["errors"][V]
            ratio_g = base["errors"][GAMMA] / b["errors"][GAMMA]
            text = (f"  At the same step of {BASELINE[1]} s, {b['family']} has {ratio_v:.3g} x "
                    f"and {ratio_g:.3g} x less error for {b['wall'] / base['wall']:.2f} x the "
                    "wall time")
            if min(ratio_v, ratio_g) >= 10.0 and b["wall"] > base["wall"]:
                text += (": what extrapolation adds per step (the history of the outputs, the "
                         "polynomials, the derivatives, one more fmi2SetReal per member) is paid "
                         "at every step, and within the baseline's wall time only a coarser step "
                         "fits, where the error grows again with the step.")
            else:
                text += ": less than 10 x even at the same step."
            lines.append(text)
    shown = [c for k, c in enumerate(cheaper) if k < 4 or c[1] == "adaptive"]
    met = cheaper and cheaper[0][0] >= 3.0
    lines.append(f"- 3 x less wall time at its error in V and γ: **{'met' if met else 'not met'}"
                 "**; the least wall time reaching it: " + "; ".join(
                     f"{family} {ratio:.2f} x less ({w:.2f} s)" for ratio, family, w in shown) + ".")
    cheapest = min(rows, key=lambda r: r["wall"])
    lines.append(f"- the cheapest run of all, {cheapest['family']} at {cheapest['parameter']} "
                 f"({cheapest['wall']:.2f} s), takes {base['wall'] / cheapest['wall']:.2f} x less "
                 "than Gauss-Seidel at 0.01 s whatever its error: what no communication step "
                 "removes (loading and initializing the FMUs, the trim, and the FMUs' own "
                 "integration, the Airframe's RK4 at its internal step of 0.01 s) bounds the "
                 "gain in wall time.")
    adaptive, ecco = families.get("adaptive", []), families.get("libcosim, ECCO", [])
    ahead, met = [], True
    for e in ecco:
        v, g = (best_within(adaptive, e["wall"], p) for p in (V, GAMMA))
        met = met and v is not None and v < e["errors"][V] and g < e["errors"][GAMMA]
        ahead.append(f"{e['parameter']} ({e['wall']:.2f} s): {e['errors'][V] / v:.3g} x less in V, "
                     f"{e['errors'][GAMMA] / g:.3g} x in γ" if v is not None else
                     f"{e['parameter']}: faster than any adaptive run")
    lines.append(f"- the adaptive step ahead of ECCO at equal wall time: **{'met' if met else 'not met'}"
                 "**; the adaptive step's least error within each ECCO run's wall time: "
                 + "; ".join(ahead) + ".")
    return lines + [""]


def figure(results: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(results), 2, figsize=(12, 5 * len(results)), squeeze=False)
    for row, (name, rows) in zip(axes, results.items()):
        for ax, port in zip(row, (V, GAMMA)):
            families = {}
            for r in rows:
                families.setdefault(r["family"], []).append(r)
            for family, points in families.items():
                points = sorted(points, key=lambda p: p["wall"])
                style = "-o" if family.startswith(("adaptive", "libcosim")) else "--."
                ax.loglog([p["wall"] for p in points], [p["errors"][port] for p in points],
                          style, label=family)
            base = next(r for r in rows if (r["family"], r["parameter"]) == BASELINE)
            ax.loglog([base["wall"]], [base["errors"][port]], "k*", markersize=14,
                      label="Gauss-Seidel at 0.01 s")
            _, label, unit, _ = SIGNALS[port]
            ax.set_title(f"{name}: {label}")
            ax.set_xlabel("wall time (s, median)")
            ax.set_ylabel(f"largest error in {label} ({unit}) against the one system")
            ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def cost_section(rounds: int) -> str:
    from libcosim_run import LibcosimRun
    from importlib.metadata import version
    before = load_average()
    all_methods = methods()
    results = {}
    for name, path in SCENARIOS.items():
        sc = load_scenario(path).with_stop_time(DURATION_S)
        reference = Reference.of(sc, DURATION_S, REFERENCE_STEP_S)
        libcosim = LibcosimRun(sc, [parse_port(p, "accuracy") for p in SIGNALS])
        for m in (all_methods[0], next(m for m in all_methods if m.kind == "libcosim")):
            measure(m, sc, reference, libcosim)   # warm: the FMU files read, caches filled
        walls = [[] for _ in all_methods]
        found = [None] * len(all_methods)
        for k in range(rounds):
            for i, m in enumerate(all_methods):
                errors, steps, wall = measure(m, sc, reference, libcosim)
                if found[i] is not None and found[i][0] != errors:
                    raise SystemExit(f"{name}, {m.family} {m.parameter}: other errors in round "
                                     f"{k + 1} than in round 1")
                found[i] = (errors, steps)
                walls[i].append(wall)
            print(f"{name}: round {k + 1} of {rounds}", file=sys.stderr)
        results[name] = [{"family": m.family, "parameter": m.parameter, "errors": found[i][0],
                          "steps": found[i][1], "wall": statistics.median(walls[i])}
                         for i, m in enumerate(all_methods)]
    figure(results, FIGURE)
    text = [f"Measured by `benchmarks/accuracy.py` on {time.strftime('%Y-%m-%d')}; machine: "
            f"{machine()}; load average {before} before and {load_average()} after (the 2 "
            f"cores are shared: every run of a round in turn, {rounds} rounds, the wall times "
            "are medians; the errors do not depend on the machine). libcosimpy "
            f"{version('libcosimpy')}. Re-run: `.venv/bin/python benchmarks/accuracy.py`.", "",
            f"Each scenario for {DURATION_S:g} s from the FMU files to the samples in memory; the "
            "error of a signal is its largest difference, at the run's samples, from the closed "
            "loop as one continuous system (`cruisefmu.studies.reference`: "
            f"`cruisefmu.flight.continuous`, RK4 at {REFERENCE_STEP_S:g} s with its events "
            "located). Gauss-Seidel and Jacobi sample at their step, the "
            "adaptive step on the 0.01 s grid of the scenario (interpolated), libcosim at its "
            f"steps; ECCO (at most {ECCO_MAX_STEP_S:g} s, change rate 0.2 .. 1.5, PI gains 0.2 "
            "and 0.15, relative and absolute tolerance `tol`, a power bond thrust x airspeed "
            "between the engine and the airframe) is compared with the reference moved by as "
            "late as it applied the reference step (it cannot stop at 1 s).", "",
            "![accuracy against cost](../benchmarks/accuracy.png)", "", "Targets (issue 30):", ""]
    for name, rows in results.items():
        text += targets(name, rows)
    for name, rows in results.items():
        text += [f"**{name}**:", "", *table_head(),
                 *(table_row(r["family"], r["parameter"], r["steps"], r["errors"], r["wall"])
                   for r in rows), ""]
    return "\n".join(text)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--out", type=Path, default=DOC)
    p.add_argument("--benchmarks", type=Path, default=BENCHMARKS)
    p.add_argument("--only", choices=("closed-loop", "cost"), help="write one section only")
    args = p.parse_args(argv)
    if fmus_missing():
        raise SystemExit(1)
    if args.only != "cost":
        write_section(args.out, SECTION, closed_loop_section(args.rounds))
        print(f"wrote the section {SECTION} of {args.out}")
    if args.only != "closed-loop":
        write_section(args.benchmarks, COST_SECTION, cost_section(args.rounds))
        print(f"wrote the section {COST_SECTION} of {args.benchmarks} and {FIGURE}")


def closed_loop_section(rounds: int) -> str:
    before = load_average()
    sc = load_scenario(SCENARIO)
    found = rounds_of(rounds, lambda: closed_loop(sc, STEPS, REFERENCE_STEP_S, DURATION_S)[0])
    walls = {h: statistics.median(r[i].wall_time_s for r in found) for i, h in enumerate(STEPS)}
    return "\n".join([
        f"Measured by `benchmarks/accuracy.py` on {time.strftime('%Y-%m-%d')}; machine: "
        f"{machine()}; load average {before} before and {load_average()} after (the wall "
        f"times are medians of {rounds} rounds; the errors do not depend on the machine). "
        "Re-run: `.venv/bin/python benchmarks/accuracy.py`.", "",
        closed_loop_markdown(found[0], REFERENCE_STEP_S, DURATION_S, walls)])


if __name__ == "__main__":
    main()
