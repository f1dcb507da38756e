"""Linear models about a trim and their named modes (Eqs 27-31)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from cruisefmu_components import airframe as af
from cruisefmu_components.atmosphere import ALTITUDE_MAX_M

from .plant import INPUT_NAMES, OUTPUT_NAMES, Aircraft
from .trim import TrimPoint

LONGITUDINAL_STATES = ("u_mps", "w_mps", "q_radps", "theta_rad", "down_m")
LONGITUDINAL_INPUTS = ("elevator_rad", "throttle_norm")
LATERAL_STATES = ("v_mps", "p_radps", "r_radps", "phi_rad", "psi_rad")
LATERAL_INPUTS = ("aileron_rad", "rudder_rad")


@dataclass(frozen=True)
class LinearModel:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple
    input_names: tuple
    output_names: tuple

    def subset(self, states, inputs) -> LinearModel:
        i = [self.state_names.index(s) for s in states]
        j = [self.input_names.index(s) for s in inputs]
        return LinearModel(
            self.A[np.ix_(i, i)],
            self.B[np.ix_(i, j)],
            self.C[:, i],
            self.D[:, j],
            tuple(states),
            tuple(inputs),
            self.output_names,
        )

    def ss(self) -> control.StateSpace:
        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            states=list(self.state_names),
            inputs=list(self.input_names),
            outputs=list(self.output_names),
        )


@dataclass(frozen=True)
class Mode:
    name: str
    eigenvalue_real: float
    eigenvalue_imag: float
    natural_frequency_radps: float
    zeta: float

    @property
    def period_s(self) -> float:
        return 2 * math.pi / self.eigenvalue_imag if self.eigenvalue_imag > 0 else math.inf

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "eigenvalue_real": self.eigenvalue_real,
            "eigenvalue_imag": self.eigenvalue_imag,
            "natural_frequency_radps": self.natural_frequency_radps,
            "zeta": self.zeta,
            "period_s": None if math.isinf(self.period_s) else self.period_s,
        }


def linearize(aircraft: Aircraft, point: TrimPoint) -> LinearModel:
    """Full 12-state model about a trim, by control.linearize of the nonlinear plant.

    control.linearize takes one-sided differences of step ``eps`` in every state;
    the sign is chosen so that the down_m step stays inside the 0..11 km atmosphere
    (a trim at 0 m would otherwise be evaluated at -1e-6 m and fail)."""
    eps = -1e-6 if point.altitude_m < 0.5 * ALTITUDE_MAX_M else 1e-6
    lin = control.linearize(aircraft.iosys(), point.state(), point.inputs(), eps=eps)
    return LinearModel(
        np.asarray(lin.A),
        np.asarray(lin.B),
        np.asarray(lin.C),
        np.asarray(lin.D),
        af.STATE_NAMES,
        INPUT_NAMES,
        OUTPUT_NAMES,
    )


def _mode(name: str, lam: complex) -> Mode:
    natural_frequency = abs(lam)
    zeta = -lam.real / natural_frequency if natural_frequency > 0 else 1.0
    return Mode(name, float(lam.real), float(abs(lam.imag)), float(natural_frequency), float(zeta))


def _split(eigs):
    """Oscillatory eigenvalues (one per pair, Im > 0) and real ones, each sorted by |lambda|."""
    osc = sorted((e for e in eigs if e.imag > 1e-9), key=abs)
    real = sorted((complex(e.real, 0) for e in eigs if abs(e.imag) <= 1e-9), key=abs)
    return osc, real


def _name(names, values):
    return [_mode(n, v) for n, v in zip(names, values, strict=False)]


def longitudinal_modes(model: LinearModel) -> list[Mode]:
    """Short period, phugoid and height mode of the [u w q theta h] subset."""
    osc, real = _split(np.linalg.eigvals(model.subset(LONGITUDINAL_STATES, LONGITUDINAL_INPUTS).A))
    modes = []
    if len(osc) == 2:
        modes += [_mode("phugoid", osc[0]), _mode("short period", osc[1])]
        modes += _name(["height mode"], real)
    else:  # an overdamped short period splits into two real roots
        modes += _name(["phugoid"], osc)
        modes += _name(["height mode", "short period (slow)", "short period (fast)"], real)
    return modes


def lateral_modes(model: LinearModel) -> list[Mode]:
    """Heading (psi integrator), spiral, roll and dutch roll of the [v p r phi psi] subset."""
    osc, real = _split(np.linalg.eigvals(model.subset(LATERAL_STATES, LATERAL_INPUTS).A))
    modes = _name(["heading", "spiral", "roll"], real)
    modes += _name(["dutch roll"], osc)
    return modes


def modes(model: LinearModel) -> list[Mode]:
    return longitudinal_modes(model) + lateral_modes(model)
