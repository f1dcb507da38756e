"""Swap the engine FMU and compare: the paper's velocity step (54 -> 58 m/s) flown with
the complex and the simple engine, the same autopilot design, one figure.

    python examples/swap_engine.py [--fmus DIR] [--out DIR]
"""
import numpy as np

import cruisefmu
from _common import ROOT, options

args = options(__doc__)
scenario = cruisefmu.load_scenario(ROOT / "scenarios" / "velocity_step.toml", fmu_dir=args.fmus)
fmus = scenario.instances["engine"].fmu.parent   # where the scenario's FMUs were found
results = {}
for engine in ("EngineComplex", "EngineSimple"):
    results[engine] = cruisefmu.simulate(scenario, swap={"engine": fmus / f"{engine}.fmu"},
                                         stop_time=15.0)

print(f"{'engine':<14}{'status':>10}{'V at 15 s m/s':>15}{'full throttle s':>17}"
      f"{'throttle at 15 s':>18}")
for engine, r in results.items():
    t, throttle = r.time_s, r["engine.throttle_position_norm"]
    full_s = float(np.sum(throttle > 0.999) * (t[1] - t[0]))
    print(f"{engine:<14}{r.status:>10}{r['airframe.airspeed_mps'][-1]:>15.3f}{full_s:>17.2f}"
          f"{throttle[-1]:>18.4f}")

from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

fig = Figure(figsize=(8, 6), layout="constrained")
FigureCanvasAgg(fig)
axes = fig.subplots(3, 1, sharex=True)
styles = {"EngineComplex": "-", "EngineSimple": "--"}
for engine, r in results.items():
    for ax, name in zip(axes, ("airframe.airspeed_mps", "engine.throttle_position_norm",
                               "engine.thrust_N")):
        ax.plot(r.time_s, r[name], styles[engine], label=engine)
        ax.set_ylabel(f"{name}\n[{r.units[name]}]", fontsize=8)
        ax.grid(True, alpha=0.3)
axes[0].axhline(58.0, color="gray", lw=0.8, ls=":", label="reference")
axes[0].legend()
axes[-1].set_xlabel("time [s]")
fig.suptitle("Velocity step: complex vs simple engine")
path = args.out / "swap_engine.png"
fig.savefig(path, dpi=110)
print(f"figure: {path}")
