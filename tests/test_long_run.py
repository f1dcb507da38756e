"""A long co-simulated cruise stays trimmed, and the master's memory does not grow with run length.

The run: scenarios/cruise.toml (airframe + complex engine + autopilot, trimmed at
54 m/s and 2438 m, references held, 0.01 s steps) with the FMUs from fmu_dir and
the shipped autopilot design (scenarios/designs/autopilot_complex.toml) as the
autopilot's parameter file. 300 s (30 000 steps) in ``make test``; 1 h (360 000
steps) marked slow.

Bounds over the whole run (every 0.1 s sample): |V - 54| < 0.05 m/s,
|h - h0| < 2 m, |gamma| < 0.05 deg, no NaN or inf in any output, throttle
command and position within 0..1. Measured drift, 300 s and 1 h alike:
max |V - 54| = 7.1e-15 m/s, |h - h0| = 0 m, |gamma| = 1.8e-15 deg, throttle
command and position 0.496748 throughout (5.3 s and 59 s wall): the trim is
exact and the closed loop is stable, so only rounding is left. The bounds are the drift a
trimmed cruise may show in an hour, far above rounding; a drift breaks them
fast: a flight-path bias of 0.001 deg climbs 3.4 m in an hour, and the
autopilot with its default gains (no LQR feedback, an unstable loop) leaves
them after about 25 s (V = 51 m/s, throttle command 14 at 30 s).

Memory: RSS (VmRSS) is sampled in the same run after N and after 4N steps
(N = 7 500, and 90 000 in the slow run); the recorder keeps running maxima,
not rows. Growth from N to 4N must stay below 2 MB: measured 0 kB (157 672 kB
at both samples of the 300 s run, 157 936 kB at both of the 1 h run). A
leak of 100 bytes per step would add 2.25 MB over the 22 500 steps (27 MB
over the 270 000 steps of the slow run).
"""
from __future__ import annotations

import math
import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from cruisefmu.cosim.master import Master, record_ports
from cruisefmu.cosim.observers import CallbackObserver
from cruisefmu.api import load_scenario as load
from cruisefmu.cosim.system import build_system

from helpers.scenario_files import SCENARIOS, copy_scenario

V0, H0 = 54.0, 2438.0
BOUNDS = {"speed_mps": 0.05, "altitude_m": 2.0, "gamma_deg": 0.05}
RSS_GROWTH_KB = 2048


def rss_kb() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS")


def cruise(tmp_path: Path, fmu_dir: Path):
    """scenarios/cruise.toml from fmu_dir, with the shipped autopilot design it names."""
    (tmp_path / "designs").mkdir(parents=True, exist_ok=True)
    shutil.copy(SCENARIOS / "designs" / "autopilot_complex.toml", tmp_path / "designs")
    path = copy_scenario("cruise", tmp_path, fmu_dir, design=False)
    return load(path)


class Envelope:
    """A recorder that keeps the largest deviations from the trim and RSS samples."""

    def __init__(self, ports, start_s: float, step_s: float, rss_at: tuple):
        names = [str(p) for p in ports]
        self.i = {k: names.index(k) for k in ("airframe.airspeed_mps", "airframe.altitude_m",
                                             "airframe.flight_path_rad", "autopilot.throttle_cmd_norm",
                                             "engine.throttle_position_norm")}
        self.start_s, self.step_s, self.rss_at = start_s, step_s, rss_at
        self.dev = {k: 0.0 for k in BOUNDS}
        self.throttle = [math.inf, -math.inf]   # min, max over command and position
        self.nonfinite = []
        self.rows = 0
        self.rss = {}

    def __call__(self, t: float, row: list) -> None:
        self.rows += 1
        if not all(math.isfinite(v) for v in row):
            self.nonfinite.append(t)
        i = self.i
        self.dev["speed_mps"] = max(self.dev["speed_mps"], abs(row[i["airframe.airspeed_mps"]] - V0))
        self.dev["altitude_m"] = max(self.dev["altitude_m"], abs(row[i["airframe.altitude_m"]] - H0))
        self.dev["gamma_deg"] = max(self.dev["gamma_deg"],
                                    abs(math.degrees(row[i["airframe.flight_path_rad"]])))
        for k in ("autopilot.throttle_cmd_norm", "engine.throttle_position_norm"):
            self.throttle = [min(self.throttle[0], row[i[k]]), max(self.throttle[1], row[i[k]])]
        step = round((t - self.start_s) / self.step_s)
        if step in self.rss_at:
            self.rss[step] = rss_kb()


def run_cruise(sc, stop_s: float, n: int) -> tuple:
    sc = sc.with_stop_time(stop_s)
    sc = replace(sc, algorithm=replace(sc.algorithm, record_stride=10))
    system = build_system(sc)
    env = Envelope(record_ports(system), sc.algorithm.start_time_s, sc.algorithm.step_s, (n, 4 * n))
    state = Master(system).run([CallbackObserver(env)])
    return sc, state, env


def check_trimmed(sc, state, env, n: int) -> None:
    assert state.status == "completed", state.message
    assert state.steps == sc.algorithm.steps == 4 * n
    assert state.time_s == pytest.approx(sc.algorithm.stop_time_s, abs=1e-9)
    assert env.rows == sc.algorithm.steps // 10 + 1
    assert not env.nonfinite, env.nonfinite[:5]
    for key, bound in BOUNDS.items():
        assert env.dev[key] < bound, (key, env.dev)
    assert 0.0 <= env.throttle[0] <= env.throttle[1] <= 1.0, env.throttle
    growth = env.rss[4 * n] - env.rss[n]
    assert growth < RSS_GROWTH_KB, (f"RSS grew {growth} kB from step {n} to {4 * n}", env.rss)
    print(f"\n{sc.algorithm.stop_time_s:g} s: max |V-54| {env.dev['speed_mps']:.3g} m/s, "
          f"|h-h0| {env.dev['altitude_m']:.3g} m, |gamma| {env.dev['gamma_deg']:.3g} deg, "
          f"throttle {env.throttle[0]:.6f}..{env.throttle[1]:.6f}, RSS {env.rss} kB, "
          f"{state.wall_time_s:.1f} s wall")


def test_five_minutes_of_cruise_stay_trimmed_and_memory_stays_flat(tmp_path, fmu_dir):
    sc, state, env = run_cruise(cruise(tmp_path, fmu_dir), 300.0, 7_500)
    check_trimmed(sc, state, env, 7_500)


@pytest.mark.slow
def test_one_hour_of_cruise_stays_trimmed_and_memory_stays_flat(tmp_path, fmu_dir):
    sc, state, env = run_cruise(cruise(tmp_path, fmu_dir), 3600.0, 90_000)
    check_trimmed(sc, state, env, 90_000)


def test_the_shipped_cruise_holds_its_trim_for_its_own_30_s(tmp_path, fmu_dir):
    sc = cruise(tmp_path, fmu_dir)
    assert sc.instances["autopilot"].parameter_file is not None
    system = build_system(sc)
    env = Envelope(record_ports(system), 0.0, sc.algorithm.step_s, ())
    state = Master(system).run([CallbackObserver(env)])
    assert state.status == "completed", state.message
    for key, bound in BOUNDS.items():
        assert env.dev[key] < bound, (key, env.dev)
