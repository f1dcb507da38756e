"""``design()``: the autopilot tuned by constrained optimization (paper section IV; scipy
COBYLA, the paper used fmincon) against ``Criteria`` on the linear closed loop: unit steps,
loop-at-a-time margins and the paper's velocity step with the throttle limited.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from cruisefmu_components.autopilot import AutopilotParams

from ...flight.linearize import linearize
from ...flight.plant import Aircraft
from ...flight.trim import TrimPoint, trim
from ..paper_data import (
    CRUISE_AIRSPEED_MPS,
    CRUISE_ALTITUDE_M,
    PAPER_FULL_THROTTLE_S,
    PAPER_MARGINS,
    PAPER_RESULTS,
    VELOCITY_STEP_MPS,
)
from .loop import LoopAnalysis, LoopMargins, StepMetrics, VelocityStep, bandwidths, closed_loop
from .tuning import Tuning, autopilot_params, longitudinal_measured, lqr_gains


@dataclass(frozen=True)
class Criteria:
    """Constraints of the tuning (linear closed loop; unit steps, and the paper's velocity step)."""

    max_overshoot: float = 0.10  # fraction of the step
    # slowest closed-loop pole: Re <= -this; 0.05 (time constant 20 s), not 0.1: with the
    # speed error decoupled from the elevator a slow real mode sits near -0.08 1/s whatever
    # the compensator gains; the settling constraints bound what it does to the responses
    min_decay_rate_per_s: float = 0.05
    max_settling_gamma_s: float = 10.0
    max_settling_speed_s: float = 15.0
    min_gain_margin_dB: float = 6.0  # both loops
    min_phase_margin_deg: float = 45.0  # both loops
    min_gamma_phase_margin_deg: float = 60.0  # the flight-path loop (paper: 60.8 deg)
    min_gamma_gain_margin_dB: float = 20.0  # the flight-path loop (paper: 27.4 dB) ...
    # ... and the cost pulls it towards the paper's
    target_gamma_gain_margin_dB: float = PAPER_MARGINS["gain_margin_dB"]
    max_elevator_per_gamma: float = 6.0  # peak |elevator| / gamma step size (rad/rad)
    # peak |throttle| (0..1 scale) for a 1 m/s speed step: 1.5, not 1, since the command is
    # limited at the output and the paper wants the throttle saturated for more than 4 s in
    # a 4 m/s step
    max_throttle_per_speed: float = 1.5
    # the paper's experiment 1 (V_ref + 4 m/s), linear plant, throttle command limited to
    # 0..1, within the axes of the paper's Fig. 3 (gamma, height) and its "full throttle for
    # more than 4 s"
    velocity_step_mps: float = VELOCITY_STEP_MPS
    max_velocity_step_gamma_deg: float = PAPER_RESULTS["velocity"]["gamma_band_deg"]
    max_velocity_step_altitude_m: float = PAPER_RESULTS["velocity"]["altitude_band_m"]
    min_velocity_step_full_throttle_s: float = PAPER_FULL_THROTTLE_S

    @classmethod
    def for_engine(cls, engine: str) -> Criteria:
        """The paper's saturation ("the complex model holds full throttle for more than 4 s")
        is an observation about the complex engine: a design made with a simple engine
        (its name contains 'simple') has no full-throttle constraint."""
        if "simple" in engine.lower():
            return cls(min_velocity_step_full_throttle_s=0.0)
        return cls()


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
    """(Autopilot FMU parameters, closed loop, its poles) of a tuning."""
    K = lqr_gains(A, B, tuning)
    p = autopilot_params(point, K, tuning, A, B)
    sys = closed_loop(A, B, p)
    poles = np.linalg.eigvals(sys.A) if sys.nstates else np.array([])
    return p, sys, poles


@dataclass(frozen=True)
class Evaluation:
    """What the constraints and the cost read of one tuning's closed loop."""

    decay_rate_per_s: float  # -max Re(pole), > 0
    gamma: StepMetrics
    speed: StepMetrics
    gamma_margins: LoopMargins
    speed_margins: LoopMargins
    velocity: VelocityStep


def measure(A, B, point: TrimPoint, tuning: Tuning, c: Criteria) -> Evaluation | None:
    """The closed loop of a tuning measured; None when it is unstable."""
    p = autopilot_params(point, lqr_gains(A, B, tuning), tuning, A, B)
    loop = LoopAnalysis(A, B, p, point)
    decay = float(-np.max(loop.poles().real))
    if decay <= 0:
        return None
    return Evaluation(
        decay,
        *loop.steps(),
        loop.margins("de"),
        loop.margins("dt"),
        loop.velocity_step(c.velocity_step_mps),
    )


CONSTRAINT_MARGIN = 0.005  # the optimizer's constraints are this much tighter than the criteria
CONSTRAINT_NAMES = (
    "decay rate",
    "gamma overshoot",
    "speed overshoot",
    "gamma settling",
    "speed settling",
    "gain margins",
    "phase margins",
    "gamma loop phase margin",
    "gamma loop gain margin",
    "elevator per gamma",
    "throttle per speed",
    "velocity step gamma",
    "velocity step altitude",
    "velocity step full throttle",
)


def constraint_values(m: Evaluation | None, c: Criteria) -> dict:
    """Each constraint as a value >= 0 when met (name -> value)."""
    if m is None:
        return dict.fromkeys(CONSTRAINT_NAMES, -1.0)
    g, v, mg, mv, vs = m.gamma, m.speed, m.gamma_margins, m.speed_margins, m.velocity
    return {
        # relative to the limit where the natural unit is small (COBYLA weighs raw values)
        "decay rate": m.decay_rate_per_s / c.min_decay_rate_per_s - 1.0,
        "gamma overshoot": (c.max_overshoot - g.overshoot) / c.max_overshoot,
        "speed overshoot": (c.max_overshoot - v.overshoot) / c.max_overshoot,
        "gamma settling": c.max_settling_gamma_s - g.settling_time_s,
        "speed settling": c.max_settling_speed_s - v.settling_time_s,
        "gain margins": min(mg.gain_margin_dB, mv.gain_margin_dB, 60) - c.min_gain_margin_dB,
        "phase margins": min(mg.phase_margin_deg, mv.phase_margin_deg) - c.min_phase_margin_deg,
        "gamma loop phase margin": mg.phase_margin_deg - c.min_gamma_phase_margin_deg,
        "gamma loop gain margin": min(mg.gain_margin_dB, 60) - c.min_gamma_gain_margin_dB,
        "elevator per gamma": c.max_elevator_per_gamma - g.peak_elevator_rad,
        "throttle per speed": c.max_throttle_per_speed - v.peak_throttle_norm,
        "velocity step gamma": (
            c.max_velocity_step_gamma_deg - max(-vs.gamma_min_deg, vs.gamma_max_deg)
        )
        / 0.1,
        "velocity step altitude": c.max_velocity_step_altitude_m
        - max(-vs.altitude_min_m, vs.altitude_max_m),
        "velocity step full throttle": vs.full_throttle_s - c.min_velocity_step_full_throttle_s,
    }


def _tuning(z) -> Tuning:
    return Tuning(-math.exp(z[0]), *np.exp(z[1:6]).tolist())


def _z(t: Tuning) -> np.ndarray:
    return np.log(
        [-t.gamma_gain, t.speed_gain, t.weight_speed, t.weight_gamma, t.gamma_b1, t.gamma_b0]
    )


def _measured(A, B, point, c: Criteria):
    """measure() of the optimizer's variables z, each z measured once."""
    cache = {}

    def measured(z):
        key = tuple(np.round(z, 12))
        if key not in cache:
            cache[key] = measure(A, B, point, _tuning(z), c)
        return cache[key]

    return measured


# COBYLA is local: the design runs from each of these and keeps the best feasible result
# (deterministic: fixed starts, no random numbers).
STARTS = (
    Tuning(),
    Tuning(gamma_gain=-3.0, speed_gain=1.0, weight_speed=0.05, weight_gamma=1.0),
    Tuning(
        gamma_gain=-1.5,
        speed_gain=1.5,
        weight_speed=0.02,
        weight_gamma=4.0,
        gamma_b1=0.3,
        gamma_b0=0.3,
    ),
    Tuning(
        gamma_gain=-2.5,
        speed_gain=1.7,
        weight_speed=0.014,
        weight_gamma=1.6,
        gamma_b1=0.1,
        gamma_b0=0.6,
    ),
    Tuning(
        gamma_gain=-4.0,
        speed_gain=2.5,
        weight_speed=0.01,
        weight_gamma=3.0,
        gamma_b1=0.5,
        gamma_b0=1.0,
    ),
)


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def design(
    aircraft: Aircraft,
    engine: str,
    airspeed_mps: float = CRUISE_AIRSPEED_MPS,
    altitude_m: float = CRUISE_ALTITUDE_M,
    criteria: Criteria | None = None,
    starts=STARTS,
    maxiter: int = 150,
    polish_iterations: int = 300,
    log=_stderr,
) -> Design:
    """Tune the autopilot; ``log`` gets one line per stage (None: silent)."""
    log = log or (lambda message: None)
    criteria = criteria or Criteria.for_engine(engine)
    log(f"design ({engine}): trim and linearize at {airspeed_mps:g} m/s, {altitude_m:g} m")
    point = trim(aircraft, airspeed_mps, altitude_m)
    A, B = longitudinal_measured(linearize(aircraft, point), point)
    metrics = _measured(A, B, point, criteria)
    c = criteria

    def cost(z):
        m = metrics(z)
        if m is None:
            return 1e3
        g, v = m.gamma, m.speed
        return (
            g.settling_time_s / c.max_settling_gamma_s
            + v.settling_time_s / c.max_settling_speed_s
            + 5 * (g.overshoot + v.overshoot)
            + 10 * (abs(g.final_error_fraction) + abs(v.final_error_fraction))
            + v.peak_cross_coupling / math.radians(1.0)
            + g.peak_cross_coupling / math.degrees(2.0)
            + abs(m.gamma_margins.gain_margin_dB - c.target_gamma_gain_margin_dB) / 10.0
        )

    def con(z):  # tightened by a small margin: COBYLA ends on active constraints within ~1e-3
        return [v - CONSTRAINT_MARGIN for v in constraint_values(metrics(z), c).values()]

    def violation_of(z):
        return max(0.0, -min(constraint_values(metrics(z), c).values()))

    def run(z0, rhobeg, iterations):
        res = minimize(
            cost,
            z0,
            method="COBYLA",
            constraints=[{"type": "ineq", "fun": con}],
            options={"maxiter": iterations, "rhobeg": rhobeg, "tol": 1e-4},
        )
        violation = violation_of(res.x)
        return res, (violation > 1e-6, violation, float(res.fun))

    def report(what, res, key):
        m = metrics(res.x)
        unmet = [k for k, v in constraint_values(m, c).items() if v < -1e-6]
        log(
            f"design ({engine}): {what}: cost {key[2]:.3f}, constraint violation {key[1]:.3g}"
            + (f" ({', '.join(unmet)})" if unmet else "")
            + (
                f", flight-path loop {m.gamma_margins.gain_margin_dB:.1f} dB / "
                f"{m.gamma_margins.phase_margin_deg:.1f} deg"
                if m
                else ""
            )
        )

    best, best_key, evaluations = None, None, 0
    for k, start in enumerate(starts, 1):
        res, key = run(_z(start), 0.5, maxiter)
        evaluations += int(res.nfev)
        report(f"start {k}/{len(starts)}", res, key)
        if best is None or key < best_key:
            best, best_key = res, key
    assert best is not None and best_key is not None, "design: no start given (starts=)"
    # polish the best start with a smaller trust region: the constraints of the velocity
    # step are active at the optimum and the first pass often ends just outside them
    res, key = run(best.x, 0.1, polish_iterations)
    evaluations += int(res.nfev)
    report("polish", res, key)
    if key < best_key:
        best, best_key = res, key
    res = best
    tuning = _tuning(res.x)
    p, loop, poles = evaluate(A, B, point, tuning)
    m = metrics(res.x)
    values = constraint_values(m, c)
    log(f"design ({engine}): done, {evaluations} evaluations")
    return Design(
        engine,
        point,
        tuning,
        p,
        m.gamma,
        m.speed,
        m.gamma_margins,
        m.speed_margins,
        m.velocity,
        c,
        bandwidths(loop),
        sorted(poles.tolist(), key=lambda z: z.real),
        {
            "success": bool(res.success),
            "message": str(res.message),
            "evaluations": evaluations,
            "starts": len(starts),
            "cost": float(res.fun),
            "constraints_met": bool(min(values.values()) >= -1e-6),
            "unmet": [k for k, v in values.items() if v < -1e-6],
        },
    )
