"""pythonfmu3 0.3.4 against cruisefmu's FMI 3.0 front end, over the same EngineSimple slave.

    .venv/bin/python benchmarks/pythonfmu3_compare.py [--calls 20000] [--repeats 5] [--rounds 3]

pythonfmu3 lives in a venv of its own (``.venv-pythonfmu3``, made here on first use:
pythonfmu3 0.3.4, pythonfmu 0.7.0 for the slave's base, fmpy 0.3.32), outside the project's
dependencies. The script builds EngineSimple both ways: ``pythonfmu3 build`` of
benchmarks/pythonfmu3_adapter.py (pythonfmu3's Fmi3Slave passing every call to the
cruisefmu slave, components/ bundled beside it) and ``cruisefmu build --fmi-version 3``.
In that venv's interpreter (pythonfmu3's FMU needs pythonfmu3 importable in the host) it then
measures, alternating the two:

1. correctness: fmpy's validate_fmu; 100 fmi3DoStep of 0.01 s through fmpy's FMU3Slave
   (the outputs of both); simulate_fmu as Model Exchange (CVode); what a careless host gets
   (a NaN input, fmi3DoStep before the initialization, a fixed parameter after it, an input
   the model refuses, then a step): each call's status and its first logged line;
2. portability: each FMU in tests/c_host/fmu3_host.c with an empty environment;
3. the cost of one fmi3GetFloat64 (4 outputs), fmi3SetFloat64 (3 inputs) and fmi3DoStep
   through bare PYFUNCTYPE pointers, as benchmarks/native_runtime.py measures FMI 2.0's,
   best of ``--rounds`` x ``--repeats``;
4. the code each needs: the lines of the runtime (C/C++), of the Python framework the FMU
   carries, and of the adapter.
Writes its section of docs/benchmarks.md (not a test).
"""
from __future__ import annotations

import argparse
import json
import platform
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cruisefmu.fmu_build.build import COMPONENTS_DIR, build  # noqa: E402

VENV = ROOT / ".venv-pythonfmu3"
PINS = ("pythonfmu3==0.3.4", "pythonfmu==0.7.0", "fmpy==0.3.32")
ADAPTER = ROOT / "benchmarks" / "pythonfmu3_adapter.py"
OURS = ("cruisefmu/native/fmi3.c", "cruisefmu/native/fmi3_values.c", "cruisefmu/native/fmi3_cs.c",
        "cruisefmu/native/fmi3_me.c")
SHARED = ("cruisefmu/native/calls.c", "cruisefmu/native/slave.c", "cruisefmu/native/instance.c",
          "cruisefmu/native/fmu_state.c", "cruisefmu/native/live.c", "cruisefmu/native/embed.c",
          "cruisefmu/native/start.c", "cruisefmu/native/runtime.h")
OURS_PY = ("components/slaves/fmi3_states.py", "components/slaves/fmi3_variables.py",
           "components/slaves/model_description3.py")

MEASURE = textwrap.dedent(r'''
    import ctypes, json, sys, time
    from fmpy import read_model_description, simulate_fmu
    from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback
    from fmpy.validation import validate_fmu
    fmus, calls, repeats, rounds = json.loads(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    PROBES = len(sys.argv) > 5   # the careless host's calls, one FMU: a line per call
    LOG = []
    LOGGER = fmi3LogMessageCallback(lambda e, s, c, m: LOG.append((s, (m or b"").decode())))
    OUTS = ("thrust_N", "power_available_W", "propeller_efficiency_norm", "throttle_position_norm")
    INS = ("throttle_norm", "airspeed_mps", "altitude_m")

    def open_fmu(kind):
        path, folder = fmus[kind]
        md = read_model_description(path)
        s = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier="EngineSimple",
                      instanceName=kind)
        s.instantiate(loggingOn=True, logMessage=LOGGER)
        return s, {v.name: v.valueReference for v in md.modelVariables}

    def call(fn):
        del LOG[:]
        try:
            fn()
            status = 0
        except Exception as exc:
            status = getattr(exc, "status", "exception")
        first = LOG[0][1].splitlines()[0][:140] if LOG else ""
        return [status, first]

    if PROBES:
        kind = sys.argv[5]
        s, vr = open_fmu(kind)
        steps = [lambda: s.doStep(0.0, 0.01),
                 lambda: s.enterInitializationMode(startTime=0.0),
                 lambda: s.setFloat64([vr["airspeed_mps"]], [float("nan")]),
                 lambda: s.exitInitializationMode(),
                 lambda: s.setFloat64([vr["brake_power_W"]], [1000.0]),
                 lambda: s.setFloat64([vr["airspeed_mps"]], [-5.0]),
                 lambda: s.doStep(0.0, 0.01),
                 lambda: s.setFloat64([vr["airspeed_mps"]], [54.0]),
                 lambda: s.doStep(0.0, 0.01)]
        for step in steps:
            print(json.dumps(call(step)), flush=True)
        sys.exit(0)
    out = {}
    for kind in fmus:
        res = {"validate": validate_fmu(fmus[kind][0])}
        s, vr = open_fmu(kind)
        s.enterInitializationMode(startTime=0.0)
        s.setFloat64([vr["throttle_norm"]], [0.8])
        s.exitInitializationMode()
        rows = []
        for k in range(100):
            s.doStep(k * 0.01, 0.01)
            rows.append(list(s.getFloat64([vr[n] for n in OUTS])))
        res["cs"] = rows
        s.terminate(); s.freeInstance()
        del LOG[:]
        try:
            me = simulate_fmu(fmus[kind][0], fmi_type="ModelExchange", stop_time=1.0,
                              start_values={"throttle_norm": 0.8}, output=list(OUTS),
                              debug_logging=True, logger=lambda *a: LOG.append((a[-3], a[-1].decode())))
            res["me"] = [float(me[n][-1]) for n in OUTS]
        except Exception as exc:
            res["me"] = " ".join((LOG[-1][1] if LOG else str(exc)).split())[:200]
        out[kind] = res
    # per call, alternated
    timing = {kind: {} for kind in fmus}
    opened = {kind: open_fmu(kind) for kind in fmus}
    bare = {}
    for kind, (s, vr) in opened.items():
        s.enterInitializationMode(startTime=0.0); s.exitInitializationMode()
        values = ctypes.c_double * 4
        get = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32),
                                ctypes.c_size_t, ctypes.POINTER(ctypes.c_double),
                                ctypes.c_size_t)(("fmi3GetFloat64", s.dll))
        set_ = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32),
                                 ctypes.c_size_t, ctypes.POINTER(ctypes.c_double),
                                 ctypes.c_size_t)(("fmi3SetFloat64", s.dll))
        b = ctypes.c_bool
        step = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                 b, ctypes.POINTER(b), ctypes.POINTER(b), ctypes.POINTER(b),
                                 ctypes.POINTER(ctypes.c_double))(("fmi3DoStep", s.dll))
        flags = [b(), b(), b(), ctypes.c_double()]
        t = [0.0]
        comp = ctypes.c_void_p(s.component)
        out_vr = (ctypes.c_uint32 * 4)(*[vr[n] for n in OUTS])
        in_vr = (ctypes.c_uint32 * 3)(*[vr[n] for n in INS])
        out_v, in_v = values(), (ctypes.c_double * 3)(0.6, 54.0, 2438.0)

        def do_step(step=step, comp=comp, t=t, flags=flags):
            step(comp, t[0], 1e-3, True, *(ctypes.byref(f) for f in flags))
            t[0] += 1e-3
        bare[kind] = {"fmi3GetFloat64 (4 outputs)": lambda g=get, c=comp, o=out_vr, v=out_v: g(c, o, 4, v, 4),
                      "fmi3SetFloat64 (3 inputs)": lambda f=set_, c=comp, i=in_vr, v=in_v: f(c, i, 3, v, 3),
                      "fmi3DoStep (1 ms)": do_step}
    for _ in range(rounds):
        for kind in fmus:
            for name, fn in bare[kind].items():
                best = timing[kind].get(name, float("inf"))
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    for _ in range(calls):
                        fn()
                    best = min(best, (time.perf_counter() - t0) / calls * 1e6)
                timing[kind][name] = best
    out["timing"] = timing
    print(json.dumps(out))
''')


def venv_python() -> Path:
    python = VENV / "bin" / "python"
    if not python.exists():
        print(f"making {VENV} ({', '.join(PINS)})", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "-q", *PINS], check=True)
    return python


def unzip(fmu: Path, folder: Path) -> Path:
    shutil.unpack_archive(str(fmu), str(folder), "zip")
    for so in folder.rglob("*.so*"):
        so.chmod(0o755)
    return folder


def lines_of(paths) -> int:
    return sum(len(Path(p).read_text().splitlines()) for p in paths)


def c_host(host: Path, folder: Path, token: str, tmp: Path) -> str:
    res = subprocess.run([str(host), "cs", "10", "0.01", str(folder), "EngineSimple", token, "1",
                          "4", "?11"], capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"},
                         cwd=tmp, timeout=120)
    if res.returncode == 0:
        return "runs (exit 0)"
    why = (res.stderr.strip().splitlines() or [f"exit {res.returncode}"])[0]
    return f"fails: exit {res.returncode}, `{why[:150]}`"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    python = venv_python()
    site = subprocess.run([str(python), "-c", "import pythonfmu3, os; print(os.path.dirname("
                           "pythonfmu3.__file__))"], capture_output=True, text=True,
                          check=True).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="pythonfmu3_") as tmp:
        tmp = Path(tmp)
        project = tmp / "project"
        project.mkdir()
        shutil.copy(ADAPTER, project / "EngineSimple.py")
        shutil.copytree(COMPONENTS_DIR, project / "cruisefmu_components",
                        ignore=shutil.ignore_patterns("__pycache__"))
        subprocess.run([str(python), "-m", "pythonfmu3", "build", "-f", "EngineSimple.py", "-d",
                        str(tmp), "cruisefmu_components", "--no-external-tool"], cwd=project,
                       check=True, capture_output=True)
        theirs = tmp / "EngineSimple.fmu"
        ours = build(tmp / "ours", only=("EngineSimple",), fmi_version="3.0")[0]
        fmus = {"pythonfmu3": [str(theirs), str(unzip(theirs, tmp / "u_pythonfmu3"))],
                "cruisefmu": [str(ours), str(unzip(ours, tmp / "u_cruisefmu"))]}
        res = subprocess.run([str(python), "-X", "faulthandler", "-c", MEASURE, json.dumps(fmus), str(args.calls),
                              str(args.repeats), str(args.rounds)], capture_output=True,
                             text=True, cwd=tmp, timeout=1800)
        if res.returncode != 0:
            sys.exit(f"the measurement in {python} ended with {res.returncode}: {res.stderr[-3000:]}")
        got = json.loads(res.stdout.splitlines()[-1])
        for kind in fmus:
            probe = subprocess.run([str(python), "-c", MEASURE, json.dumps(fmus), "0", "0", "0",
                                    kind], capture_output=True, text=True, cwd=tmp, timeout=300)
            done = [json.loads(line) for line in probe.stdout.splitlines() if line.startswith("[")]
            if probe.returncode != 0:   # the host process ended inside a call
                done.append([f"the host process ended ({probe.returncode})", ""])
            got[kind]["probes"] = done
        host = tmp / "fmu3_host"
        subprocess.run(["gcc", "-std=c11", "-O1", "-o", str(host),
                        str(ROOT / "tests" / "c_host" / "fmu3_host.c"), "-ldl", "-lpthread"],
                       check=True)
        from fmpy import read_model_description
        hosts = {k: c_host(host, Path(f[1]), read_model_description(f[0]).guid, tmp)
                 for k, f in fmus.items()}
    runtime = Path(site) / "pythonfmu-export" / "src"
    theirs_c = sorted(p for p in runtime.rglob("*.[ch]pp"))
    theirs_py = [p for p in Path(site).glob("*.py") if p.name not in ("builder.py", "deploy.py",
                                                                       "__main__.py")]
    sizes = {"pythonfmu3": (lines_of(theirs_c), lines_of(theirs_py), lines_of([ADAPTER])),
             "cruisefmu": (lines_of(ROOT / p for p in OURS), lines_of(ROOT / p for p in OURS_PY),
                           0)}
    report(got, hosts, sizes, lines_of(ROOT / p for p in SHARED), args)


def report(got: dict, hosts: dict, sizes: dict, shared: int, args) -> None:
    cs_diff = max(abs(a - b) for ra, rb in zip(got["pythonfmu3"]["cs"], got["cruisefmu"]["cs"])
                  for a, b in zip(ra, rb))
    me = got["pythonfmu3"]["me"]
    me_cell = (f"fails: `{me}`" if isinstance(me, str) else "the same to "
               f"{max(abs(a - b) for a, b in zip(me, got['cruisefmu']['me'])):.1g}")
    lines = [f"## pythonfmu3 0.3.4 beside cruisefmu's FMI 3.0 front end "
             "(benchmarks/pythonfmu3_compare.py)", "",
             f"EngineSimple, the same slave behind both (benchmarks/pythonfmu3_adapter.py for "
             f"pythonfmu3); {platform.processor() or platform.machine()}, Python "
             f"{sys.version.split()[0]}.", "",
             "| check | pythonfmu3 0.3.4 | cruisefmu FMI 3.0 |", "|---|---|---|"]
    for kind in ("pythonfmu3", "cruisefmu"):
        got[kind]["validate"] = "clean" if not got[kind]["validate"] else \
            "; ".join(got[kind]["validate"])[:200]
    lines.append(f"| fmpy validate_fmu | {got['pythonfmu3']['validate']} | "
                 f"{got['cruisefmu']['validate']} |")
    lines.append(f"| 100 steps in fmpy, outputs | the same to {cs_diff:.1g} | (reference) |")
    lines.append(f"| Model Exchange (CVode, 1 s) | {me_cell} | (reference) |")
    probes = ("fmi3DoStep before the initialization", "fmi3EnterInitializationMode",
              "a NaN input", "fmi3ExitInitializationMode", "a fixed parameter after the "
              "initialization", "an input the model refuses (airspeed -5)", "then fmi3DoStep",
              "the input set right again", "fmi3DoStep again")
    for k, name in enumerate(probes):
        cells = []
        for kind in ("pythonfmu3", "cruisefmu"):
            done = got[kind]["probes"]
            status, text = done[k] if k < len(done) else ("not reached", "")
            cells.append(f"{status}" + (f": `{text.replace('|', '/')}`" if text else ""))
        lines.append(f"| {name}: status, first message | {cells[0]} | {cells[1]} |")
    lines.append(f"| plain C host, empty environment | {hosts['pythonfmu3']} | "
                 f"{hosts['cruisefmu']} |")
    lines += ["", f"Per call through bare PYFUNCTYPE pointers, best of {args.rounds} alternated "
              f"rounds of {args.repeats} x {args.calls} calls:", "",
              "| call | pythonfmu3 0.3.4 | cruisefmu FMI 3.0 |", "|---|---|---|"]
    for name in got["timing"]["cruisefmu"]:
        lines.append(f"| {name} | {got['timing']['pythonfmu3'][name]:.2f} us | "
                     f"{got['timing']['cruisefmu'][name]:.2f} us |")
    (c3, p3, a3), (c, p, _) = sizes["pythonfmu3"], sizes["cruisefmu"]
    lines += ["", "Lines of code each needs for FMI 3.0 (comments and blank lines included):", "",
              "| | pythonfmu3 0.3.4 | cruisefmu |", "|---|---|---|",
              f"| the FMI 3.0 runtime | {c3} (C++) | {c} (C, fmi3*.c) over {shared} shared "
              "with FMI 2.0 |",
              f"| Python framework for FMI 3.0 | {p3} | {p} (state machines, variables, model "
              "description) |",
              f"| per model, to put an existing slave behind it | {a3} (the adapter) | 0 |"]
    text = "\n".join(lines)
    print(text)
    from cruisefmu.studies.docs_sections import write_section
    write_section(ROOT / "docs" / "benchmarks.md", "pythonfmu3", text)


if __name__ == "__main__":
    main()
