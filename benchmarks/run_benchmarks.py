"""Benchmarks of the co-simulation; writes docs/benchmarks.md (not a test).

    .venv/bin/python benchmarks/run_benchmarks.py [--repeats 7] [--sweep-runs 40]
        [--sweep-rounds 2] [--out docs/benchmarks.md]

Measures, on this machine and in one run:
1. the stepping loop of the 30 s velocity-step scenario through the co-simulation master,
   alternated with the same system as one monolithic in-process simulation
   (cruisefmu.flight.monolithic.simulate_closed_loop: same models, same sampled structure, no
   FMI): the floor; and the whole run as `cruisefmu run` does it, recording included;
2. the split of a communication step into model computation (the floor), slave
   bookkeeping (the slaves driven in-process), FMI calls (ctypes + pythonfmu's bridge,
   from a call that moves no variable) and master overhead; a cProfile of the loop;
3. fmi2Reset against a fresh instantiation; sweep throughput with 1 and 2 workers,
   alternated, beside this machine's own 2-process scaling on pure Python work.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import os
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
sys.path.insert(0, str(Path(__file__).parent))

from bench_env import fmus_missing, load_average, machine  # noqa: E402

from cruisefmu_components.autopilot import AutopilotParams  # noqa: E402
from cruisefmu.cosim.instance import Instance  # noqa: E402
from cruisefmu.cosim.master import Master  # noqa: E402
from cruisefmu.cosim.observers import CallbackObserver
from cruisefmu_components.engines import make_engine  # noqa: E402
from cruisefmu.flight.monolithic import simulate_closed_loop  # noqa: E402
from cruisefmu.flight.plant import Aircraft  # noqa: E402
from cruisefmu.api import load_scenario as load  # noqa: E402
from cruisefmu.cosim.system import build_system  # noqa: E402
from cruisefmu.flight.trim import trim  # noqa: E402

SCENARIOS = ROOT / "scenarios"


def median_time(fn, repeats: int) -> tuple[float, list]:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), times


def cosim_once(system) -> tuple[float, float]:
    """(instantiation + initialization, stepping loop) in seconds, no recording."""
    m = Master(system)
    t0 = time.perf_counter()
    m.instantiate()
    m.initialize()
    t1 = time.perf_counter()
    m.simulate_until(system.scenario.algorithm.stop_time_s)
    t2 = time.perf_counter()
    m.close()
    return t1 - t0, t2 - t1


def cosim(scenario_file: str, repeats: int, method: str | None = None):
    sc = load(SCENARIOS / scenario_file)
    if method:
        sc = replace(sc, algorithm=replace(sc.algorithm, method=method))
    system = build_system(sc)
    runs = [cosim_once(system) for _ in range(repeats)]
    return sc, statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)


def full_run(repeats: int) -> tuple[float, int]:
    """Master.run of the velocity step as `cruisefmu run` does it (instantiation, trim,
    stepping, every output of every instance recorded at every step), rows kept in memory."""
    system = build_system(load(SCENARIOS / "velocity_step.toml"))
    times = []
    for _ in range(repeats):
        rows = []
        state = Master(system).run([CallbackObserver(lambda t, values: rows.append((t, values)))])
        assert state.status == "completed", state.message
        times.append(state.wall_time_s)
    return statistics.median(times), len(rows[0][1])


def floor_case():
    """run(duration_s=30.0): the velocity step (54 -> 58 m/s at 1 s) with the shipped design,
    flown in-process by the monolithic floor; trim and engine are prepared once."""
    design = tomllib.loads((SCENARIOS / "designs" / "autopilot_complex.toml").read_text())["parameters"]
    point = trim(Aircraft.with_engine("complex"), 54.0, 2438.0)
    p = replace(AutopilotParams(**design), alpha_trim_rad=point.alpha_rad,
                theta_trim_rad=point.theta_rad, elevator_trim_rad=point.elevator_rad,
                throttle_trim_norm=point.throttle_norm)
    engine = make_engine("complex")
    return lambda duration_s=30.0: simulate_closed_loop(
        engine, point, p, lambda t: 58.0 if t >= 1.0 - 1e-9 else 54.0, lambda t: 0.0,
        duration_s=duration_s)


def cosim_against_floor(rounds: int):
    """Co-simulation loop and monolithic floor measured in alternation (the machine's speed
    drifts: each round's ratio compares runs made seconds apart)."""
    system = build_system(load(SCENARIOS / "velocity_step.toml"))
    run_floor = floor_case()
    loops, floors = [], []
    for _ in range(rounds):
        loops.append(cosim_once(system)[1])
        t = time.perf_counter()
        run_floor()
        floors.append(time.perf_counter() - t)
    ratios = [a / b for a, b in zip(loops, floors)]
    return loops, floors, ratios


def in_process_slaves(repeats: int) -> float:
    """The stepping loop with the same slave classes called as Python objects, no FMI:
    median seconds spent inside their set_real, do_step and get_real over 3000 steps
    (the driver's own routing is not counted)."""
    from cruisefmu_components.slaves.airframe import Airframe
    from cruisefmu_components.slaves.autopilot import Autopilot
    from cruisefmu_components.slaves.engine_complex import EngineComplex
    from cruisefmu.cosim.master import initial_values
    sc = load(SCENARIOS / "velocity_step.toml")
    system = build_system(sc)
    start, _ = initial_values(system)
    classes = {"airframe": Airframe, "engine": EngineComplex, "autopilot": Autopilot}
    alg = sc.algorithm
    read = {(src.instance, src.variable) for n in system.order for _, src in system.inputs_of[n]}
    times = []
    for _ in range(repeats):
        slaves, vr = {}, {}
        for name in system.order:
            s = classes[name](instance_name=name, resources=tempfile.gettempdir(), visible=False)
            s.setup_experiment(alg.start_time_s, None, None)  # the FMI 2.0 calling sequence
            s.enter_initialization_mode()
            vr[name] = {v.name: r for r, v in s.vars.items()}
            for var, value in system.parameters[name].items():
                s.set_real([vr[name][var]], [value])
            for port, value in start.items():
                if port.instance == name:
                    s.set_real([vr[name][port.variable]], [value])
            slaves[name] = s
        for s in slaves.values():
            s.exit_initialization_mode()
        plan = []
        for name in system.order:
            outs = [v for v in system.fmus[name].outputs() if (name, v) in read]
            plan.append((slaves[name], [vr[name][v] for v, _ in system.inputs_of[name]],
                         [(src.instance, src.variable) for _, src in system.inputs_of[name]],
                         name, outs, [vr[name][v] for v in outs]))
        values = {name: dict(zip(outs, s.get_real(ovr))) for s, _, _, name, outs, ovr in plan}
        (ref_port, events), = system.references.items()
        ref_slave, ref_vr = slaves[ref_port.instance], vr[ref_port.instance][ref_port.variable]
        inside, clock = 0.0, time.perf_counter
        for k in range(alg.steps):
            t = alg.start_time_s + k * alg.step_s
            if k == round(events[0].time_s / alg.step_s):
                ref_slave.set_real([ref_vr], [events[0].target(0.0)])
            for s, ivr, src, name, outs, ovr in plan:
                inputs = [values[i][v] for i, v in src]
                t0 = clock()
                s.set_real(ivr, inputs)
                s.do_step(t, alg.step_s)
                got = s.get_real(ovr)
                inside += clock() - t0
                values[name] = dict(zip(outs, got))
        times.append(inside)
    return statistics.median(times)


def bridge_cost(calls: int = 20000) -> tuple[float, float]:
    """(us per fmi2GetReal of no variable through FMI, us per the same get_real called in
    Python): the difference is the ctypes + pythonfmu C++ cost of one FMI call."""
    import ctypes
    from cruisefmu_components.slaves.engine_complex import EngineComplex
    system = build_system(load(SCENARIOS / "cruise.toml"))
    m = Master(system)
    m.instantiate()
    m.initialize()
    inst = m.instances["engine"]
    node = next(n for n in m.algorithm.coupling.nodes if n.member.name == "engine")
    none, buf = ctypes.c_size_t(0), node.outputs
    fmi = []
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(calls):
            inst.fast_get_real(inst.component, buf.vr, none, buf.value)
        fmi.append((time.perf_counter() - t) / calls)
    m.close()
    s = EngineComplex(instance_name="e", resources=tempfile.gettempdir(), visible=False)
    s.setup_experiment(0.0, None, None)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    py = []
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(calls):
            s.get_real([])
        py.append((time.perf_counter() - t) / calls)
    return statistics.median(fmi) * 1e6, statistics.median(py) * 1e6


def instructions_per_step(steps: tuple = (300, 600)) -> dict | None:
    """{'cosim': n, 'floor': n} instructions per step from callgrind (the difference of two
    run lengths), or None without valgrind."""
    import re
    import shutil
    import subprocess
    if shutil.which("valgrind") is None:
        return None
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    # four runs at once (about a minute each under valgrind, mostly the imports)
    procs = {(mode, n): subprocess.Popen(
        ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable,
         str(ROOT / "benchmarks" / "instructions.py"), mode, str(n)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        for mode in ("cosim", "floor") for n in steps}
    counts = {}
    for key, proc in procs.items():
        _, err = proc.communicate()
        found = re.search(r"Collected : (\d+)", err)
        if proc.returncode != 0 or not found:
            return None
        counts[key] = int(found.group(1))
    return {mode: (counts[(mode, steps[1])] - counts[(mode, steps[0])]) / (steps[1] - steps[0])
            for mode in ("cosim", "floor")}


def profile_loop() -> str:
    sc = load(SCENARIOS / "velocity_step.toml")
    system = build_system(sc)
    m = Master(system)
    m.instantiate()
    m.initialize()
    pr = cProfile.Profile()
    pr.enable()
    m.simulate_until(sc.algorithm.stop_time_s)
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
        inst, reset = Instance(name, system), 0.0
        for _ in range(repeats):  # an initialized instance, as a run leaves it to the pool
            inst.setup_experiment(0.0)
            inst.enter_initialization_mode()
            inst.exit_initialization_mode()
            t = time.perf_counter()
            if not inst.reset():  # fmi2Terminate + fmi2Reset, as InstancePool.release does
                raise SystemExit(f"{name}: fmi2Reset refused: {inst.last_message()}")
            reset += time.perf_counter() - t
        reset /= repeats
        inst.free()
        out[name] = (fresh, reset)
    return out


def _python_work(n: int = 3_000_000) -> float:
    t = time.perf_counter()
    s = 0.0
    for i in range(n):
        s += i * 0.5
    return time.perf_counter() - t


def machine_scaling(rounds: int = 3) -> list[float]:
    """Throughput of 2 processes against 1 on a pure-Python loop: what this machine's two
    cores give when both are busy (the ceiling for any 2-worker speed-up)."""
    import multiprocessing
    out = []
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        pool.map(_python_work, [10, 10])
        for _ in range(rounds):
            one = min(_python_work() for _ in range(2))
            t = time.perf_counter()
            pool.map(_python_work, [3_000_000] * 4)
            out.append((4 / (time.perf_counter() - t)) / (1 / one))
    return out


def sweep_throughput(n_runs: int, stop_s: float, rounds: int) -> dict:
    """runs/s with 1 and 2 workers, alternated over ``rounds``: {workers: [(runs, wall, running)]}."""
    from cruisefmu.studies.sweep.executor import run_sweep
    from cruisefmu.studies.sweep.spec import load_sweep
    out = {1: [], 2: []}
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
        for k in range(rounds):
            for workers in (1, 2):
                counts = run_sweep(sweep, Path(tmp) / f"r{k}w{workers}", workers=workers,
                                   progress=False)
                out[workers].append((counts["completed"], counts["wall_time_s"],
                                     counts["wall_time_s"] - counts.get("cluster_start_s", 0.0)))
    return out


def _spread(values, scale=1.0, fmt="{:.2f}") -> str:
    return f"{fmt.format(min(values) * scale)}..{fmt.format(max(values) * scale)}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--sweep-runs", type=int, default=40)
    ap.add_argument("--sweep-rounds", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "docs" / "benchmarks.md"))
    args = ap.parse_args(argv)
    if fmus_missing():
        return 2
    r = args.repeats
    load_before = load_average()
    print("co-simulation against the monolithic floor ...", flush=True)
    loops, floors, ratios = cosim_against_floor(r)
    sc, init_vs, _ = cosim("velocity_step.toml", 3)
    alg = sc.algorithm
    steps, simulated = alg.steps, alg.stop_time_s - alg.start_time_s
    print("full scenario runs ...", flush=True)
    t_full, n_recorded = full_run(r)
    print("split of a step ...", flush=True)
    t_slaves = in_process_slaves(max(3, r // 2))
    fmi_call_us, py_call_us = bridge_cost()
    prof = profile_loop()
    print("instruction counts (valgrind) ...", flush=True)
    instr = instructions_per_step()
    print("reset against instantiation ...", flush=True)
    resets = reset_vs_instantiate()
    print("sweep throughput ...", flush=True)
    scaling = machine_scaling()
    sweeps = sweep_throughput(args.sweep_runs, 30.0, args.sweep_rounds)

    loop_vs, t_floor, ratio = statistics.median(loops), statistics.median(floors), statistics.median(ratios)
    per_step, floor_step = loop_vs / steps, t_floor / steps
    slaves_step = t_slaves / steps
    bridge_step = 9 * (fmi_call_us - py_call_us) * 1e-6
    rt_full, rt_loop = simulated / t_full, simulated / loop_vs
    thr = {w: [n / tr for n, _, tr in v] for w, v in sweeps.items()}
    sweep_ratios = [b / a for a, b in zip(thr[1], thr[2])]
    sweep_ratio = statistics.median(sweep_ratios)
    ok = lambda cond: "met" if cond else "**not met**"  # noqa: E731
    us = lambda x: f"{x * 1e6:.0f}"  # noqa: E731
    lines = [
        "# Benchmarks", "",
        f"Measured by `benchmarks/run_benchmarks.py` on {time.strftime('%Y-%m-%d')}; machine: {machine()}; "
        f"load average (1/5/15 min) {load_before} at the start and {load_average()} at the end.",
        f"Co-simulation and floor are measured {r} times in alternation (the machine's speed drifts by "
        "up to 40 % within minutes: it is a shared 2-core virtual machine); figures are medians, "
        "ranges are min..max.",
        "Re-run: `.venv/bin/cruisefmu build && .venv/bin/python benchmarks/run_benchmarks.py`.", "",
        "## Targets", "",
        "| target | measured | status |", "|---|---|---|",
        f"| co-simulation within 1.5 x the monolithic floor (stepping loop) | {ratio:.2f} x "
        f"(rounds {_spread(ratios)}; {loop_vs:.3f} s against {t_floor:.3f} s) | {ok(ratio <= 1.5)} |",
        f"| 30 s scenario at 100 Hz at least 100 x faster than real time | {rt_full:.0f} x for the "
        f"whole run ({t_full:.3f} s: instantiation, trim, 3000 steps, {n_recorded} variables recorded "
        f"at every step); {rt_loop:.0f} x for the stepping loop alone | {ok(rt_full >= 100)} |",
        f"| sweep throughput on 2 workers at least 1.7 x that of 1 | {sweep_ratio:.2f} x (rounds "
        f"{_spread(sweep_ratios)}; this machine's own 2-process scaling on pure Python: "
        f"{_spread(scaling)}) | {ok(sweep_ratio >= 1.7)} |", "",
        "Beside the peers (OSP libcosim, fmpy's SSP master) on the same system: the section of "
        "`benchmarks/peers.py` below; start-up: that of `benchmarks/startup.py`; sweeps beyond two "
        "workers: that of `benchmarks/sweep_scaling.py`; the master's loop beside another commit's: "
        "that of `benchmarks/master_loop.py`; accuracy against cost: `benchmarks/accuracy.py`, its "
        "table in docs/master.md.", "",
        "## Velocity-step scenario through the co-simulation (30 s, 100 Hz, 3000 steps)", "",
        "| part | wall time |", "|---|---|",
        f"| instantiation and initialization (3 FMUs, trim) | {init_vs:.3f} s |",
        f"| stepping loop | {loop_vs:.3f} s ({us(per_step)} us per step; rounds {_spread(loops, 1e6 / steps, '{:.0f}')}) |",
        f"| whole run with every output recorded at every step (`Master.run`) | {t_full:.3f} s |",
        f"| monolithic floor, same models and structure in-process | {t_floor:.3f} s "
        f"({us(floor_step)} us per step; rounds {_spread(floors, 1e6 / steps, '{:.0f}')}) |", "",
        "## Split of one communication step", "",
        "Measured apart: the time inside the slaves' set_real, do_step and get_real when the same "
        "slave classes are driven as Python objects (no FMI); one fmi2GetReal of no variable "
        "through ctypes and pythonfmu against the same Python call; the master is the rest of "
        "the loop. The floor, for comparison, does the same model work with its own loop.", "",
        "| share of the co-simulation step | us per step |", "|---|---|",
        f"| inside the slaves: the model and its port handling (floor for the whole model: "
        f"{us(floor_step)} us) | {us(slaves_step)} |",
        f"| FMI calls: ctypes + cruisefmu's FMI runtime in C (cruisefmu/native) ({fmi_call_us:.2f} us per call against "
        f"{py_call_us:.2f} us in Python; 9 calls) | {us(bridge_step)} |",
        f"| master (routing values, events, the loop): the loop minus the above | "
        f"{us(per_step - slaves_step - bridge_step)} |",
        f"| the stepping loop | {us(per_step)} |", "",
        *([f"Counted in instructions (valgrind callgrind, `benchmarks/instructions.py`; independent "
           f"of the machine's load): co-simulation {instr['cosim'] / 1e3:.0f} k per step, floor "
           f"{instr['floor'] / 1e3:.0f} k per step, ratio {instr['cosim'] / instr['floor']:.2f}. The "
           "wall-time ratio is higher because the instructions of the FMI path (ctypes, libffi, three "
           "copies of the FMI runtime, the slaves) run at a lower rate per cycle than the "
           "compact loop of the floor.", ""] if instr else
          ["(valgrind not found: no instruction counts.)", ""]),
        "## cProfile of the stepping loop (top 10 by own time)", "",
        "| function | calls | own s | cumulative s |", "|---|---|---|---|", prof, "",
        "## Reusing FMU instances: fmi2Reset against a fresh instantiation", "",
        "| FMU instance | instantiate + free | terminate + reset |", "|---|---|---|",
        *[f"| {name} | {a * 1e3:.1f} ms | {b * 1e3:.2f} ms |" for name, (a, b) in resets.items()],
        "", "Sweep workers therefore keep their instances (`cruisefmu.cosim.instance.InstancePool`) and reset "
        "them between runs; each worker loads every FMU file of the sweep once when the cluster is "
        "up (`cruisefmu.studies.sweep.cases.warm_up`).", "",
        f"## Sweep throughput ({args.sweep_runs} runs of the velocity step, 30 s each; {args.sweep_rounds} rounds, 1 and 2 workers alternated)", "",
        "| workers | round | runs | wall time incl. cluster start and warm-up | of which running | runs/s running |",
        "|---|---|---|---|---|---|",
        *[f"| {w} | {k + 1} | {n} | {t:.1f} s | {tr:.1f} s | {n / tr:.2f} |"
          for w, v in sweeps.items() for k, (n, t, tr) in enumerate(v)], "",
        "## What was removed", "",
        "Profiling (cProfile, py-spy with native frames) showed these costs, now removed:",
        "- numpy scalars: `x[i]` of an ndarray is a numpy float, about 5 x slower in scalar math than "
        "a Python float. The trim returned numpy floats, which then ran through every later step "
        "(of the floor too: it halved when `TrimPoint` started holding Python floats). The airframe "
        "state, RK4 stages and compensator states are now lists of floats (`integrator.rk4_step_list`).",
        "- `min`/`max` builtins in the hot path (a call costs about 10 x a comparison on this "
        "interpreter): actuator rates, engine clamps;",
        "- fmpy's ctypes wrappers: the master calls the FMI functions as bare `PYFUNCTYPE` pointers "
        "with preallocated ctypes arguments (no argument conversion, no GIL release and re-take; "
        "about 0.7 us per call);",
        "- reading every output after every doStep: the master reads the connected outputs each "
        "step and recorded ones only when it records; the airframe's load factors (a force "
        "evaluation) are computed only when asked for;",
        "- repeated work in the slaves: inputs validated once per fmi2SetReal, parameter "
        "dataclasses and gain tables cached until a parameter changes, one batched get_real;",
        "- a reference input set at every step: it is set when its level changes;",
        "- per-run start-up in sweeps: workers load and reset-reuse FMU instances;",
        "- the polynomial refits: the complex engine's P_av(V) coefficients are computed once on "
        "an altitude grid.", "",
        "## Reading these figures", "",
        "The floor is the model's own cost in Python. What the co-simulation adds is, per step, "
        "the slaves' port handling (pythonfmu's Python slave framework), nine FMI calls through "
        "ctypes and the FMI runtime (cruisefmu/native), and the master's routing. The instruction "
        "count above, which the machine's load does not move, is the steadiest measure of that "
        "overhead; the wall-time ratio moves with the load (see its rounds), and the split of a "
        "step is measured in separate passes, so on a drifting machine its parts need not add up. "
        "Recording every output at every step adds two FMI calls and a force evaluation per step. "
        "The sweep ratio is bounded by what the machine's two cores deliver together, measured "
        "beside it.",
    ]
    from cruisefmu.studies.docs_sections import write_head
    write_head(args.out, "\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
