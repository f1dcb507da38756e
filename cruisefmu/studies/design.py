"""Cruise autopilot design (paper section IV, Fig. 1, Eqs 32-38).

1. trim and linearize the aircraft (any engine: a model by name or an FMU);
2. longitudinal model in measured coordinates y = [V, alpha, q, theta];
3. stability augmentation by LQR: Q = H^T H over the tracked outputs
   (V, gamma = theta - alpha, each weighted), R = I (Eqs 32-37); u = v - K y;
4. outer loops of Fig. 1 with the Eq. 38 structure:
   Tf_gamma = k_g (s^2 + b1 s + b0) / (s (s + p_g))   (PI lead-lag, elevator)
   Tf_V     = k_V (s + z_V) / (s + p_V)                (lead-lag, throttle);
5. tuning of (k_g, k_V, LQR weights) by constrained optimization (scipy
   COBYLA, the paper used fmincon) on the closed-loop step responses of the
   linear model with actuators: overshoot, settling time, actuator use, and
   stability margins;
6. report gain and phase margins of both loops and the closed-loop poles.

The closed loop here is built from the same law as the Autopilot FMU
(``components.autopilot``), with the FMU's actuator time constants.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import control
import numpy as np
from scipy.optimize import minimize

from components import actuators
from components.autopilot import AutopilotParams

from ..flight.linearize import LinearModel, linearize
from ..flight.plant import Aircraft
from ..flight.trim import TrimPoint, trim

Y_NAMES = ("V", "alpha", "q", "theta")
U_NAMES = ("de", "dt")

# Eq. 38 as decoded (MODEL.md section 5), normalized: zeros and poles kept, gains tuned.
GAMMA_ZEROS = (2.1 / 22.5506, 1.339 / 22.5506)   # s^2 + b1 s + b0
GAMMA_POLE = 10.0
SPEED_ZERO = 6.7697 / 1.3
SPEED_POLE = 8.0


@dataclass(frozen=True)
class Tuning:
    """The tuned knobs; all gains of the autopilot follow from them."""
    gamma_gain: float = -2.0      # k_g, rad elevator per rad gamma error (negative: nose-up is -de)
    speed_gain: float = 0.5       # k_V, throttle per m/s error
    weight_speed: float = 0.3     # H row weight of V in Q = H^T H
    weight_gamma: float = 3.0     # H row weight of gamma
    gamma_b1: float = GAMMA_ZEROS[0]   # Tf_gamma numerator s^2 + b1 s + b0
    gamma_b0: float = GAMMA_ZEROS[1]


@dataclass(frozen=True)
class Criteria:
    """Constraints of the tuning (linear closed loop, unit steps)."""
    max_overshoot: float = 0.10
    min_decay_rate_per_s: float = 0.1         # slowest closed-loop pole: Re <= -this
    max_settling_gamma_s: float = 10.0
    max_settling_speed_s: float = 15.0
    min_gain_margin_dB: float = 6.0
    min_phase_margin_deg: float = 45.0
    max_elevator_per_gamma: float = 6.0       # peak |elevator| / gamma step size (rad/rad)
    max_throttle_per_speed: float = 1.0       # peak |throttle| for a 1 m/s speed step


def longitudinal_measured(model: LinearModel, point: TrimPoint):
    """(A, B) of the longitudinal model in y = [V, alpha, q, theta], inputs [de, dt]."""
    sub = model.subset(("u_mps", "w_mps", "q_radps", "theta_rad"), ("elevator_rad", "throttle_norm"))
    u0 = point.airspeed_mps * math.cos(point.alpha_rad)
    w0 = point.airspeed_mps * math.sin(point.alpha_rad)
    v = point.airspeed_mps
    T = np.array([[u0 / v, w0 / v, 0, 0], [-w0 / v ** 2, u0 / v ** 2, 0, 0],
                  [0, 0, 1, 0], [0, 0, 0, 1]])
    Ti = np.linalg.inv(T)
    return T @ sub.A @ Ti, T @ sub.B


def lqr_gains(A, B, tuning: Tuning) -> np.ndarray:
    """Eqs 32-37: K = R^-1 B^T P with Q = H^T H, R = I; returns 2x4 (rows de, dt)."""
    H = np.array([[tuning.weight_speed, 0, 0, 0], [0, -tuning.weight_gamma, 0, tuning.weight_gamma]])
    K, _, _ = control.lqr(A, B, H.T @ H + 1e-9 * np.eye(4), np.eye(2))
    return np.asarray(K)


def autopilot_params(point: TrimPoint, K: np.ndarray, tuning: Tuning) -> AutopilotParams:
    b1, b0 = tuning.gamma_b1, tuning.gamma_b0
    kg, kv = tuning.gamma_gain, tuning.speed_gain
    gains = {f"k_{u}_{y}": float(K[i, j]) for i, u in enumerate(("elevator", "throttle"))
             for j, y in enumerate(("airspeed", "alpha", "q", "theta"))}
    return replace(AutopilotParams(), airspeed_trim_mps=point.airspeed_mps,
                   alpha_trim_rad=point.alpha_rad, theta_trim_rad=point.theta_rad,
                   elevator_trim_rad=point.elevator_rad, throttle_trim_norm=point.throttle_norm,
                   gamma_num_2=kg, gamma_num_1=kg * b1, gamma_num_0=kg * b0,
                   gamma_den_2=1.0, gamma_den_1=GAMMA_POLE, gamma_den_0=0.0,
                   speed_num_1=kv, speed_num_0=kv * SPEED_ZERO, speed_den_1=1.0,
                   speed_den_0=SPEED_POLE, **gains)


# The co-simulation feeds the commands back one communication step (0.01 s) late
# and holds them over the step: about 1.5 steps of delay, modelled by a Pade
# approximation in each actuator channel. It is what makes the gain margins finite.
LOOP_DELAY_S = 0.015


def _actuator(tau: float, delay_s: float, name: str, u: str):
    num, den = control.pade(delay_s, 2) if delay_s > 0 else ([1.0], [1.0])
    return control.tf2ss(control.tf([1], [tau, 1]) * control.tf(num, den), inputs=f"{u}_c",
                         outputs=u, name=name)


def closed_loop(A, B, p: AutopilotParams, elevator_tau=actuators.ELEVATOR.time_constant_s,
                throttle_tau=actuators.THROTTLE.time_constant_s, open_at: str | None = None,
                delay_s: float = LOOP_DELAY_S):
    """Linear closed loop of Fig. 1 with actuators, inputs [V_ref, gamma_ref].

    With ``open_at`` = 'de' or 'dt' that actuator command is cut: the system has
    an extra input '<u>_in' (into the actuator) and output '<u>_cmd' (from the
    controller), for loop-at-a-time margins."""
    plant = control.ss(A, B, np.eye(4), np.zeros((4, 2)), inputs=list(U_NAMES),
                       outputs=list(Y_NAMES), name="plant")
    act_e = _actuator(elevator_tau, delay_s, "act_e", "de")
    act_t = _actuator(throttle_tau, delay_s, "act_t", "dt")
    (n_g, d_g), (n_v, d_v) = p.gamma_tf, p.speed_tf
    comp_g = control.tf2ss(control.tf(n_g, d_g), inputs="e_g", outputs="v_e", name="comp_g")
    comp_v = control.tf2ss(control.tf(n_v, d_v), inputs="e_V", outputs="v_t", name="comp_v")
    K = p.gains()
    # controller statics: e_g = g_ref - (theta - alpha); e_V = V_ref - V;
    # u_cmd = v - K [V - V_ref, alpha, q, theta - g_ref]
    D = np.zeros((4, 8))  # outputs e_g, e_V, de_cmd, dt_cmd ; inputs V_ref, g_ref, V, alpha, q, theta, v_e, v_t
    D[0, 1], D[0, 5], D[0, 3] = 1.0, -1.0, 1.0
    D[1, 0], D[1, 2] = 1.0, -1.0
    for row, ui in ((2, 0), (3, 1)):
        k = K[ui]
        D[row, 2:6] = -k
        D[row, 0] += k[0]
        D[row, 1] += k[3]
        D[row, 6 + ui] = 1.0
    statics = control.ss([], [], [], D, inputs=["V_ref", "g_ref", *Y_NAMES, "v_e", "v_t"],
                         outputs=["e_g", "e_V", "de_cmd", "dt_cmd"], name="law")
    gamma = control.ss([], [], [], np.array([[0, -1, 0, 1]]), inputs=list(Y_NAMES),
                       outputs=["gamma"], name="gamma")
    connections = [["plant.de", "act_e.de"], ["plant.dt", "act_t.dt"],
                   ["comp_g.e_g", "law.e_g"], ["comp_v.e_V", "law.e_V"],
                   ["law.v_e", "comp_g.v_e"], ["law.v_t", "comp_v.v_t"]]
    connections += [[f"law.{y}", f"plant.{y}"] for y in Y_NAMES]
    connections += [[f"gamma.{y}", f"plant.{y}"] for y in Y_NAMES]
    inplist, inputs = ["law.V_ref", "law.g_ref"], ["V_ref", "g_ref"]
    outlist = ["plant.V", "gamma.gamma", "act_e.de", "act_t.dt", "plant.alpha", "plant.theta"]
    outputs = ["V", "gamma", "de", "dt", "alpha", "theta"]
    for u, act in (("de", "act_e"), ("dt", "act_t")):
        if open_at == u:
            inplist.append(f"{act}.{u}_c")
            inputs.append(f"{u}_in")
            outlist.append(f"law.{u}_cmd")
            outputs.append(f"{u}_cmd")
        else:
            connections.append([f"{act}.{u}_c", f"law.{u}_cmd"])
    return control.interconnect([plant, act_e, act_t, comp_g, comp_v, statics, gamma],
                                connections=connections, inplist=inplist, outlist=outlist,
                                inputs=inputs, outputs=outputs, check_unused=False)


@dataclass(frozen=True)
class StepMetrics:
    overshoot: float
    rise_time_s: float
    settling_time_s: float
    final_error: float
    peak_elevator_rad: float
    peak_throttle: float
    peak_cross_coupling: float   # peak |other tracked output| (rad per m/s, or m/s per rad)


def step_metrics(sys, input_index: int, output_index: int, t_final: float = 40.0) -> StepMetrics:
    t = np.linspace(0.0, t_final, 2001)
    resp = control.forced_response(sys, t, np.outer(np.eye(sys.ninputs)[input_index], np.ones_like(t)))
    y = resp.outputs[output_index]
    final = 1.0
    err = np.abs(y - final)
    outside = np.nonzero(err > 0.02)[0]
    settling = t[outside[-1]] if outside.size else 0.0
    above = np.nonzero(y >= 0.9)[0]
    rise = t[above[0]] - t[np.nonzero(y >= 0.1)[0][0]] if above.size else math.inf
    cross = resp.outputs[1 - output_index]
    return StepMetrics(float(max(0.0, y.max() - final)), float(rise), float(settling),
                       float(y[-1] - final), float(np.abs(resp.outputs[2]).max()),
                       float(np.abs(resp.outputs[3]).max()), float(np.abs(cross).max()))


@dataclass(frozen=True)
class LoopMargins:
    gain_margin_dB: float
    phase_margin_deg: float
    gain_crossover_radps: float
    phase_crossover_radps: float


def loop_margins(A, B, p: AutopilotParams, loop: str) -> LoopMargins:
    """Margins of one loop broken at its actuator command, the other closed."""
    sys = closed_loop(A, B, p, open_at=loop)
    i_in, i_out = sys.input_labels.index(f"{loop}_in"), sys.output_labels.index(f"{loop}_cmd")
    L = -control.ss2tf(sys[i_out, i_in])
    gm, pm, w_phase, w_gain = control.margin(L)  # gm at the phase crossover, pm at the gain crossover
    gm_db = 20 * math.log10(gm) if gm and np.isfinite(gm) and 0 < gm < 1e5 else math.inf
    return LoopMargins(gm_db, float(pm), float(w_gain), float(w_phase) if gm_db < math.inf else math.nan)


@dataclass
class Design:
    engine: str
    point: TrimPoint
    tuning: Tuning
    params: AutopilotParams
    gamma_step: StepMetrics
    speed_step: StepMetrics
    gamma_margins: LoopMargins
    speed_margins: LoopMargins
    poles: list = field(default_factory=list)
    optimizer: dict = field(default_factory=dict)


def evaluate(A, B, point: TrimPoint, tuning: Tuning):
    K = lqr_gains(A, B, tuning)
    p = autopilot_params(point, K, tuning)
    sys = closed_loop(A, B, p)
    poles = np.linalg.eigvals(sys.A) if sys.nstates else np.array([])
    return p, sys, poles


def _constraints(A, B, point, c: Criteria):
    cache = {}

    def metrics(z):
        key = tuple(np.round(z, 12))
        if key not in cache:
            tuning = _tuning(z)
            p, sys, poles = evaluate(A, B, point, tuning)
            stable = float(-np.max(poles.real))
            if stable <= 0:
                cache[key] = None
            else:
                g = step_metrics(sys, 1, 1)
                v = step_metrics(sys, 0, 0)
                mg, mv = loop_margins(A, B, p, "de"), loop_margins(A, B, p, "dt")
                cache[key] = (stable, g, v, mg, mv)
        return cache[key]
    return metrics


def _tuning(z) -> Tuning:
    return Tuning(-math.exp(z[0]), *np.exp(z[1:6]).tolist())


# COBYLA is local: the design runs from each of these and keeps the best feasible result.
STARTS = (Tuning(), Tuning(gamma_gain=-3.0, speed_gain=1.0, weight_speed=0.05, weight_gamma=1.0),
          Tuning(gamma_gain=-1.5, speed_gain=1.5, weight_speed=0.02, weight_gamma=4.0,
                 gamma_b1=0.3, gamma_b0=0.3))


def design(aircraft: Aircraft, engine: str, airspeed_mps: float = 54.0, altitude_m: float = 2438.0,
           criteria: Criteria = Criteria(), starts=STARTS, maxiter: int = 200) -> Design:
    point = trim(aircraft, airspeed_mps, altitude_m)
    A, B = longitudinal_measured(linearize(aircraft, point), point)
    metrics = _constraints(A, B, point, criteria)
    c = criteria

    def cost(z):
        m = metrics(z)
        if m is None:
            return 1e3
        _, g, v, _, _ = m
        return g.settling_time_s / c.max_settling_gamma_s + v.settling_time_s / c.max_settling_speed_s \
            + 5 * (g.overshoot + v.overshoot) + 10 * (abs(g.final_error) + abs(v.final_error)) \
            + v.peak_cross_coupling / math.radians(1.0) + g.peak_cross_coupling / math.degrees(2.0)

    def con(z):
        m = metrics(z)
        if m is None:
            return [-1.0] * 9
        stable, g, v, mg, mv = m
        return [stable - c.min_decay_rate_per_s,
                c.max_overshoot - g.overshoot, c.max_overshoot - v.overshoot,
                c.max_settling_gamma_s - g.settling_time_s, c.max_settling_speed_s - v.settling_time_s,
                min(mg.gain_margin_dB, mv.gain_margin_dB, 60) - c.min_gain_margin_dB,
                min(mg.phase_margin_deg, mv.phase_margin_deg) - c.min_phase_margin_deg,
                c.max_elevator_per_gamma - g.peak_elevator_rad,
                c.max_throttle_per_speed - v.peak_throttle]

    best, best_key, evaluations = None, None, 0
    for start in starts:
        z0 = np.log([-start.gamma_gain, start.speed_gain, start.weight_speed, start.weight_gamma,
                     start.gamma_b1, start.gamma_b0])
        res = minimize(cost, z0, method="COBYLA", constraints=[{"type": "ineq", "fun": con}],
                       options={"maxiter": maxiter, "rhobeg": 0.5, "tol": 1e-4})
        evaluations += int(res.nfev)
        violation = max(0.0, -min(con(res.x)))
        key = (violation > 1e-6, violation, float(res.fun))
        if best is None or key < best_key:
            best, best_key = res, key
    res = best
    tuning = _tuning(res.x)
    p, sys, poles = evaluate(A, B, point, tuning)
    g, v = step_metrics(sys, 1, 1), step_metrics(sys, 0, 0)
    return Design(engine, point, tuning, p, g, v, loop_margins(A, B, p, "de"),
                  loop_margins(A, B, p, "dt"), sorted(poles.tolist(), key=lambda z: z.real),
                  {"success": bool(res.success), "message": str(res.message),
                   "evaluations": evaluations, "starts": len(starts), "cost": float(res.fun),
                   "constraints_met": bool(min(con(res.x)) >= -1e-6)})


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else repr(v))
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def design_record(d: Design) -> dict:
    """Everything the report needs, JSON-ready."""
    return {"engine": d.engine, "trim": d.point.as_dict(), "tuning": asdict(d.tuning),
            "gamma_step": asdict(d.gamma_step), "speed_step": asdict(d.speed_step),
            "gamma_loop_margins": asdict(d.gamma_margins), "speed_loop_margins": asdict(d.speed_margins),
            "closed_loop_poles": [[z.real, z.imag] for z in d.poles], "optimizer": d.optimizer}


def write_design(d: Design, path) -> None:
    """The design as a parameter file for the Autopilot FMU ([parameters]) plus a report table."""
    from pathlib import Path
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# Autopilot design for the {d.engine} engine, written by `cruisefmu design`.",
             "# [parameters] are the Autopilot FMU's parameters (scenario: parameter_file = ...).",
             "", "[parameters]"]
    lines += [f"{k} = {_toml_value(float(v))}" for k, v in asdict(d.params).items()]
    rec = design_record(d)
    lines += ["", "[design]", f"engine = {_toml_value(d.engine)}",
              f"airspeed_mps = {_toml_value(d.point.airspeed_mps)}",
              f"altitude_m = {_toml_value(d.point.altitude_m)}"]
    for table in ("tuning", "gamma_step", "speed_step", "gamma_loop_margins", "speed_loop_margins",
                  "optimizer"):
        lines += ["", f"[design.{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in rec[table].items()]
    lines += ["", "[design.closed_loop_poles]",
              "real = [" + ", ".join(repr(z[0]) for z in rec["closed_loop_poles"]) + "]",
              "imag = [" + ", ".join(repr(z[1]) for z in rec["closed_loop_poles"]) + "]", ""]
    path.write_text("\n".join(lines), encoding="utf-8")
