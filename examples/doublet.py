"""Drive the flight-path reference from a Python function: a 1 degree doublet
(+1 deg for 3 s, then -1 deg for 3 s, then level) on the trimmed cruise, and step
the system by hand to watch the altitude between steps.

    python examples/doublet.py [--fmus DIR] [--out DIR]
"""
import math

import cruisefmu
from _common import ROOT, options

args = options(__doc__)


def doublet(t_s: float) -> float:
    """Flight-path reference in rad: +1 deg on 2..5 s, -1 deg on 5..8 s, else 0."""
    if 2.0 <= t_s < 5.0:
        return math.radians(1.0)
    if 5.0 <= t_s < 8.0:
        return math.radians(-1.0)
    return 0.0


scenario = cruisefmu.load_scenario(ROOT / "scenarios" / "cruise.toml", fmu_dir=args.fmus)
signals = {"autopilot.flight_path_ref_rad": doublet}

# one call: the whole run as arrays
result = cruisefmu.simulate(scenario, stop_time=14.0, signals=signals)
gamma_deg = [math.degrees(g) for g in result["airframe.flight_path_rad"]]
print(f"{result.status}: gamma from {min(gamma_deg):.2f} to {max(gamma_deg):.2f} deg")
result.plot(["airframe.flight_path_rad", "airframe.altitude_m", "airframe.airspeed_mps",
             "autopilot.elevator_cmd_rad"], path=args.out / "doublet.png",
            title="Flight-path doublet from a Python function")
print(f"figure: {args.out / 'doublet.png'}")

# by hand: step to each second and read the altitude in between
with cruisefmu.open_system(scenario, stop_time=14.0, signals=signals) as system:
    start_m = system.get("airframe.altitude_m")
    for t in range(2, 15, 3):
        system.simulate_until(float(t))
        print(f"t = {system.time_s:5.2f} s: altitude {system.get('airframe.altitude_m') - start_m:+7.3f} m"
              f" from the start, gamma {math.degrees(system.get('airframe.flight_path_rad')):+.3f} deg")
