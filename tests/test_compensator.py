"""The compensators' realization and discretization (components/autopilot.py) against
scipy's: the FMU computes them in Python floats, without numpy or scipy, to the same numbers."""
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm as scipy_expm
from scipy.signal import cont2discrete, tf2ss

from cruisefmu_components.autopilot import AutopilotParams, expm, realize, zoh

DESIGNS = sorted((Path(__file__).parents[1] / "scenarios" / "designs").glob("*.toml"))

CASES = [([1.0], [1.0]), ([2.0, 3.0], [1.0, 10.0]), ([0.5, 5.21 * 0.5], [1.0, 8.0]),
         ([1.0, 3.0, 2.0], [1.0, 10.0, 0.0]), ([0.0, 0.0, 4.0], [2.0, 1.0, 7.0]),
         ([3.0, 1.0], [0.0, 1.0, 0.0])]


@pytest.mark.parametrize("num, den", CASES)
def test_the_realization_is_the_controllable_canonical_form_of_scipy(num, den):
    a, b, c, d = (np.array(v) for v in realize(num, den))
    sa, sb, sc, sd = tf2ss(np.trim_zeros(np.asarray(num, float), "f") if any(num) else [0.0],
                           np.trim_zeros(np.asarray(den, float), "f"))
    assert a.shape == sa.shape
    if a.size:
        assert np.allclose(a, sa, rtol=0, atol=1e-15) and np.allclose(b, sb.ravel(), atol=1e-15)
        assert np.allclose(c, sc.ravel(), rtol=1e-15, atol=1e-15)
    assert d == pytest.approx(float(np.ravel(sd)[0]), abs=1e-15)


def test_the_matrix_exponential_matches_scipy_to_rounding():
    rng = np.random.default_rng(38)
    for size in (1, 2, 3, 4):
        for scale, tolerance in ((1e-3, 1e-15), (0.1, 1e-15), (1.0, 1e-14), (20.0, 1e-12)):
            m = rng.normal(size=(size, size)) * scale
            ref = scipy_expm(m)
            assert np.max(np.abs(np.array(expm(m.tolist())) - ref)) <= tolerance * max(1.0, np.max(np.abs(ref)))


def test_zoh_of_an_integrator_and_a_first_order_lag_are_the_closed_forms():
    phi, gamma = zoh([[0.0]], [1.0], 0.01)      # 1/s
    assert phi[0][0] == 1.0 and gamma[0] == pytest.approx(0.01, rel=1e-15)
    phi, gamma = zoh([[-10.0]], [1.0], 0.01)    # 1/(s + 10)
    assert phi[0][0] == pytest.approx(np.exp(-0.1), rel=1e-15)
    assert gamma[0] == pytest.approx((1 - np.exp(-0.1)) / 10.0, rel=1e-14)


def _compensators():
    """(name, num, den) of the defaults' and the shipped designs' compensators."""
    sets = [("defaults", AutopilotParams())]
    for path in DESIGNS:
        with open(path, "rb") as f:
            sets.append((path.stem, AutopilotParams(**tomllib.load(f)["parameters"])))
    return [(f"{name}-{loop}", *tf) for name, p in sets
            for loop, tf in (("gamma", p.gamma_tf), ("speed", p.speed_tf))]


@pytest.mark.parametrize("name, num, den", _compensators(), ids=lambda v: v if isinstance(v, str) else "")
def test_the_discretized_compensators_match_scipy_cont2discrete(name, num, den):
    """Phi, Gamma of every compensator the FMUs run (defaults, shipped designs) at the
    communication steps in use, against scipy.signal.cont2discrete (zoh), to 1e-14."""
    a, b, c, d = realize(num, den)
    for step_s in (0.001, 0.01, 0.02, 0.05, 0.1):
        phi, gamma = zoh(a, b, step_s)
        sphi, sgamma, *_ = cont2discrete((np.array(a), np.array(b).reshape(-1, 1),
                                          np.array(c).reshape(1, -1), d), step_s, method="zoh")
        assert np.max(np.abs(np.array(phi) - sphi)) <= 1e-14 * np.max(np.abs(sphi))
        assert np.max(np.abs(np.array(gamma) - sgamma.ravel())) <= 1e-14 * np.max(np.abs(sgamma))
