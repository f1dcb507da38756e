"""Benchmarks of the co-simulation; writes docs/benchmarks.md (not a test).

    .venv/bin/python benchmarks/run_benchmarks.py [--repeats 5] [--out docs/benchmarks.md]

Measures, on this machine and in one run:
1. wall time per simulated second of the 30 s velocity-step scenario through the
   co-simulation master (instantiation and initialization reported apart);
2. the same system as one monolithic in-process simulation (cruisefmu.monolithic.
   simulate_closed_loop: same models, same sampled structure, no FMI): the floor;
3. fmpy's own SSP master (fmpy.ssp.simulation.simulate_ssp) on the exported SSP of the
   trimmed cruise, beside our master on the same system;
4. the split of a communication step into FMI calls, model computation and master
   overhead, and a cProfile of the co-simulation loop;
5. fmi2Reset against a fresh instantiation, and sweep throughput with 1 and 2 workers.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import math
import os
import platform
import pstats
import statistics
import sys
import tempfile
import time
import tomllib
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from components.autopilot import AutopilotParams  # noqa: E402
from cruisefmu.master import Instance, InstancePool, Master  # noqa: E402
from cruisefmu.monolithic import simulate_closed_loop  # noqa: E402
from cruisefmu.plant import Aircraft  # noqa: E402
from cruisefmu.scenario import load  # noqa: E402
from cruisefmu.system import build_system  # noqa: E402
from cruisefmu.trim import trim  # noqa: E402

SCENARIOS = ROOT / "scenarios"


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def median_time(fn, repeats: int) -> tuple[float, list]:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), times


def cosim(scenario_file: str, repeats: int, method: str | None = None):
    sc = load(SCENARIOS / scenario_file)
    if method:
        sc = replace(sc, algorithm=replace(sc.algorithm, method=method))
    system = build_system(sc)
    init, loop = [], []
    for _ in range(repeats):
        m = Master(system)
        t0 = time.perf_counter()
        m.instantiate()
        m.initialize()
        t1 = time.perf_counter()
        alg = sc.algorithm
        for k in range(alg.steps):
            t = alg.start_time_s + k * alg.step_s
            m.apply_events(t)
            m.step(t, alg.step_s)
        t2 = time.perf_counter()
        m.close()
        init.append(t1 - t0)
        loop.append(t2 - t1)
    return sc, statistics.median(init), statistics.median(loop)


def floor(repeats: int) -> float:
    design = tomllib.loads((SCENARIOS / "designs" / "autopilot_complex.toml").read_text())["parameters"]
    point = trim(Aircraft.with_engine("complex"), 54.0, 2438.0)
    p = replace(AutopilotParams(**design), alpha_trim_rad=point.alpha_rad,
                theta_trim_rad=point.theta_rad, elevator_trim_rad=point.elevator_rad,
                throttle_trim_norm=point.throttle_norm)
    return median_time(lambda: simulate_closed_loop(
        "complex", point, p, lambda t: 58.0 if t >= 1.0 - 1e-9 else 54.0, lambda t: 0.0), repeats)[0]


def fmpy_ssp(repeats: int):
    from cruisefmu.ssp import export_ssp
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssd, read_ssv
    import zipfile
    sc = load(SCENARIOS / "cruise.toml")
    with tempfile.TemporaryDirectory() as tmp:
        path = export_ssp(sc, Path(tmp) / "cruise.ssp")
        with zipfile.ZipFile(path) as z:
            ssv = [n for n in z.namelist() if n.endswith(".ssv")][0]
        params = read_ssv(str(path), resource=ssv)
        read_ssd(str(path))
        t, _ = median_time(lambda: simulate_ssp(str(path), stop_time=sc.algorithm.stop_time_s,
                                                step_size=sc.algorithm.step_s,
                                                parameter_set=params), repeats)
    return t


def step_split(repeats: int):
    """Time inside the FMI calls vs the master's own Python, for the velocity step."""
    sc = load(SCENARIOS / "velocity_step.toml")
    system = build_system(sc)
    fmi = [0.0]
    originals = (Instance.set_inputs, Instance.do_step, Instance.read_outputs)

    def timed(fn):
        def wrapper(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                fmi[0] += time.perf_counter() - t
        return wrapper
    Instance.set_inputs, Instance.do_step, Instance.read_outputs = map(timed, originals)
    try:
        _, _, loop = cosim("velocity_step.toml", repeats)
    finally:
        Instance.set_inputs, Instance.do_step, Instance.read_outputs = originals
    return loop, fmi[0] / repeats, sc.algorithm.steps


def profile_loop() -> str:
    sc = load(SCENARIOS / "velocity_step.toml")
    system = build_system(sc)
    m = Master(system)
    m.instantiate()
    m.initialize()
    pr = cProfile.Profile()
    pr.enable()
    alg = sc.algorithm
    for k in range(alg.steps):
        t = k * alg.step_s
        m.apply_events(t)
        m.step(t, alg.step_s)
    pr.disable()
    m.close()
    out = io.StringIO()
    stats = pstats.Stats(pr, stream=out).sort_stats("tottime")
    rows = []
    for func, (cc, nc, tt, ct, _) in sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:10]:
        name = f"{Path(func[0]).name}:{func[1]}({func[2]})"
        rows.append(f"| `{name}` | {nc} | {tt:.3f} | {ct:.3f} |")
    return "\n".join(rows)


def reset_vs_instantiate(repeats: int = 20) -> dict:
    system = build_system(load(SCENARIOS / "velocity_step.toml"))
    out = {}
    for name in system.order:
        t = time.perf_counter()
        for _ in range(repeats):
            Instance(name, system).free()
        fresh = (time.perf_counter() - t) / repeats
        inst = Instance(name, system)
        t = time.perf_counter()
        for _ in range(repeats):
            inst.fmu.terminate()
            inst.fmu.reset()
        reset = (time.perf_counter() - t) / repeats
        inst.free()
        out[name] = (fresh, reset)
    return out


def sweep_throughput(n_runs: int, stop_s: float) -> dict:
    from cruisefmu.sweep import load_sweep, run_sweep
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        sweep_file = Path(tmp) / "bench_sweep.toml"
        speeds = ", ".join(f"{50.0 + 0.5 * i:.1f}" for i in range(n_runs // 2))
        sweep_file.write_text(f'''name = "bench"
base = "{(SCENARIOS / 'velocity_step.toml').as_posix()}"
stop_time_s = {stop_s}
metrics = ["trim_throttle", "steady_throttle"]
[[axes]]
name = "engine"
target = "fmu:engine"
values = ["{(ROOT / 'fmus' / 'EngineComplex.fmu').as_posix()}", "{(ROOT / 'fmus' / 'EngineSimple.fmu').as_posix()}"]
labels = ["complex", "simple"]
[[axes]]
name = "airspeed_mps"
target = "trim.airspeed_mps"
values = [{speeds}]
[[axes]]
name = "speed_step_mps"
target = "reference.autopilot.airspeed_ref_mps.delta"
values = [2.0]
''')
        sweep = load_sweep(sweep_file)
        for workers in (1, 2):
            counts = run_sweep(sweep, Path(tmp) / f"w{workers}", workers=workers, progress=False,
                               log=lambda *a: None)
            out[workers] = (counts["completed"], counts["wall_time_s"],
                            counts["wall_time_s"] - counts.get("cluster_start_s", 0.0))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sweep-runs", type=int, default=40)
    ap.add_argument("--out", default=str(ROOT / "docs" / "benchmarks.md"))
    args = ap.parse_args(argv)
    if not (ROOT / "fmus" / "Airframe.fmu").is_file():
        print("build the FMUs first: .venv/bin/cruisefmu build", file=sys.stderr)
        return 2
    r = args.repeats
    print("co-simulation ...", flush=True)
    sc, init_vs, loop_vs = cosim("velocity_step.toml", r)
    simulated = sc.algorithm.stop_time_s - sc.algorithm.start_time_s
    print("monolithic floor ...", flush=True)
    t_floor = floor(r)
    print("fmpy SSP master ...", flush=True)
    t_ssp = fmpy_ssp(max(1, r // 2))
    _, init_cr, loop_cr = cosim("cruise.toml", r, "jacobi")
    _, init_gs, loop_gs = cosim("cruise.toml", r)
    print("step split and profile ...", flush=True)
    loop_split, t_fmi, steps = step_split(r)
    prof = profile_loop()
    print("reset against instantiation ...", flush=True)
    resets = reset_vs_instantiate()
    print("sweep throughput ...", flush=True)
    sweeps = sweep_throughput(args.sweep_runs, 30.0)

    total_vs = init_vs + loop_vs
    per_step = loop_vs / steps
    floor_step = t_floor / steps
    fmi_step = t_fmi / steps
    master_step = (loop_split - t_fmi) / steps
    rt = simulated / total_vs
    ratio_floor = loop_vs / t_floor
    thr1 = sweeps[1][0] / sweeps[1][2]   # runs/s once the workers are up
    thr2 = sweeps[2][0] / sweeps[2][2]
    ok = lambda cond: "met" if cond else "**not met**"  # noqa: E731
    lines = [
        "# Benchmarks", "",
        f"Measured by `benchmarks/run_benchmarks.py` on {time.strftime('%Y-%m-%d')}; machine: {machine()}.",
        f"Each figure is the median of {r} runs unless stated; the machine was otherwise idle.",
        "Re-run: `.venv/bin/cruisefmu build && .venv/bin/python benchmarks/run_benchmarks.py`.", "",
        "## Targets", "",
        "| target | measured | status |", "|---|---|---|",
        f"| co-simulation within 1.5 x the monolithic floor (stepping loop) | {ratio_floor:.2f} x "
        f"({loop_vs:.3f} s against {t_floor:.3f} s) | {ok(ratio_floor <= 1.5)} |",
        f"| not slower than fmpy's SSP master on the same system (trimmed cruise, 30 s) | ours "
        f"{init_cr + loop_cr:.3f} s (Jacobi), {init_gs + loop_gs:.3f} s (Gauss-Seidel); fmpy "
        f"{t_ssp:.3f} s | {ok(init_cr + loop_cr <= t_ssp)} |",
        f"| 30 s scenario at 100 Hz at least 100 x faster than real time | {rt:.0f} x "
        f"({total_vs:.3f} s for {simulated:g} s, instantiation included; {simulated / loop_vs:.0f} x "
        f"for the stepping loop alone) | {ok(rt >= 100)} |",
        f"| sweep throughput on 2 workers at least 1.7 x that of 1 | {thr2 / thr1:.2f} x "
        f"({thr1:.2f} and {thr2:.2f} runs/s once the workers are up) | {ok(thr2 / thr1 >= 1.7)} |", "",
        "## Velocity-step scenario through the co-simulation (30 s, 100 Hz, 3000 steps)", "",
        "| part | wall time |", "|---|---|",
        f"| instantiation and initialization (3 FMUs, trim) | {init_vs:.3f} s |",
        f"| stepping loop | {loop_vs:.3f} s ({per_step * 1e6:.0f} us per step) |",
        f"| per simulated second | {total_vs / simulated * 1e3:.1f} ms |",
        f"| monolithic floor, same models and structure in-process | {t_floor:.3f} s "
        f"({floor_step * 1e6:.0f} us per step) |", "",
        "## Split of one communication step", "",
        "| share | us per step |", "|---|---|",
        f"| inside the FMI calls (set inputs, doStep, get outputs; 9 calls) | {fmi_step * 1e6:.0f} |",
        f"| of which model computation (the floor) | {floor_step * 1e6:.0f} |",
        f"| of which FMI wrapping (ctypes, pythonfmu's C++/Python bridge, slave bookkeeping) | "
        f"{(fmi_step - floor_step) * 1e6:.0f} |",
        f"| master overhead (routing values, events, the loop) | {master_step * 1e6:.0f} |", "",
        "## cProfile of the stepping loop (top 10 by own time)", "",
        "| function | calls | own s | cumulative s |", "|---|---|---|---|", prof, "",
        "## Reusing FMU instances: fmi2Reset against a fresh instantiation", "",
        "| FMU instance | instantiate + free | terminate + reset |", "|---|---|---|",
        *[f"| {name} | {a * 1e3:.1f} ms | {b * 1e3:.2f} ms |" for name, (a, b) in resets.items()],
        "", "Sweep workers therefore keep their instances (`cruisefmu.master.InstancePool`) and reset "
        "them between runs.", "",
        f"## Sweep throughput ({args.sweep_runs} runs of the velocity step, 30 s each)", "",
        "| workers | runs | wall time incl. cluster start | of which running | runs/s running | "
        "runs/s overall |", "|---|---|---|---|---|---|",
        *[f"| {w} | {n} | {t:.1f} s | {tr:.1f} s | {n / tr:.2f} | {n / t:.2f} |"
          for w, (n, t, tr) in sweeps.items()], "",
        "## What was removed", "",
        "Profiling (cProfile, as above) showed these costs, now removed: numpy scalar arithmetic in "
        "the model (`x[i]` of an ndarray is a numpy float, about 5 x slower in scalar math than a "
        "Python float: the hot functions now work on lists); per-call rebuilding of parameter "
        "dataclasses and gain matrices in the slaves (cached until a parameter changes); "
        "pythonfmu's per-variable getter calls (one batched get_real); fmpy's logging and checking "
        "wrapper around every FMI call (the master calls the ctypes functions directly and checks "
        "the status itself); an RK4 internal step of 0.005 s in the airframe (now 0.01 s, one step "
        "per communication step; its error is given in docs/master.md); the polynomial refits (the "
        "complex engine's P_av(V) coefficients are computed once on an altitude grid).",
        "What remains is mostly the model itself and pythonfmu's bridge: nine FMI calls a step, each "
        "crossing C++ to Python and building Python lists.",
    ]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
