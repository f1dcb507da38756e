"""The compensators' realization and discretization (components/autopilot.py) against
scipy's: the FMU computes them without scipy, to the same numbers."""
import numpy as np
import pytest
from scipy.linalg import expm as scipy_expm
from scipy.signal import tf2ss

from components.autopilot import expm, realize, zoh

CASES = [([1.0], [1.0]), ([2.0, 3.0], [1.0, 10.0]), ([0.5, 5.21 * 0.5], [1.0, 8.0]),
         ([1.0, 3.0, 2.0], [1.0, 10.0, 0.0]), ([0.0, 0.0, 4.0], [2.0, 1.0, 7.0]),
         ([3.0, 1.0], [0.0, 1.0, 0.0])]


@pytest.mark.parametrize("num, den", CASES)
def test_the_realization_is_the_controllable_canonical_form_of_scipy(num, den):
    a, b, c, d = realize(num, den)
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
            assert np.max(np.abs(expm(m) - ref)) <= tolerance * max(1.0, np.max(np.abs(ref)))


def test_zoh_of_an_integrator_and_a_first_order_lag_are_the_closed_forms():
    phi, gamma = zoh(np.zeros((1, 1)), np.array([1.0]), 0.01)      # 1/s
    assert phi[0, 0] == 1.0 and gamma[0] == pytest.approx(0.01, rel=1e-15)
    phi, gamma = zoh(np.array([[-10.0]]), np.array([1.0]), 0.01)    # 1/(s + 10)
    assert phi[0, 0] == pytest.approx(np.exp(-0.1), rel=1e-15)
    assert gamma[0] == pytest.approx((1 - np.exp(-0.1)) / 10.0, rel=1e-14)
