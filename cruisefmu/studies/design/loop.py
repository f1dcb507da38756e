"""The linear closed loop of Fig. 1 with actuators and what is measured on it: poles,
unit steps of each reference, loop-at-a-time gain and phase margins, bandwidths, and the
paper's velocity step with the throttle command limited.

The law is the Autopilot FMU's (``components.autopilot``): u = v - K (y - y_trim), the
Eq. 38 compensators on the flight-path and airspeed errors, the elevator's speed-change
gain; the actuators are first order with the FMU's time constants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
from scipy.linalg import expm

from cruisefmu_components import actuators
from cruisefmu_components.autopilot import AutopilotParams

from ...flight.trim import TrimPoint
from ..paper_data import FULL_THROTTLE_NORM

Y_NAMES = ("V", "alpha", "q", "theta")
U_NAMES = ("de", "dt")

# The co-simulation feeds the commands back one communication step (0.01 s) late
# and holds them over the step: about 1.5 steps of delay, modelled by a Pade
# approximation in each actuator channel. It is what makes the gain margins finite.
LOOP_DELAY_S = 0.015


def _actuator(tau: float, delay_s: float, name: str, u: str):
    num, den = control.pade(delay_s, 2) if delay_s > 0 else ([1.0], [1.0])
    return control.tf2ss(
        control.tf([1], [tau, 1]) * control.tf(num, den), inputs=f"{u}_c", outputs=u, name=name
    )


def closed_loop(
    A,
    B,
    p: AutopilotParams,
    elevator_tau=actuators.ELEVATOR.time_constant_s,
    throttle_tau=actuators.THROTTLE.time_constant_s,
    open_at: str | tuple[str, ...] | None = None,
    delay_s: float = LOOP_DELAY_S,
):
    """Linear closed loop of Fig. 1 with actuators, inputs [V_ref, gamma_ref].

    With ``open_at`` = 'de' or 'dt' (or both, as a tuple) that actuator command is
    cut: the system has an extra input '<u>_in' (into the actuator) and output
    '<u>_cmd' (from the controller), for loop-at-a-time margins."""
    opened = (open_at,) if isinstance(open_at, str) else tuple(open_at or ())
    plant = control.ss(
        A, B, np.eye(4), np.zeros((4, 2)), inputs=list(U_NAMES), outputs=list(Y_NAMES), name="plant"
    )
    act_e = _actuator(elevator_tau, delay_s, "act_e", "de")
    act_t = _actuator(throttle_tau, delay_s, "act_t", "dt")
    (n_g, d_g), (n_v, d_v) = p.gamma_tf, p.speed_tf
    comp_g = control.tf2ss(control.tf(n_g, d_g), inputs="e_g", outputs="v_e", name="comp_g")
    comp_v = control.tf2ss(control.tf(n_v, d_v), inputs="e_V", outputs="v_t", name="comp_v")
    K = np.array(p.gain_rows)
    # controller statics: e_g = g_ref - (theta - alpha); e_V = V_ref - V;
    # u_cmd = v - K [V - V_ref, alpha, q, theta - g_ref]
    D = np.zeros(
        (4, 8)
    )  # outputs e_g, e_V, de_cmd, dt_cmd ; inputs V_ref, g_ref, V, alpha, q, theta, v_e, v_t
    D[0, 1], D[0, 5], D[0, 3] = 1.0, -1.0, 1.0
    D[1, 0], D[1, 2] = 1.0, -1.0
    for row, ui in ((2, 0), (3, 1)):
        k = K[ui]
        D[row, 2:6] = -k
        D[row, 0] += k[0]
        D[row, 1] += k[3]
        D[row, 6 + ui] = 1.0
    D[2, 2] -= p.k_elevator_speed_change  # elevator on V - V_trim, no V_ref term
    statics = control.ss(
        [],
        [],
        [],
        D,
        inputs=["V_ref", "g_ref", *Y_NAMES, "v_e", "v_t"],
        outputs=["e_g", "e_V", "de_cmd", "dt_cmd"],
        name="law",
    )
    gamma = control.ss(
        [], [], [], np.array([[0, -1, 0, 1]]), inputs=list(Y_NAMES), outputs=["gamma"], name="gamma"
    )
    connections = [
        ["plant.de", "act_e.de"],
        ["plant.dt", "act_t.dt"],
        ["comp_g.e_g", "law.e_g"],
        ["comp_v.e_V", "law.e_V"],
        ["law.v_e", "comp_g.v_e"],
        ["law.v_t", "comp_v.v_t"],
    ]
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
    return control.interconnect(
        [plant, act_e, act_t, comp_g, comp_v, statics, gamma],
        connections=connections,
        inplist=inplist,
        outlist=outlist,
        inputs=inputs,
        outputs=outputs,
        check_unused=False,
    )


def bandwidths(sys) -> dict:
    """-3 dB bandwidths (rad/s) of V_ref -> V and gamma_ref -> gamma."""
    out, inp = sys.output_labels, sys.input_labels
    return {
        "speed_radps": float(control.bandwidth(sys[out.index("V"), inp.index("V_ref")])),
        "gamma_radps": float(control.bandwidth(sys[out.index("gamma"), inp.index("g_ref")])),
    }


@dataclass(frozen=True)
class StepMetrics:
    """A unit step of one reference (1 m/s of airspeed or 1 rad of flight-path angle): the
    stepped output's overshoot and final error as fractions of the step, and the peaks of
    the actuators and of the other tracked output per unit step."""

    overshoot: float
    rise_time_s: float
    settling_time_s: float
    final_error_fraction: float
    peak_elevator_rad: float
    peak_throttle_norm: float
    peak_cross_coupling: float  # peak |other tracked output| (rad per m/s, or m/s per rad)


def _step_metrics(t, y, cross, elevator, throttle) -> StepMetrics:
    """Metrics of a unit step response y(t) (and the other outputs over it)."""
    final = 1.0
    outside = np.nonzero(np.abs(y - final) > 0.02)[0]
    settling = t[outside[-1]] if outside.size else 0.0
    above = np.nonzero(y >= 0.9)[0]
    rise = t[above[0]] - t[np.nonzero(y >= 0.1)[0][0]] if above.size else math.inf
    return StepMetrics(
        float(max(0.0, y.max() - final)),
        float(rise),
        float(settling),
        float(y[-1] - final),
        float(np.abs(elevator).max()),
        float(np.abs(throttle).max()),
        float(np.abs(cross).max()),
    )


@dataclass(frozen=True)
class LoopMargins:
    gain_margin_dB: float
    phase_margin_deg: float
    gain_crossover_radps: float
    phase_crossover_radps: float


@dataclass(frozen=True)
class VelocityStep:
    """The paper's experiment 1 on the linear closed loop, throttle command limited."""

    gamma_min_deg: float
    gamma_max_deg: float
    altitude_min_m: float
    altitude_max_m: float
    full_throttle_s: float
    final_speed_error_mps: float
    peak_throttle_command_unlimited: (
        float  # 0..1 scale: what the law would command without its limit
    )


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
            A, B, C, D = (
                A + np.outer(bu, cc),
                B + np.outer(bu, dc),
                C + np.outer(du, cc),
                D + np.outer(du, dc),
            )
        return A, B, C, D

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.closing(("de", "dt"))[0])

    def margins(self, loop: str) -> LoopMargins:
        """Margins of one loop broken at its actuator command, the other closed."""
        other = "dt" if loop == "de" else "de"
        A, B, C, D = self.closing((other,))
        iu, ic = self.i[f"{loop}_in"], self.o[f"{loop}_cmd"]
        L = -control.ss2tf(control.ss(A, B[:, [iu]], C[[ic]], D[[ic]][:, [iu]]))
        gm, pm, w_phase, w_gain = control.margin(
            L
        )  # gm at the phase crossover, pm at the gain crossover
        gm_db = 20 * math.log10(gm) if gm and np.isfinite(gm) and 0 < gm < 1e5 else math.inf
        return LoopMargins(
            gm_db, float(pm), float(w_gain), float(w_phase) if gm_db < math.inf else math.nan
        )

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
        Y = _constant_input_response(Ad, Bd, C[rows], D[rows][:, refs], n)  # (n + 1, 4, 2)
        t = np.arange(n + 1) * self.dt_s
        v_step, g_step = Y[:, :, 0].T, Y[:, :, 1].T
        return (
            _step_metrics(t, g_step[1], g_step[0], g_step[2], g_step[3]),
            _step_metrics(t, v_step[0], v_step[1], v_step[2], v_step[3]),
        )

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
            r = float(c_cmd @ x) + d_cmd  # dt_cmd does not feed through from dt_in
            raw[k] = r
            u[k] = v = lo if r < lo else hi if r > hi else r
            x = Ad @ x + b_ref + b_u * v
            X[k] = x
        out = X @ Cy.T + np.outer(np.full(n, step_mps), Dy[:, 0]) + np.outer(u, Dy[:, 1])
        g = np.degrees(out[:, 0])
        h = np.cumsum(point.airspeed_mps * out[:, 0] * self.dt_s)
        full = (
            float(np.count_nonzero(out[:, 1] + point.throttle_norm >= FULL_THROTTLE_NORM))
            * self.dt_s
        )
        return VelocityStep(
            float(min(0.0, g.min())),
            float(max(0.0, g.max())),
            float(min(0.0, h.min())),
            float(max(0.0, h.max())),
            full,
            float(step_mps - out[-1, 2]),
            float(point.throttle_norm + raw.max()),
        )


def _constant_input_response(Ad, Bd, C, D, n: int) -> np.ndarray:
    """y_k = C x_k + D for x_0 = 0, x_k+1 = Ad x_k + Bd (unit inputs), k = 0..n, each
    input column separately: (n + 1, outputs, inputs). Closed form through the
    eigenvectors of Ad when they are well conditioned, else step by step."""
    lam, V = np.linalg.eig(Ad)
    if np.linalg.cond(V) < 1e10 and np.all(np.abs(1.0 - lam) > 1e-9):
        k = np.arange(n + 1)
        power = np.exp(k[:, None] * np.log(lam.astype(complex))[None, :])  # lam ** k, faster
        gain = (1.0 - power) / (1.0 - lam[None, :])  # (n + 1, states)
        W = np.linalg.solve(V, Bd)  # (states, inputs)
        Y = np.tensordot(gain[:, :, None] * W[None], C @ V, axes=([1], [1]))  # (n + 1, in, out)
        return Y.real.transpose(0, 2, 1) + D[None, :, :]
    X, out = np.zeros(Bd.shape), np.empty((n + 1, C.shape[0], Bd.shape[1]))
    out[0] = D
    for j in range(n):
        X = Ad @ X + Bd
        out[j + 1] = C @ X + D
    return out
