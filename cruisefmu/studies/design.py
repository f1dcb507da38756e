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
from scipy.linalg import expm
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
    # factor on the LQR's speed-error-to-elevator gain K_e,V: 0 (the design's choice)
    # decouples the speed error from the elevator, so a speed step does not pitch the nose
    # down to gain speed; the elevator follows the speed change instead (trim_gradient_gain)
    speed_elevator_factor: float = 0.0


@dataclass(frozen=True)
class Criteria:
    """Constraints of the tuning (linear closed loop; unit steps, and the paper's velocity step)."""
    max_overshoot: float = 0.10
    # slowest closed-loop pole: Re <= -this; 0.05 (time constant 20 s), not 0.1: with the
    # speed error decoupled from the elevator a slow real mode sits near -0.08 1/s whatever
    # the compensator gains; the settling constraints bound what it does to the responses
    min_decay_rate_per_s: float = 0.05
    max_settling_gamma_s: float = 10.0
    max_settling_speed_s: float = 15.0
    min_gain_margin_dB: float = 6.0           # both loops
    min_phase_margin_deg: float = 45.0        # both loops
    min_gamma_phase_margin_deg: float = 60.0  # the flight-path loop (paper: 60.8 deg)
    min_gamma_gain_margin_dB: float = 20.0    # the flight-path loop (paper: 27.4 dB) ...
    target_gamma_gain_margin_dB: float = 27.4  # ... and the cost pulls it towards the paper's
    max_elevator_per_gamma: float = 6.0       # peak |elevator| / gamma step size (rad/rad)
    # peak |throttle| for a 1 m/s speed step: 1.5, not 1, since the command is limited at the
    # output and the paper wants the throttle saturated for more than 4 s in a 4 m/s step
    max_throttle_per_speed: float = 1.5
    # the paper's experiment 1 (V_ref + 4 m/s), linear plant, throttle command limited to 0..1:
    velocity_step_mps: float = 4.0
    max_velocity_step_gamma_deg: float = 0.3  # paper Fig. 3: gamma axis within +-0.3 deg
    max_velocity_step_altitude_m: float = 1.0  # paper Fig. 3: height within 1 m
    min_velocity_step_full_throttle_s: float = 4.0  # paper: "full throttle for more than 4 s"

    @classmethod
    def for_engine(cls, engine: str) -> "Criteria":
        """The paper's saturation ("the complex model holds full throttle for more than 4 s")
        is an observation about the complex engine: a design made with a simple engine
        (its name contains 'simple') has no full-throttle constraint."""
        if "simple" in engine.lower():
            return cls(min_velocity_step_full_throttle_s=0.0)
        return cls()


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


def trim_gradient(A, B) -> np.ndarray:
    """d[alpha, elevator, throttle]/dV of level steady flight, from the linear model in
    measured coordinates: A [dV, da, 0, da] + B [de, dt] = 0 (V', alpha', q' rows) with dV = 1."""
    M = np.column_stack([A[:3, 1] + A[:3, 3], B[:3, 0], B[:3, 1]])
    return np.linalg.solve(M, -A[:3, 0])


def trim_gradient_gain(A, B, K) -> float:
    """k_elevator_speed_change: the elevator that holds level flight at the new speed, with
    what the state feedback on alpha and theta already gives for the trim's alpha change.
    elevator -= k (V - V0) must add d(elevator)/dV + (K_alpha + K_theta) d(alpha)/dV per m/s."""
    d_alpha, d_elevator, _ = trim_gradient(A, B)
    return -float(d_elevator + (K[0, 1] + K[0, 3]) * d_alpha)


def autopilot_params(point: TrimPoint, K: np.ndarray, tuning: Tuning, A=None,
                     B=None) -> AutopilotParams:
    b1, b0 = tuning.gamma_b1, tuning.gamma_b0
    kg, kv = tuning.gamma_gain, tuning.speed_gain
    gains = {f"k_{u}_{y}": float(K[i, j]) for i, u in enumerate(("elevator", "throttle"))
             for j, y in enumerate(("airspeed", "alpha", "q", "theta"))}
    gains["k_elevator_airspeed"] *= tuning.speed_elevator_factor
    gains["k_elevator_speed_change"] = trim_gradient_gain(A, B, K) if A is not None else 0.0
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

    With ``open_at`` = 'de' or 'dt' (or both, as a tuple) that actuator command is
    cut: the system has an extra input '<u>_in' (into the actuator) and output
    '<u>_cmd' (from the controller), for loop-at-a-time margins."""
    opened = (open_at,) if isinstance(open_at, str) else tuple(open_at or ())
    plant = control.ss(A, B, np.eye(4), np.zeros((4, 2)), inputs=list(U_NAMES),
                       outputs=list(Y_NAMES), name="plant")
    act_e = _actuator(elevator_tau, delay_s, "act_e", "de")
    act_t = _actuator(throttle_tau, delay_s, "act_t", "dt")
    (n_g, d_g), (n_v, d_v) = p.gamma_tf, p.speed_tf
    comp_g = control.tf2ss(control.tf(n_g, d_g), inputs="e_g", outputs="v_e", name="comp_g")
    comp_v = control.tf2ss(control.tf(n_v, d_v), inputs="e_V", outputs="v_t", name="comp_v")
    K = np.array(p.gain_rows)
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
    D[2, 2] -= p.k_elevator_speed_change      # elevator on V - V_trim, no V_ref term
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
        if u in opened:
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


def _step_metrics(t, y, cross, elevator, throttle) -> StepMetrics:
    """Metrics of a unit step response y(t) (and the other outputs over it)."""
    final = 1.0
    outside = np.nonzero(np.abs(y - final) > 0.02)[0]
    settling = t[outside[-1]] if outside.size else 0.0
    above = np.nonzero(y >= 0.9)[0]
    rise = t[above[0]] - t[np.nonzero(y >= 0.1)[0][0]] if above.size else math.inf
    return StepMetrics(float(max(0.0, y.max() - final)), float(rise), float(settling),
                       float(y[-1] - final), float(np.abs(elevator).max()),
                       float(np.abs(throttle).max()), float(np.abs(cross).max()))


def step_metrics(sys, input_index: int, output_index: int, t_final: float = 40.0) -> StepMetrics:
    t = np.linspace(0.0, t_final, 2001)
    resp = control.forced_response(sys, t, np.outer(np.eye(sys.ninputs)[input_index], np.ones_like(t)))
    o = resp.outputs
    return _step_metrics(t, o[output_index], o[1 - output_index], o[2], o[3])


@dataclass(frozen=True)
class LoopMargins:
    gain_margin_dB: float
    phase_margin_deg: float
    gain_crossover_radps: float
    phase_crossover_radps: float


class LoopAnalysis:
    """The linear loop of one design, built once with both actuator commands cut and
    closed again in numpy: poles, steps, margins and the velocity step from one
    interconnection (the design evaluates hundreds of tunings)."""

    def __init__(self, A, B, p: AutopilotParams, point: TrimPoint, dt_s: float = 0.02):
        sys = closed_loop(A, B, p, open_at=("de", "dt"))
        self.M = tuple(np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
        self.i = {n: k for k, n in enumerate(sys.input_labels)}
        self.o = {n: k for k, n in enumerate(sys.output_labels)}
        cut = [self.i["de_in"], self.i["dt_in"]], [self.o["de_cmd"], self.o["dt_cmd"]]
        if np.any(self.M[3][np.ix_(cut[1], cut[0])]):
            raise ValueError("an actuator command feeds through from an actuator input")
        self.p, self.point, self.dt_s = p, point, dt_s

    def closing(self, loops):
        """(A, B, C, D) with the named loops ('de', 'dt') closed again."""
        A, B, C, D = self.M
        for loop in loops:
            iu, ic = self.i[f"{loop}_in"], self.o[f"{loop}_cmd"]
            bu, du, cc, dc = B[:, iu].copy(), D[:, iu].copy(), C[ic].copy(), D[ic].copy()
            A, B, C, D = A + np.outer(bu, cc), B + np.outer(bu, dc), C + np.outer(du, cc), D + np.outer(du, dc)
        return A, B, C, D

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.closing(("de", "dt"))[0])

    def margins(self, loop: str) -> LoopMargins:
        """Margins of one loop broken at its actuator command, the other closed."""
        other = "dt" if loop == "de" else "de"
        A, B, C, D = self.closing((other,))
        iu, ic = self.i[f"{loop}_in"], self.o[f"{loop}_cmd"]
        L = -control.ss2tf(control.ss(A, B[:, [iu]], C[[ic]], D[[ic]][:, [iu]]))
        gm, pm, w_phase, w_gain = control.margin(L)  # gm at the phase crossover, pm at the gain crossover
        gm_db = 20 * math.log10(gm) if gm and np.isfinite(gm) and 0 < gm < 1e5 else math.inf
        return LoopMargins(gm_db, float(pm), float(w_gain),
                           float(w_phase) if gm_db < math.inf else math.nan)

    def _discrete(self, A, B):
        n, m = B.shape
        big = np.zeros((n + m, n + m))
        big[:n, :n], big[:n, n:] = A * self.dt_s, B * self.dt_s
        e = expm(big)
        return e[:n, :n], e[:n, n:]

    def steps(self, t_final: float = 40.0) -> tuple[StepMetrics, StepMetrics]:
        """Unit steps of gamma_ref and V_ref: (gamma step, speed step) metrics."""
        A, B, C, D = self.closing(("de", "dt"))
        refs = [self.i["V_ref"], self.i["g_ref"]]
        Ad, Bd = self._discrete(A, B[:, refs])
        n = int(round(t_final / self.dt_s))
        o = self.o
        rows = [o["V"], o["gamma"], o["de"], o["dt"]]
        Y = _constant_input_response(Ad, Bd, C[rows], D[rows][:, refs], n)   # (n + 1, 4, 2)
        t = np.arange(n + 1) * self.dt_s
        v_step, g_step = Y[:, :, 0].T, Y[:, :, 1].T
        return (_step_metrics(t, g_step[1], g_step[0], g_step[2], g_step[3]),
                _step_metrics(t, v_step[0], v_step[1], v_step[2], v_step[3]))

    def velocity_step(self, step_mps: float, duration_s: float = 20.0) -> VelocityStep:
        """Speed reference step with the throttle command clipped to the autopilot's
        limits (the one nonlinearity that matters in this manoeuvre): the throttle loop
        is closed sample by sample through the clip; altitude is V0 times the integral
        of gamma."""
        A, B, C, D = self.closing(("de",))
        iv, iu = self.i["V_ref"], self.i["dt_in"]
        Ad, Bd = self._discrete(A, B[:, [iv, iu]])
        o, p, point = self.o, self.p, self.point
        rows = [o["gamma"], o["dt"], o["V"]]
        Cy, Dy = C[rows], D[rows][:, [iv, iu]]
        c_cmd, d_cmd = C[o["dt_cmd"]], D[o["dt_cmd"], iv] * step_mps
        lo = p.throttle_cmd_min_norm - point.throttle_norm
        hi = p.throttle_cmd_max_norm - point.throttle_norm
        n = int(round(duration_s / self.dt_s))
        X, raw, u = np.empty((n, A.shape[0])), np.empty(n), np.empty(n)
        x, b_ref, b_u = np.zeros(A.shape[0]), Bd[:, 0] * step_mps, Bd[:, 1]
        for k in range(n):
            r = float(c_cmd @ x) + d_cmd          # dt_cmd does not feed through from dt_in
            raw[k] = r
            u[k] = v = lo if r < lo else hi if r > hi else r
            x = Ad @ x + b_ref + b_u * v
            X[k] = x
        out = X @ Cy.T + np.outer(np.full(n, step_mps), Dy[:, 0]) + np.outer(u, Dy[:, 1])
        g = np.degrees(out[:, 0])
        h = np.cumsum(point.airspeed_mps * out[:, 0] * self.dt_s)
        full = float(np.count_nonzero(out[:, 1] + point.throttle_norm >= FULL_THROTTLE)) * self.dt_s
        return VelocityStep(float(min(0.0, g.min())), float(max(0.0, g.max())),
                            float(min(0.0, h.min())), float(max(0.0, h.max())), full,
                            float(step_mps - out[-1, 2]), float(point.throttle_norm + raw.max()))


def _constant_input_response(Ad, Bd, C, D, n: int) -> np.ndarray:
    """y_k = C x_k + D for x_0 = 0, x_k+1 = Ad x_k + Bd (unit inputs), k = 0..n, each
    input column separately: (n + 1, outputs, inputs). Closed form through the
    eigenvectors of Ad when they are well conditioned, else step by step."""
    lam, V = np.linalg.eig(Ad)
    if np.linalg.cond(V) < 1e10 and np.all(np.abs(1.0 - lam) > 1e-9):
        k = np.arange(n + 1)
        power = np.exp(k[:, None] * np.log(lam.astype(complex))[None, :])   # lam ** k, faster
        gain = (1.0 - power) / (1.0 - lam[None, :])                        # (n + 1, states)
        W = np.linalg.solve(V, Bd)                                           # (states, inputs)
        Y = np.tensordot(gain[:, :, None] * W[None], C @ V, axes=([1], [1]))  # (n + 1, in, out)
        return Y.real.transpose(0, 2, 1) + D[None, :, :]
    X, out = np.zeros(Bd.shape), np.empty((n + 1, C.shape[0], Bd.shape[1]))
    out[0] = D
    for k in range(n):
        X = Ad @ X + Bd
        out[k + 1] = C @ X + D
    return out


def loop_margins(A, B, p: AutopilotParams, loop: str) -> LoopMargins:
    """Margins of one loop broken at its actuator command, the other closed."""
    return LoopAnalysis(A, B, p, None).margins(loop)


@dataclass(frozen=True)
class VelocityStep:
    """The paper's experiment 1 on the linear closed loop, throttle command limited."""
    gamma_min_deg: float
    gamma_max_deg: float
    altitude_min_m: float
    altitude_max_m: float
    full_throttle_s: float
    final_speed_error_mps: float
    peak_throttle_command_unlimited: float   # what the law would command without its limit


FULL_THROTTLE = 0.999   # as cruisefmu.studies.experiments counts it


def velocity_step(A, B, point: TrimPoint, p: AutopilotParams, step_mps: float) -> VelocityStep:
    return LoopAnalysis(A, B, p, point).velocity_step(step_mps)


def bandwidths(sys) -> dict:
    """-3 dB bandwidths (rad/s) of V_ref -> V and gamma_ref -> gamma."""
    out, inp = sys.output_labels, sys.input_labels
    return {"speed_radps": float(control.bandwidth(sys[out.index("V"), inp.index("V_ref")])),
            "gamma_radps": float(control.bandwidth(sys[out.index("gamma"), inp.index("g_ref")]))}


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
    velocity_step: VelocityStep
    criteria: Criteria
    bandwidths: dict = field(default_factory=dict)
    poles: list = field(default_factory=list)
    optimizer: dict = field(default_factory=dict)


def evaluate(A, B, point: TrimPoint, tuning: Tuning):
    K = lqr_gains(A, B, tuning)
    p = autopilot_params(point, K, tuning, A, B)
    sys = closed_loop(A, B, p)
    poles = np.linalg.eigvals(sys.A) if sys.nstates else np.array([])
    return p, sys, poles


@dataclass(frozen=True)
class _Evaluation:
    stable: float
    gamma: StepMetrics
    speed: StepMetrics
    gamma_margins: LoopMargins
    speed_margins: LoopMargins
    velocity: VelocityStep


def _metrics(A, B, point, c: Criteria):
    cache = {}

    def metrics(z):
        key = tuple(np.round(z, 12))
        if key not in cache:
            tuning = _tuning(z)
            p = autopilot_params(point, lqr_gains(A, B, tuning), tuning, A, B)
            loop = LoopAnalysis(A, B, p, point)
            stable = float(-np.max(loop.poles().real))
            if stable <= 0:
                cache[key] = None
            else:
                cache[key] = _Evaluation(stable, *loop.steps(), loop.margins("de"),
                                         loop.margins("dt"), loop.velocity_step(c.velocity_step_mps))
        return cache[key]
    return metrics


CONSTRAINT_MARGIN = 0.005   # the optimizer's constraints are this much tighter than the criteria
CONSTRAINT_NAMES = ("decay rate", "gamma overshoot", "speed overshoot", "gamma settling",
                    "speed settling", "gain margins", "phase margins", "gamma loop phase margin",
                    "gamma loop gain margin", "elevator per gamma", "throttle per speed",
                    "velocity step gamma", "velocity step altitude", "velocity step full throttle")


def constraint_values(m: _Evaluation | None, c: Criteria) -> dict:
    """Each constraint as a value >= 0 when met (name -> value)."""
    if m is None:
        return dict.fromkeys(CONSTRAINT_NAMES, -1.0)
    g, v, mg, mv, vs = m.gamma, m.speed, m.gamma_margins, m.speed_margins, m.velocity
    return {
        # relative to the limit where the natural unit is small (COBYLA weighs raw values)
        "decay rate": m.stable / c.min_decay_rate_per_s - 1.0,
        "gamma overshoot": (c.max_overshoot - g.overshoot) / c.max_overshoot,
        "speed overshoot": (c.max_overshoot - v.overshoot) / c.max_overshoot,
        "gamma settling": c.max_settling_gamma_s - g.settling_time_s,
        "speed settling": c.max_settling_speed_s - v.settling_time_s,
        "gain margins": min(mg.gain_margin_dB, mv.gain_margin_dB, 60) - c.min_gain_margin_dB,
        "phase margins": min(mg.phase_margin_deg, mv.phase_margin_deg) - c.min_phase_margin_deg,
        "gamma loop phase margin": mg.phase_margin_deg - c.min_gamma_phase_margin_deg,
        "gamma loop gain margin": min(mg.gain_margin_dB, 60) - c.min_gamma_gain_margin_dB,
        "elevator per gamma": c.max_elevator_per_gamma - g.peak_elevator_rad,
        "throttle per speed": c.max_throttle_per_speed - v.peak_throttle,
        "velocity step gamma": (c.max_velocity_step_gamma_deg
                                - max(-vs.gamma_min_deg, vs.gamma_max_deg)) / 0.1,
        "velocity step altitude": c.max_velocity_step_altitude_m
        - max(-vs.altitude_min_m, vs.altitude_max_m),
        "velocity step full throttle": vs.full_throttle_s - c.min_velocity_step_full_throttle_s,
    }


def _tuning(z) -> Tuning:
    return Tuning(-math.exp(z[0]), *np.exp(z[1:6]).tolist())


def _z(t: Tuning) -> np.ndarray:
    return np.log([-t.gamma_gain, t.speed_gain, t.weight_speed, t.weight_gamma, t.gamma_b1,
                   t.gamma_b0])


# COBYLA is local: the design runs from each of these and keeps the best feasible result
# (deterministic: fixed starts, no random numbers).
STARTS = (Tuning(), Tuning(gamma_gain=-3.0, speed_gain=1.0, weight_speed=0.05, weight_gamma=1.0),
          Tuning(gamma_gain=-1.5, speed_gain=1.5, weight_speed=0.02, weight_gamma=4.0,
                 gamma_b1=0.3, gamma_b0=0.3),
          Tuning(gamma_gain=-2.5, speed_gain=1.7, weight_speed=0.014, weight_gamma=1.6,
                 gamma_b1=0.1, gamma_b0=0.6),
          Tuning(gamma_gain=-4.0, speed_gain=2.5, weight_speed=0.01, weight_gamma=3.0,
                 gamma_b1=0.5, gamma_b0=1.0))


def _stderr(message: str) -> None:
    import sys
    print(message, file=sys.stderr, flush=True)


def design(aircraft: Aircraft, engine: str, airspeed_mps: float = 54.0, altitude_m: float = 2438.0,
           criteria: Criteria | None = None, starts=STARTS, maxiter: int = 150,
           polish_iterations: int = 300, log=_stderr) -> Design:
    """Tune the autopilot; ``log`` gets one line per stage (None: silent)."""
    log = log or (lambda message: None)
    criteria = criteria or Criteria.for_engine(engine)
    log(f"design ({engine}): trim and linearize at {airspeed_mps:g} m/s, {altitude_m:g} m")
    point = trim(aircraft, airspeed_mps, altitude_m)
    A, B = longitudinal_measured(linearize(aircraft, point), point)
    metrics = _metrics(A, B, point, criteria)
    c = criteria

    def cost(z):
        m = metrics(z)
        if m is None:
            return 1e3
        g, v = m.gamma, m.speed
        return g.settling_time_s / c.max_settling_gamma_s + v.settling_time_s / c.max_settling_speed_s \
            + 5 * (g.overshoot + v.overshoot) + 10 * (abs(g.final_error) + abs(v.final_error)) \
            + v.peak_cross_coupling / math.radians(1.0) + g.peak_cross_coupling / math.degrees(2.0) \
            + abs(m.gamma_margins.gain_margin_dB - c.target_gamma_gain_margin_dB) / 10.0

    def con(z):  # tightened by a small margin: COBYLA ends on active constraints within ~1e-3
        return [v - CONSTRAINT_MARGIN for v in constraint_values(metrics(z), c).values()]

    def violation_of(z):
        return max(0.0, -min(constraint_values(metrics(z), c).values()))

    def run(z0, rhobeg, iterations):
        res = minimize(cost, z0, method="COBYLA", constraints=[{"type": "ineq", "fun": con}],
                       options={"maxiter": iterations, "rhobeg": rhobeg, "tol": 1e-4})
        violation = violation_of(res.x)
        return res, (violation > 1e-6, violation, float(res.fun))

    def report(what, res, key):
        m = metrics(res.x)
        unmet = [k for k, v in constraint_values(m, c).items() if v < -1e-6]
        log(f"design ({engine}): {what}: cost {key[2]:.3f}, constraint violation {key[1]:.3g}"
            + (f" ({', '.join(unmet)})" if unmet else "")
            + (f", flight-path loop {m.gamma_margins.gain_margin_dB:.1f} dB / "
               f"{m.gamma_margins.phase_margin_deg:.1f} deg" if m else ""))

    best, best_key, evaluations = None, None, 0
    for k, start in enumerate(starts, 1):
        res, key = run(_z(start), 0.5, maxiter)
        evaluations += int(res.nfev)
        report(f"start {k}/{len(starts)}", res, key)
        if best is None or key < best_key:
            best, best_key = res, key
    # polish the best start with a smaller trust region: the constraints of the velocity
    # step are active at the optimum and the first pass often ends just outside them
    res, key = run(best.x, 0.1, polish_iterations)
    evaluations += int(res.nfev)
    report("polish", res, key)
    if key < best_key:
        best, best_key = res, key
    res = best
    tuning = _tuning(res.x)
    p, sys, poles = evaluate(A, B, point, tuning)
    m = metrics(res.x)
    values = constraint_values(m, c)
    log(f"design ({engine}): done, {evaluations} evaluations")
    return Design(engine, point, tuning, p, m.gamma, m.speed, m.gamma_margins, m.speed_margins,
                  m.velocity, c, bandwidths(sys), sorted(poles.tolist(), key=lambda z: z.real),
                  {"success": bool(res.success), "message": str(res.message),
                   "evaluations": evaluations, "starts": len(starts), "cost": float(res.fun),
                   "constraints_met": bool(min(values.values()) >= -1e-6),
                   "unmet": [k for k, v in values.items() if v < -1e-6]})


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else repr(v))
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def design_record(d: Design) -> dict:
    """Everything the report needs, JSON-ready."""
    return {"engine": d.engine, "trim": d.point.as_dict(), "tuning": asdict(d.tuning),
            "gamma_step": asdict(d.gamma_step), "speed_step": asdict(d.speed_step),
            "gamma_loop_margins": asdict(d.gamma_margins), "speed_loop_margins": asdict(d.speed_margins),
            "velocity_step": asdict(d.velocity_step), "bandwidths": d.bandwidths,
            "criteria": asdict(d.criteria), "closed_loop_poles": [[z.real, z.imag] for z in d.poles], "optimizer": d.optimizer}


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
                  "velocity_step", "bandwidths", "criteria", "optimizer"):
        lines += ["", f"[design.{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in rec[table].items()]
    lines += ["", "[design.closed_loop_poles]",
              "real = [" + ", ".join(repr(z[0]) for z in rec["closed_loop_poles"]) + "]",
              "imag = [" + ", ".join(repr(z[1]) for z in rec["closed_loop_poles"]) + "]", ""]
    path.write_text("\n".join(lines), encoding="utf-8")


def read_design_record(path) -> dict:
    """The [design.*] tables of a design file in the layout of ``design_record``."""
    import tomllib
    from pathlib import Path
    doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    d = doc["design"]
    rec = {k: v for k, v in d.items() if isinstance(v, dict)}
    rec["engine"] = d["engine"]
    poles = rec.pop("closed_loop_poles")
    rec["closed_loop_poles"] = [list(z) for z in zip(poles["real"], poles["imag"])]
    rec["parameters"] = doc["parameters"]
    return rec


# ------------------------------------------------------------------ docs/design.md, generated
DOC_BEGIN = "<!-- BEGIN generated by `python -m cruisefmu.studies.design docs` from scenarios/designs -->"
DOC_END = "<!-- END generated -->"
CRITERIA_TEXT = {
    "min_decay_rate_per_s": ("slowest closed-loop pole, Re <=", "-{} 1/s"),
    "max_overshoot": ("overshoot of unit steps of each reference <=", "{:.0%}"),
    "max_settling_gamma_s": ("settling (2 %) of a flight-path step <=", "{} s"),
    "max_settling_speed_s": ("settling (2 %) of an airspeed step <=", "{} s"),
    "min_gain_margin_dB": ("gain margin of each loop >=", "{} dB"),
    "min_phase_margin_deg": ("phase margin of each loop >=", "{} deg"),
    "min_gamma_phase_margin_deg": ("phase margin of the flight-path loop >=", "{} deg"),
    "min_gamma_gain_margin_dB": ("gain margin of the flight-path loop >=", "{} dB"),
    "target_gamma_gain_margin_dB": ("flight-path gain margin pulled towards (cost)", "{} dB"),
    "max_elevator_per_gamma": ("peak elevator per flight-path step <=", "{} rad/rad"),
    "max_throttle_per_speed": ("peak throttle per 1 m/s airspeed step <=", "{}"),
    "velocity_step_mps": ("velocity step (linear, throttle command limited)", "+{} m/s"),
    "max_velocity_step_gamma_deg": ("  flight-path angle within", "+-{} deg"),
    "max_velocity_step_altitude_m": ("  altitude within", "+-{} m"),
    "min_velocity_step_full_throttle_s": ("  full throttle for at least", "{} s"),
}


def design_markdown(records: dict) -> str:
    """The generated section of docs/design.md: {engine: design record} -> Markdown."""
    engines = list(records)
    L = ["### Margins, bandwidths, steps", "",
         "| | " + " | ".join(f"designed with {e}" for e in engines) + " |",
         "|---|" + "---|" * len(engines)]

    def row(label, fn):
        L.append(f"| {label} | " + " | ".join(fn(records[e]) for e in engines) + " |")

    pairs = (  # label, table, first key, second key, format of one pair
        ("flight-path loop gain / phase margin", "gamma_loop_margins", "gain_margin_dB",
         "phase_margin_deg", "{:.1f} dB / {:.1f} deg"),
        ("flight-path loop gain / phase crossover", "gamma_loop_margins", "gain_crossover_radps",
         "phase_crossover_radps", "{:.2f} / {:.2f} rad/s"),
        ("airspeed loop gain / phase margin", "speed_loop_margins", "gain_margin_dB",
         "phase_margin_deg", "{:.1f} dB / {:.1f} deg"),
        ("bandwidth (-3 dB) gamma / V", "bandwidths", "gamma_radps", "speed_radps",
         "{:.2f} / {:.2f} rad/s"),
        ("unit gamma step: overshoot (fraction), settling", "gamma_step", "overshoot",
         "settling_time_s", "{:.3f}, {:.2f} s"),
        ("unit V step: overshoot (fraction), settling", "speed_step", "overshoot",
         "settling_time_s", "{:.3f}, {:.2f} s"),
        ("velocity step: gamma range", "velocity_step", "gamma_min_deg", "gamma_max_deg",
         "{:+.3f} .. {:+.3f} deg"),
        ("velocity step: altitude range", "velocity_step", "altitude_min_m", "altitude_max_m",
         "{:+.2f} .. {:+.2f} m"))
    for label, table, k1, k2, fmt in pairs:
        row(label, lambda r: fmt.format(r[table][k1], r[table][k2]))
    row("velocity step: full throttle", lambda r: f"{r['velocity_step']['full_throttle_s']:.2f} s")
    row("velocity step: peak command before the limit",
        lambda r: f"{r['velocity_step']['peak_throttle_command_unlimited']:.2f}")
    row("constraints met", lambda r: "yes" if r["optimizer"]["constraints_met"] else
        "no (" + ", ".join(r["optimizer"].get("unmet", [])) + ")")
    row("optimizer", lambda r: f"{r['optimizer']['starts']} starts + polish, "
        f"{r['optimizer']['evaluations']} evaluations")
    L += ["", "### Constraint set", "",
          "| constraint | " + " | ".join(f"designed with {e}" for e in engines) + " |",
          "|---|" + "---|" * len(engines)]
    for key, (text, fmt) in CRITERIA_TEXT.items():
        L.append(f"| {text} | " + " | ".join(
            (fmt.format(records[e]["criteria"][key]) if records[e]["criteria"][key] else "none")
            for e in engines) + " |")
    L += ["", "### Gains", ""]
    for e in engines:
        p = records[e]["parameters"]
        t = records[e]["tuning"]
        K = [[p[f"k_{u}_{y}"] for y in ("airspeed", "alpha", "q", "theta")]
             for u in ("elevator", "throttle")]
        L += [f"Designed with the {e} engine: LQR weights `weight_speed` {t['weight_speed']:.4g}, "
              f"`weight_gamma` {t['weight_gamma']:.4g}; K (rows elevator, throttle; columns V, "
              f"alpha, q, theta) = [[{', '.join(f'{k:.4g}' for k in K[0])}], "
              f"[{', '.join(f'{k:.4g}' for k in K[1])}]] (the elevator's speed-error gain zeroed); "
              f"`k_elevator_speed_change` {p['k_elevator_speed_change']:.4g} rad per m/s; "
              f"Tf_gamma = {p['gamma_num_2']:.4g} (s^2 + {t['gamma_b1']:.4g} s + {t['gamma_b0']:.4g}) "
              f"/ (s (s + {p['gamma_den_1']:g})); Tf_V = {p['speed_num_1']:.4g} (s + "
              f"{p['speed_num_0'] / p['speed_num_1']:.4g}) / (s + {p['speed_den_0']:g}).", ""]
    L += ["### Closed-loop poles", "",
          "Without the Pade delay poles (below -100 1/s).", ""]
    for e in engines:
        poles = [f"{re:.3f}{im:+.3f}j" if abs(im) > 1e-9 else f"{re:.4f}"
                 for re, im in records[e]["closed_loop_poles"] if re > -100 and im >= -1e-9]
        L += [f"* designed with {e}: " + ", ".join(poles)]
    return "\n".join(L) + "\n"


def docs_section(designs_dir=None) -> str:
    from pathlib import Path
    designs_dir = Path(designs_dir or Path(__file__).resolve().parents[2] / "scenarios" / "designs")
    records = {e: read_design_record(designs_dir / f"autopilot_{e}.toml") for e in ("complex", "simple")}
    return design_markdown(records)


def update_docs(doc_path=None) -> bool:
    """Rewrite the generated section of docs/design.md; True if it changed."""
    from pathlib import Path
    doc_path = Path(doc_path or Path(__file__).resolve().parents[2] / "docs" / "design.md")
    text = doc_path.read_text(encoding="utf-8")
    a, b = text.index(DOC_BEGIN) + len(DOC_BEGIN), text.index(DOC_END)
    new = text[:a] + "\n" + docs_section() + text[b:]
    if new != text:
        doc_path.write_text(new, encoding="utf-8")
    return new != text


if __name__ == "__main__":
    import sys
    if sys.argv[1:] != ["docs"]:
        sys.exit("usage: python -m cruisefmu.studies.design docs")
    print("docs/design.md", "updated" if update_docs() else "unchanged")
