"""The co-simulated closed loop equals the same system computed in one process.

cruisefmu.flight.monolithic.simulate_closed_loop uses the model functions directly, in the sampled
order the master documents (airframe, engine, autopilot; inputs held over a step). Equality
to rounding checks the master's call order, the FMUs' feedthrough and state handling, and
that the FMUs run the same code as the tools."""
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np

from cruisefmu_components.autopilot import AutopilotParams
from cruisefmu.cosim.master import Master, record_ports
from cruisefmu.cosim.observers import CallbackObserver
from cruisefmu.flight.monolithic import simulate_closed_loop
from cruisefmu.flight.plant import Aircraft
from cruisefmu.api import load_scenario as load
from cruisefmu.cosim.system import build_system
from cruisefmu.flight.trim import trim

ROOT = Path(__file__).parents[1]


def test_cosimulated_velocity_step_equals_the_in_process_closed_loop(fmu_dir):
    sc = load(ROOT / "scenarios" / "velocity_step.toml").with_stop_time(8.0)
    for name in ("airframe", "engine", "autopilot"):
        sc = sc.with_fmu(name, fmu_dir / Path(sc.instances[name].fmu).name)
    system = build_system(sc)
    names = ["airframe.airspeed_mps", "airframe.flight_path_rad", "airframe.altitude_m",
             "engine.throttle_position_norm", "airframe.elevator_rad"]
    ports = {str(p): i for i, p in enumerate(record_ports(system))}
    rows = []
    state = Master(system).run([CallbackObserver(lambda t, v: rows.append([t] + [v[ports[n]] for n in names]))])
    assert state.status == "completed"
    cosim = np.array(rows)

    design = tomllib.loads((ROOT / "scenarios" / "designs" / "autopilot_complex.toml")
                           .read_text())["parameters"]
    point = trim(Aircraft.with_engine("complex"), 54.0, 2438.0)
    p = replace(AutopilotParams(**design), alpha_trim_rad=point.alpha_rad,
                theta_trim_rad=point.theta_rad, elevator_trim_rad=point.elevator_rad,
                throttle_trim_norm=point.throttle_norm)
    mono = simulate_closed_loop("complex", point, p, lambda t: 58.0 if t >= 1.0 - 1e-9 else 54.0,
                                lambda t: 0.0, duration_s=8.0)
    keys = ["airspeed_mps", "flight_path_rad", "altitude_m", "throttle_position_norm", "elevator_rad"]
    ref = np.column_stack([mono["time_s"]] + [mono[k] for k in keys])
    assert cosim.shape == ref.shape
    assert np.allclose(cosim[:, 0], ref[:, 0], atol=1e-12)
    assert np.abs(cosim[:, 1] - ref[:, 1]).max() < 1e-7      # m/s
    assert np.abs(cosim[:, 2] - ref[:, 2]).max() < 1e-9      # rad
    assert np.abs(cosim[:, 3] - ref[:, 3]).max() < 1e-6      # m
    assert np.abs(cosim[:, 4] - ref[:, 4]).max() < 1e-7
    assert ref[-1, 1] - ref[0, 1] > 3.0                      # the step really happened
