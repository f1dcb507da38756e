"""cruisefmu's FMI runtime (cruisefmu/native) and what the FMUs carry, beside pythonfmu 0.7's binary.

    .venv/bin/python benchmarks/native_runtime.py [--calls 20000] [--repeats 5] [--rounds 3]
        [--starts 7] [--components DIR]

Builds the four FMUs both ways (``build(native=True)``, the default, and
``build(native=False)``, pythonfmu's binary) and measures, alternating old and new:
1. the size of each FMU file and of what it carries (the 5 MB budget);
2. start-up in a C host (tests/c_host/fmu_host.c): a process that loads one FMU,
   instantiates, initializes, does one fmi2DoStep and exits, wall time and the
   CPU time of the process (user + system, which the machine's load does not
   inflate); the new binary with an empty environment (the CPython the FMU
   carries), the old one with the settings of ``cruisefmu env``; best and median
   of ``--starts`` (target: 0.15 s);
3. fmi2Instantiate in a Python host (fmpy, a fresh process per FMU): the first
   instantiation of the process (it imports the model code) and a repeated one
   (target: 20 ms);
4. the cost of one fmi2GetReal (4 outputs) and one fmi2SetReal (3 inputs) of
   EngineSimple in this Python process, through fmpy's FMU2Slave (ctypes,
   GIL released and re-taken) and through bare PYFUNCTYPE pointers as
   cruisefmu's master calls them; best of ``--rounds`` x ``--repeats``.
``--components``: bundle another components folder (default: this checkout's).
Writes its section of docs/benchmarks.md (not a test).
"""
from __future__ import annotations

import argparse
import ctypes
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmpy import read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from cruisefmu.fmu_build.build import build  # noqa: E402
from cruisefmu.fmu_build.carried_python import PYTHON_DIR  # noqa: E402
from cruisefmu.hostenv import host_environment  # noqa: E402

MODELS = ("EngineSimple", "EngineComplex", "Airframe", "Autopilot")
HOST_SOURCE = ROOT / "tests" / "c_host" / "fmu_host.c"
BUDGET_MB = 5.0
C_HOST_TARGET_S = 0.15
PYTHON_HOST_TARGET_MS = 20.0


def unzip(fmu: Path, dest: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    for so in [*dest.glob("binaries/*/*"), *dest.glob(f"resources/{PYTHON_DIR}/**/*.so*")]:
        so.chmod(0o755)
    return dest


def sizes(fmu: Path) -> dict[str, int]:
    """Compressed bytes in the FMU file: total, and of the carried libpython, standard
    library (zip and extension modules), everything else."""
    out = {"file": fmu.stat().st_size, "libpython": 0, "stdlib": 0, "rest": 0}
    with zipfile.ZipFile(fmu) as z:
        for info in z.infolist():
            name = info.filename
            key = ("libpython" if "/libpython" in name else
                   "stdlib" if name.startswith(f"resources/{PYTHON_DIR}/") and
                   ("lib-dynload" in name or name.endswith(".zip")) else "rest")
            out[key] += info.compress_size
    return out


def start(host: Path, folder: Path, md, env: dict, cwd: Path) -> tuple[float, float, int]:
    """(wall s, CPU s of the process: user + system, exit status); the step must have been done."""
    before = os.times()
    t0 = time.perf_counter()
    res = subprocess.run([str(host), "1", "0.05", str(folder), md.coSimulation.modelIdentifier,
                          md.guid], capture_output=True, text=True, env=env, cwd=cwd, timeout=300)
    wall = time.perf_counter() - t0
    after = os.times()
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    if "status" in res.stdout or "fmu_host:" in res.stderr:
        raise RuntimeError(f"C host failed ({res.returncode}): {res.stderr.strip()[-300:]}")
    return wall, cpu, res.returncode


INSTANTIATE = textwrap.dedent("""
    import json, sys, time
    from fmpy.fmi2 import FMU2Slave
    folder, model, guid, repeats = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
    s = FMU2Slave(guid=guid, unzipDirectory=folder, modelIdentifier=model)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        s.instantiate()
        times.append(time.perf_counter() - t0)
        s.fmi2FreeInstance(s.component)
    print(json.dumps(times))
""")


def python_host_ms(folder: Path, md, repeats: int = 5) -> tuple[float, float]:
    """(first fmi2Instantiate of a fresh fmpy process, median of the repeated ones) in ms."""
    res = subprocess.run([sys.executable, "-c", INSTANTIATE, str(folder),
                          md.coSimulation.modelIdentifier, md.guid, str(repeats + 1)],
                         capture_output=True, text=True, check=True, cwd=folder)
    times = json.loads(res.stdout.splitlines()[-1])
    return times[0] * 1e3, statistics.median(times[1:]) * 1e3


def per_call_us(folder: Path, md, calls: int, repeats: int) -> dict[str, float]:
    """Best time per call (us) of getReal/setReal through fmpy and through PYFUNCTYPE."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [vr[n] for n in ("thrust_N", "power_available_W", "propeller_efficiency_norm",
                            "throttle_position_norm")]
    ins = [vr[n] for n in ("throttle_norm", "airspeed_mps", "altitude_m")]
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bench")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    values = [0.6, 54.0, 2438.0]
    s.setReal(ins, values)
    s.getReal(outs)
    proto = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint),
                              ctypes.c_size_t, ctypes.POINTER(ctypes.c_double))
    get_raw = proto(("fmi2GetReal", s.dll))
    set_raw = proto(("fmi2SetReal", s.dll))
    out_vr, in_vr = (ctypes.c_uint * 4)(*outs), (ctypes.c_uint * 3)(*ins)
    out_v, in_v = (ctypes.c_double * 4)(), (ctypes.c_double * 3)(*values)
    comp = ctypes.c_void_p(s.component)

    def best(fn) -> float:
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            times.append((time.perf_counter() - t0) / calls * 1e6)
        return min(times)

    result = {
        "getReal, fmpy": best(lambda: s.getReal(outs)),
        "setReal, fmpy": best(lambda: s.setReal(ins, values)),
        "getReal, PYFUNCTYPE": best(lambda: get_raw(comp, out_vr, 4, out_v)),
        "setReal, PYFUNCTYPE": best(lambda: set_raw(comp, in_vr, 3, in_v)),
    }
    s.terminate()
    s.fmi2FreeInstance(s.component)
    return result


def glibc_needed(folder: Path) -> str:
    """The newest GLIBC_ symbol version the carried files need (objdump -T)."""
    versions = set()
    for so in [*folder.glob("binaries/linux64/*.so"), *folder.glob(f"resources/{PYTHON_DIR}/**/*.so*")]:
        res = subprocess.run(["objdump", "-T", str(so)], capture_output=True, text=True)
        versions |= {w.strip("()") for w in res.stdout.split() if w.strip("()").startswith("GLIBC_2.")}
    return max(versions, key=lambda v: tuple(int(x) for x in v[6:].split(".")), default="?")


def components_label(folder: Path | None) -> str:
    """Which model code was bundled: this checkout's, or a folder with its git branch and commit."""
    if folder is None:
        return "components/ of this checkout"
    git = ["git", "-C", str(folder)]
    branch = subprocess.run([*git, "rev-parse", "--abbrev-ref", "HEAD"], capture_output=True, text=True)
    commit = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    if branch.returncode != 0:
        return str(folder)
    return f"components/ of branch {branch.stdout.strip()} (commit {commit.stdout.strip()})"


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=20000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--starts", type=int, default=7)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--components", type=Path, default=None)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="cruisefmu_bench_") as tmp:
        tmp = Path(tmp)
        host = tmp / "fmu_host"
        subprocess.run(["gcc", "-std=c11", "-O1", "-o", str(host), str(HOST_SOURCE), "-ldl",
                        "-lpthread"], check=True)
        folders, mds, size = {}, {}, {}
        for kind, native in (("new", True), ("old", False)):
            for fmu in build(tmp / kind, components_dir=args.components, native=native):
                folders[kind, fmu.stem] = unzip(fmu, tmp / f"{kind} {fmu.stem}")
                mds[fmu.stem] = read_model_description(str(fmu))
                size[kind, fmu.stem] = sizes(fmu)
        glibc = glibc_needed(folders["new", "EngineSimple"])
        clean = {"PATH": "/usr/bin:/bin"}
        old_env = {**clean, **host_environment()}
        starts = {}
        for model in MODELS:
            for _ in range(args.starts):
                for kind, env in (("old", old_env), ("new", clean)):
                    wall, cpu, rc = start(host, folders[kind, model], mds[model], env, tmp)
                    starts.setdefault((kind, model), []).append((wall, cpu, rc))
        python_host = {(kind, m): python_host_ms(folders[kind, m], mds[m])
                       for m in MODELS for kind in ("old", "new")}
        calls = {"old": {}, "new": {}}
        for _ in range(args.rounds):  # alternated: the machine's speed drifts
            for kind in ("old", "new"):
                got = per_call_us(folders[kind, "EngineSimple"], mds["EngineSimple"], args.calls,
                                  args.repeats)
                for key, us in got.items():
                    calls[kind][key] = min(us, calls[kind].get(key, us))
        needs = sorted({line.split(" ", 1)[1] for m in MODELS for line in
                        (folders["new", m] / "resources" / "cruisefmu_python.txt").read_text().splitlines()
                        if line.startswith("needs ")})

    lines: list[str] = []
    emit = lines.append
    mb = 1024 * 1024
    emit("## Native FMI runtime and the FMU's own CPython, beside pythonfmu's binary "
         "(benchmarks/native_runtime.py)\n")
    emit(f"Machine: {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}, "
         f"Python {platform.python_version()}; load average at the end "
         f"{os.getloadavg()[0]:.1f} (the machine is shared: wall times grow with the load, the "
         f"CPU time of a process much less). Model code: "
         f"{components_label(args.components)}"
         + (f" (it imports {', '.join(needs)} beyond the standard library, which the FMU does not "
            "carry)" if needs else " (standard library only)") + ".\n")
    new_best = {m: min(w for w, _, _ in starts["new", m]) for m in MODELS}
    new_cpu = {m: statistics.median(c for _, c, _ in starts["new", m]) for m in MODELS}
    first_ms = {m: python_host["new", m][0] for m in MODELS}
    again_ms = {m: python_host["new", m][1] for m in MODELS}
    biggest = max(size["new", m]["file"] for m in MODELS) / mb
    emit("| target | measured | status |")
    emit("|---|---|---|")
    emit(f"| at most {BUDGET_MB:g} MB per FMU file | {biggest:.2f} MB (the largest) | "
         f"{'met' if biggest <= BUDGET_MB else '**not met**'} |")
    worst = max(new_best.values())
    emit(f"| C host, load to the first fmi2DoStep at most {C_HOST_TARGET_S:g} s per FMU | best "
         f"{min(new_best.values()):.3f}..{worst:.3f} s wall; CPU {min(new_cpu.values()):.3f}.."
         f"{max(new_cpu.values()):.3f} s (median) | {'met' if worst <= C_HOST_TARGET_S else '**not met**'} |")
    worst_first = max(first_ms.values())
    emit(f"| Python host (fmpy), fmi2Instantiate at most {PYTHON_HOST_TARGET_MS:g} ms | repeated "
         f"{min(again_ms.values()):.1f}..{max(again_ms.values()):.1f} ms; the first of a process "
         f"(imports the model code) {min(first_ms.values()):.0f}..{worst_first:.0f} ms | "
         + ("met" if max(again_ms.values()) <= PYTHON_HOST_TARGET_MS else "**not met**")
         + (" (repeated); the first **not met**" if worst_first > PYTHON_HOST_TARGET_MS else "")
         + " |")
    emit(f"\nWhat an FMU file holds (compressed), and the newest glibc symbol version its "
         f"binaries need: {glibc}.\n")
    emit("| FMU | file | carried libpython | carried standard library | model code, "
         "pythonfmu's framework, runtime, XML | pythonfmu-binary build |")
    emit("|---|---|---|---|---|---|")
    for m in MODELS:
        s, o = size["new", m], size["old", m]
        emit(f"| {m} | {s['file'] / mb:.2f} MB | {s['libpython'] / mb:.2f} MB | "
             f"{s['stdlib'] / mb:.2f} MB | {s['rest'] / mb:.2f} MB | {o['file'] / mb:.2f} MB |")
    emit(f"\nStart-up in the C host (process start, fmi2Instantiate, initialization, one "
         f"fmi2DoStep, exit), {args.starts} starts each, alternated:\n")
    emit("| FMU | cruisefmu runtime, empty environment: wall best / median, CPU median | "
         "pythonfmu binary, `cruisefmu env` set: wall best / median, CPU median |")
    emit("|---|---|---|")
    for m in MODELS:
        cells = []
        for kind in ("new", "old"):
            walls = [w for w, _, _ in starts[kind, m]]
            cpus = [c for _, c, _ in starts[kind, m]]
            cells.append(f"{min(walls):.3f} / {statistics.median(walls):.3f} s, "
                         f"{statistics.median(cpus):.3f} s")
        emit(f"| {m} | {cells[0]} | {cells[1]} |")
    aborts = {k: sum(rc != 0 for m in MODELS for _, _, rc in starts[k, m]) for k in ("new", "old")}
    total = len(MODELS) * args.starts
    emit(f"\nProcesses that did not exit with 0 (after the step): cruisefmu runtime "
         f"{aborts['new']} of {total}, pythonfmu binary {aborts['old']} of {total}.")
    emit("\nfmi2Instantiate in fmpy (this interpreter), a fresh process per FMU: the first "
         "instantiation imports the model code; the repeated ones (median of 5) do not:\n")
    emit("| FMU | cruisefmu runtime: first / repeated | pythonfmu binary: first / repeated |")
    emit("|---|---|---|")
    for m in MODELS:
        n, o = python_host["new", m], python_host["old", m]
        emit(f"| {m} | {n[0]:.1f} / {n[1]:.2f} ms | {o[0]:.1f} / {o[1]:.2f} ms |")
    emit(f"\nPer call, EngineSimple in this process, best of {args.rounds} alternated rounds of "
         f"{args.repeats} x {args.calls} calls:\n")
    emit("| call | pythonfmu 0.7 binary | cruisefmu runtime |")
    emit("|---|---|---|")
    for key in calls["old"]:
        emit(f"| {key} | {calls['old'][key]:.2f} us | {calls['new'][key]:.2f} us |")

    text = "\n".join(lines)
    print(text)
    from cruisefmu.studies.docs_sections import write_section
    write_section(ROOT / "docs" / "benchmarks.md", "native-runtime", text)


if __name__ == "__main__":
    main()
