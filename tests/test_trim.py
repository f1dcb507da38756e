"""Trim: Eqs 25-26 hold at the solution, for both engines."""
import math

import pytest

from cruisefmu.plant import Aircraft
from cruisefmu.trim import TrimError, trim


@pytest.mark.parametrize("engine", ["simple", "complex"])
def test_trim_residual_below_1e_8(engine):
    point = trim(Aircraft.with_engine(engine), 54.0, 2438.0)
    assert point.residual < 1e-8
    assert 0.0 < point.throttle_norm < 1.0


def test_climb_trim_sets_theta_to_alpha_plus_gamma():
    gamma = math.radians(2.0)
    point = trim(Aircraft.with_engine("complex"), 54.0, 2438.0, gamma)
    assert point.theta_rad == pytest.approx(point.alpha_rad + gamma, abs=1e-15)


def test_trim_reports_insufficient_power():
    with pytest.raises(TrimError, match="power is insufficient"):
        trim(Aircraft.with_engine("complex"), 54.0, 2438.0, math.radians(15.0))
