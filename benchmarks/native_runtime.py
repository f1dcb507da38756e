"""cruisefmu's FMI runtime (cruisefmu/native) beside pythonfmu 0.7's binary, in one run.

    .venv/bin/python benchmarks/native_runtime.py [--calls 20000] [--repeats 5] [--rounds 3]
        [--starts 7]

Builds EngineSimple, EngineComplex and Autopilot both ways (``build(native=True)``
and ``build(native=False)``) and measures, alternating old and new:
1. the cost of one fmi2GetReal (4 outputs) and one fmi2SetReal (3 inputs) of
   EngineSimple in this Python process, through fmpy's FMU2Slave (ctypes,
   GIL released and re-taken) and through bare PYFUNCTYPE pointers as
   cruisefmu.master calls them; best of ``--rounds`` x ``--repeats``;
2. start-up in a C host (tests/c_host/fmu_host.c): wall time of a process that
   loads one FMU, instantiates, initializes and does one step, then exits
   (the host alone is ~1 ms); the new binary with an empty environment, the
   old one with the settings of ``cruisefmu env``; best and median of ``--starts``;
3. what the entry modules import (``python -X importtime``): cumulative time
   of numpy, scipy and the whole entry module.
Writes its section of docs/benchmarks.md (not a test).
"""
from __future__ import annotations

import argparse
import ctypes
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmpy import read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from cruisefmu.build import build  # noqa: E402
from cruisefmu.hostenv import host_environment  # noqa: E402

MODELS = ("EngineSimple", "EngineComplex", "Autopilot")
HOST_SOURCE = ROOT / "tests" / "c_host" / "fmu_host.c"


def unzip(fmu: Path, dest: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    for so in dest.glob("binaries/*/*"):
        so.chmod(0o755)
    return dest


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
    lib = s.dll
    get_raw = proto(("fmi2GetReal", lib))
    set_raw = proto(("fmi2SetReal", lib))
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


def start_s(host: Path, folder: Path, md, env: dict, cwd: Path) -> tuple[float, int]:
    """(wall time, exit status); the step must have been done (an abort at exit is counted)."""
    t0 = time.perf_counter()
    res = subprocess.run([str(host), "1", "0.05", str(folder), md.coSimulation.modelIdentifier,
                          md.guid], capture_output=True, text=True, env=env, cwd=cwd, timeout=300)
    elapsed = time.perf_counter() - t0
    if "status" in res.stdout or "fmu_host:" in res.stderr:
        raise RuntimeError(f"C host failed ({res.returncode}): {res.stderr.strip()[-300:]}")
    return elapsed, res.returncode


def import_times_ms(folder: Path) -> dict[str, float]:
    """Cumulative import time (ms) of numpy, scipy and the entry module."""
    module = (folder / "resources" / "slavemodule.txt").read_text().strip()
    code = f"import sys; sys.path.insert(0, {str(folder / 'resources')!r}); import {module}"
    res = subprocess.run([sys.executable, "-X", "importtime", "-c", code], capture_output=True,
                         text=True, cwd=folder)
    out = {}
    for line in res.stderr.splitlines():
        m = re.match(r"import time:\s+\d+ \|\s+(\d+) \|(\s*)(\S+)", line)
        if m and m.group(3) in ("numpy", "scipy", module):
            out[m.group(3) if m.group(3) != module else "entry module"] = int(m.group(1)) / 1000
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=20000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--starts", type=int, default=7)
    p.add_argument("--rounds", type=int, default=3)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="cruisefmu_bench_") as tmp:
        tmp = Path(tmp)
        host = tmp / "fmu_host"
        subprocess.run(["gcc", "-std=c11", "-O1", "-o", str(host), str(HOST_SOURCE), "-ldl"],
                       check=True)
        kinds = {"new": True, "old": False}
        folders, mds = {}, {}
        for kind, native in kinds.items():
            for fmu in build(tmp / kind, only=MODELS, native=native):
                model = fmu.stem
                folders[kind, model] = unzip(fmu, tmp / f"{kind} {model}")
                mds[model] = read_model_description(str(fmu))
        calls = {"old": {}, "new": {}}
        for _ in range(args.rounds):  # alternated: the machine's speed drifts
            for kind in ("old", "new"):
                got = per_call_us(folders[kind, "EngineSimple"], mds["EngineSimple"], args.calls,
                                  args.repeats)
                for key, us in got.items():
                    calls[kind][key] = min(us, calls[kind].get(key, us))
        clean = {"PATH": "/usr/bin:/bin"}
        old_env = {**clean, **host_environment()}
        starts, aborts = {}, {"old": 0, "new": 0}
        for model in MODELS:
            for _ in range(args.starts):
                for kind, env in (("old", old_env), ("new", clean)):
                    elapsed, rc = start_s(host, folders[kind, model], mds[model], env, tmp)
                    starts.setdefault((kind, model), []).append(elapsed)
                    aborts[kind] += rc != 0
        imports = {model: import_times_ms(folders["new", model]) for model in MODELS}
        res = subprocess.run([sys.executable, "-X", "importtime", "-c",
                              "import numpy, scipy.linalg, scipy.signal"], capture_output=True, text=True)
        top = re.finditer(r"import time:\s+\d+ \|\s+(\d+) \| (\S+)\n", res.stderr + "\n")
        eager = sum(int(m.group(1)) for m in top
                    if m.group(2) in ("numpy", "scipy", "scipy.linalg", "scipy.signal")) / 1000

    lines: list[str] = []

    def emit(text: str = "") -> None:
        lines.append(text)

    emit("## Native FMI runtime beside pythonfmu's binary (benchmarks/native_runtime.py)\n")
    emit(f"Machine: {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}, "
          f"Python {platform.python_version()}; load average at the end "
          f"{os.getloadavg()[0]:.1f} (the machine is shared).\n")
    emit(f"Per call, EngineSimple in this process, best of {args.rounds} alternated rounds of "
          f"{args.repeats} x {args.calls} calls:\n")
    emit("| call | pythonfmu 0.7 binary | cruisefmu runtime |")
    emit("|---|---|---|")
    for key in calls["old"]:
        emit(f"| {key} | {calls['old'][key]:.2f} us | {calls['new'][key]:.2f} us |")
    emit(f"\nStart-up in the C host (process start to the first fmi2DoStep done, and exit), "
          f"{args.starts} starts each:\n")
    emit("| FMU | pythonfmu binary, `cruisefmu env` set: best / median | cruisefmu runtime, "
          "empty environment: best / median |")
    emit("|---|---|---|")
    for model in MODELS:
        o, n = starts["old", model], starts["new", model]
        emit(f"| {model} | {min(o):.2f} / {statistics.median(o):.2f} s | "
              f"{min(n):.2f} / {statistics.median(n):.2f} s |")
    total = len(MODELS) * args.starts
    emit(f"\nProcesses that did not exit with 0 (after the step): pythonfmu binary "
          f"{aborts['old']} of {total}, cruisefmu runtime {aborts['new']} of {total}.")
    emit("\nImports of the entry module (`python -X importtime`, cumulative):\n")
    emit("| FMU | numpy | scipy | whole entry module |")
    emit("|---|---|---|---|")
    for model in MODELS:
        i = imports[model]
        emit(f"| {model} | {i.get('numpy', 0):.0f} ms | "
              + (f"{i['scipy']:.0f} ms" if "scipy" in i else "not imported")
              + f" | {i.get('entry module', 0):.0f} ms |")
    emit(f"\n`import numpy, scipy.linalg, scipy.signal` alone: {eager:.0f} ms, what every FMU "
         f"imported before; now none imports scipy (components/autopilot.py realizes and "
         f"discretizes its compensators itself).")

    text = "\n".join(lines)
    print(text)
    from cruisefmu.studies.docs_sections import write_section
    write_section(ROOT / "docs" / "benchmarks.md", "native-runtime", text)


if __name__ == "__main__":
    main()
