"""A seeded Monte Carlo over the mass and the trim speed: 12 runs of the trimmed
cruise with the complex engine and a +2 m/s airspeed reference step at t = 1 s (a
Python function per case), FMU instances reused through an InstancePool; the spread
of the trim throttle, the speed reached and the altitude excursion.

    python examples/monte_carlo.py [--fmus DIR] [--out DIR]
"""
import numpy as np

import cruisefmu
from _common import ROOT, options

args = options(__doc__)
rng = np.random.default_rng(2016)          # seeded: the same cases every time
masses_kg = rng.uniform(170.0, 200.0, 12)
speeds_mps = rng.uniform(48.0, 60.0, 12)
base = cruisefmu.load_scenario(ROOT / "scenarios" / "cruise.toml", fmu_dir=args.fmus)


def speed_step(trim_mps: float):
    """The airspeed reference: the trim speed, +2 m/s from t = 1 s."""
    return lambda t_s: trim_mps + (2.0 if t_s >= 1.0 else 0.0)


rows = []
with cruisefmu.InstancePool() as pool:
    for mass_kg, speed_mps in zip(masses_kg, speeds_mps):
        scenario = base.with_initializer(base.initializer.replace(airspeed_mps=float(speed_mps)))
        r = cruisefmu.simulate(scenario, set={"airframe.mass_kg": float(mass_kg)}, stop_time=8.0,
                               signals={"autopilot.airspeed_ref_mps": speed_step(float(speed_mps))},
                               record=["airframe.altitude_m", "airframe.airspeed_mps"], pool=pool)
        h = r["airframe.altitude_m"]
        rows.append((mass_kg, speed_mps, r.state.initialization["throttle_norm"],
                     r["airframe.airspeed_mps"][-1] - speed_mps, float(np.max(np.abs(h - h[0]))),
                     r.status))

print(f"{'mass kg':>8}{'V0 m/s':>8}{'trim throttle':>15}{'dV at 8 s m/s':>15}"
      f"{'max |dH| m':>12}  status")
for mass_kg, speed_mps, throttle, dv, dh, status in rows:
    print(f"{mass_kg:>8.1f}{speed_mps:>8.2f}{throttle:>15.4f}{dv:>15.3f}{dh:>12.3f}  {status}")
throttles = np.array([r[2] for r in rows])
print(f"trim throttle: mean {throttles.mean():.4f}, std {throttles.std():.4f}, "
      f"min {throttles.min():.4f}, max {throttles.max():.4f}")

from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

fig = Figure(figsize=(6, 4), layout="constrained")
FigureCanvasAgg(fig)
ax = fig.subplots()
points = ax.scatter(speeds_mps, throttles, c=masses_kg, cmap="viridis")
fig.colorbar(points, ax=ax, label="mass [kg]")
ax.set_xlabel("trim airspeed [m/s]")
ax.set_ylabel("trim throttle [1]")
ax.grid(True, alpha=0.3)
path = args.out / "monte_carlo.png"
fig.savefig(path, dpi=110)
print(f"figure: {path}")
