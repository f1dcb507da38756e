"""Runs every model function of components/ (not the slaves) on fixed inputs and prints
the results as JSON: tests/test_stdlib_models.py runs it under each CPython on the
machine, isolated (``-I -S``: no site-packages) with numpy and scipy made unimportable,
and compares the outputs.

    python -I -S tests/model_check.py REPO_ROOT
"""
import importlib.abc
import json
import sys

THIRD_PARTY = ("numpy", "scipy", "pythonfmu", "fmpy", "control", "matplotlib")


class _Refuse(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in THIRD_PARTY:
            raise ImportError(f"model_check: {name} is hidden (the models need the standard "
                              "library only)")
        return None


def run() -> dict:
    from components import actuators, aerodynamics, airframe as af, atmosphere, autopilot
    from components import engines, integrator, ports
    out = {"python": list(sys.version_info[:3])}
    heights = [-2000.0, 0.0, 2438.0, 7000.0, 11000.0, 20000.0, 50000.0, 84000.0]
    out["atmosphere"] = [[atmosphere.density(h), *atmosphere.temperature_and_pressure(h)]
                         for h in heights]
    out["power_altitude_factor"] = [atmosphere.power_altitude_factor(h) for h in heights[:5]]
    aero = aerodynamics.AeroCoefficients()
    out["aerodynamics"] = list(aerodynamics.coefficients(aero, 0.05, 0.01, 0.002, 0.01, -0.003,
                                                         -0.04, 0.01, 0.02))
    out["actuators"] = actuators.rates((actuators.ELEVATOR, actuators.AILERON, actuators.RUDDER),
                                       [0.0, 0.1, -0.1], [0.2, 0.0, -1.0])
    out["ports"] = [list(ports.names(ports.ENGINE_INPUTS)), list(ports.names(ports.AIRFRAME_OUTPUTS))]
    grid = [(0.7, v, h) for v in (0.0, 10.0, 33.3, 54.0, 90.0, 120.0)
            for h in (-2000.0, 0.0, 2438.0, 6100.0, 11000.0)]
    models = {"simple": engines.make_engine("simple"), "complex": engines.make_engine("complex"),
              "complex off the table": engines.make_engine("complex", propeller_diameter_m=0.92,
                                                           fit_advance_ratio_min=0.35)}
    out["engines"] = {name: [list(m.evaluate(*p)) for p in grid] for name, m in models.items()}
    # airframe with actuators, integrated 1 s
    params = af.AirframeParams()
    acts = (actuators.ELEVATOR, actuators.AILERON, actuators.RUDDER)
    x = af.state_from_flight(54.0, 0.02, 0.03, 2438.0, 0.01, 0.05, 0.3) + [-0.05, 0.01, 0.0]
    forces, moments = af.forces_and_moments(x, 420.0, -0.05, 0.01, 0.0, params)
    out["airframe"] = {"derivatives": af.derivatives(x, 420.0, -0.05, 0.01, 0.0, params),
                       "with actuators": af.derivatives_list(x, 420.0, (-0.06, 0.0, 0.01), params,
                                                             acts),
                       "air data": list(af.air_data(x)), "gamma": af.flight_path_angle(x),
                       "load factors": list(af.load_factors(x, forces, 420.0, params)),
                       "moments": list(moments)}
    out["integrated"] = integrator.advance(
        lambda t, s: af.derivatives_list(s, 420.0, (-0.06, 0.0, 0.01), params, acts),
        0.0, x, 1.0, 0.01)
    # the autopilot: compensators over 100 steps, the commands on the way
    p = autopilot.AutopilotParams(k_elevator_alpha=1.3, k_elevator_q=-0.16, k_throttle_airspeed=0.003)
    gamma, speed = autopilot.Compensator(*p.gamma_tf), autopilot.Compensator(*p.speed_tf)
    trace = []
    for k in range(100):
        m = autopilot.Measurements(54.0 + 0.01 * k, 0.02, 0.0, 0.0, 0.01, 0.0, 0.0, 0.03,
                                   0.01 - 0.0001 * k)
        e_g, e_v = 0.02 - m.flight_path_rad, 58.0 - m.airspeed_mps
        trace.append(list(autopilot.commands(p, m, 58.0, 0.02, gamma.output(e_g), speed.output(e_v))))
        autopilot.advance_compensators(p, m, 58.0, 0.02, gamma, speed, 0.01 if k < 50 else 0.05)
    out["autopilot"] = {"commands": trace, "states": [gamma.x, speed.x],
                        "zoh": list(autopilot.zoh(*autopilot.realize(*p.gamma_tf)[:2], 0.02))}
    return out


if __name__ == "__main__":
    sys.meta_path.insert(0, _Refuse())
    sys.path.insert(0, sys.argv[1])
    print(json.dumps(run()))
