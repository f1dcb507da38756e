"""ISA (Eq. 21 in the troposphere, the standard's layers -2..84.852 km) and the power-altitude
factor (Eq. 4)."""
import math

import numpy as np
import pytest

from cruisefmu_components import atmosphere as atm
from cruisefmu_components.atmosphere import AtmosphereRangeError

# Standard ISA (ICAO / U.S. Standard Atmosphere 1976): altitude m -> (T K, p Pa, rho kg/m^3)
STANDARD_ISA = {
    0.0: (288.15, 101325.0, 1.22500),
    1000.0: (281.65, 89874.6, 1.11164),
    2438.0: (272.303, 75266.1, 0.962909),
    5000.0: (255.65, 54019.9, 0.736116),
    11000.0: (216.65, 22632.1, 0.363918),
}
# the standard's values below sea level and in the upper layers (U.S. Standard Atmosphere 1976,
# geopotential altitude)
STANDARD_ISA_OUTSIDE_TROPOSPHERE = {
    -2000.0: (301.15, 127774.0, 1.47808),
    -500.0: (291.40, 107477.0, 1.28486),
    15000.0: (216.65, 12044.6, 0.193674),
    20000.0: (216.65, 5474.89, 0.0880349),
    32000.0: (228.65, 868.019, 0.0132250),
    47000.0: (270.65, 110.906, 0.00142753),
    51000.0: (270.65, 66.9389, 0.000861605),
    71000.0: (214.65, 3.95642, 0.0000642110),
    84852.0: (186.946, 0.373384, 0.00000695788),
}


@pytest.mark.parametrize("h", sorted(STANDARD_ISA))
def test_temperature_and_pressure_follow_closed_form(h):
    """T = T0 + a H and p = p0 (T/T0)^5.2561 with the paper's T0, a, p0."""
    s = atm.isa(h)
    t = 288.15 - 6.5e-3 * h
    assert s.temperature_K == pytest.approx(t, rel=1e-12)
    assert s.pressure_Pa == pytest.approx(101300.0 * (t / 288.15) ** 5.2561, rel=1e-12)


@pytest.mark.parametrize("h", sorted(STANDARD_ISA))
def test_isa_within_0p2_percent_of_standard_tables(h):
    """The paper's R = 287.3 and p0 = 101300 stay within 0.2 % of the standard ISA."""
    t_std, p_std, rho_std = STANDARD_ISA[h]
    s = atm.isa(h)
    assert s.temperature_K == pytest.approx(t_std, rel=1e-5)
    assert s.pressure_Pa == pytest.approx(p_std, rel=2e-3)
    assert s.density_kgpm3 == pytest.approx(rho_std, rel=2e-3)


@pytest.mark.parametrize("h", [0.0, 777.0, 2438.0, 6000.0, 11000.0])
def test_density_obeys_ideal_gas_law(h):
    """rho = p / (R T), and density() agrees with isa()."""
    s = atm.isa(h)
    assert s.density_kgpm3 == pytest.approx(s.pressure_Pa / (287.3 * s.temperature_K), rel=1e-12)
    assert atm.density(h) == pytest.approx(s.density_kgpm3, rel=1e-12)


@pytest.mark.parametrize("h", sorted(STANDARD_ISA_OUTSIDE_TROPOSPHERE))
def test_below_sea_level_and_above_the_tropopause_within_0p2_percent_of_the_standard(h):
    """Margins of the model: the troposphere formula down to -2 km, the tropopause (isothermal
    11-20 km) and the layers above, against the standard's tables."""
    t_std, p_std, rho_std = STANDARD_ISA_OUTSIDE_TROPOSPHERE[h]
    s = atm.isa(h)
    assert s.temperature_K == pytest.approx(t_std, rel=1e-5)
    assert s.pressure_Pa == pytest.approx(p_std, rel=2e-3)
    assert s.density_kgpm3 == pytest.approx(rho_std, rel=2e-3)
    assert atm.density(h) == pytest.approx(s.density_kgpm3, rel=1e-12)


@pytest.mark.parametrize("h", [11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0])
def test_temperature_pressure_and_density_are_continuous_at_every_layer_boundary(h):
    below, above = atm.isa(h - 1e-7), atm.isa(h + 1e-7)
    for a, b in zip(below.__dict__.values(), above.__dict__.values()):
        assert b == pytest.approx(a, rel=1e-9)


def test_tropopause_is_isothermal():
    assert {round(atm.isa(h).temperature_K, 9) for h in range(11000, 20001, 500)} == {216.65}


@pytest.mark.parametrize("h", [-1500.0, 500.0, 3000.0, 8000.0, 10900.0, 11000.5, 15000.0, 25000.0,
                               40000.0, 49000.0, 60000.0, 80000.0])
def test_pressure_is_hydrostatic(h):
    """dp/dH = -rho g within 0.2 % (the exponent 5.2561 belongs to R = 287.05, not 287.3)."""
    dh = 1.0
    dpdh = (atm.isa(h + dh).pressure_Pa - atm.isa(h - dh).pressure_Pa) / (2 * dh)
    assert dpdh == pytest.approx(-atm.density(h) * atm.G_MPS2, rel=2e-3)


def test_spec_densities():
    """MODEL.md section 1: rho0 = 1.22364, rho(2438) = 0.96183, sigma = 0.78604."""
    assert atm.SEA_LEVEL_DENSITY_KGPM3 == pytest.approx(1.22364, abs=5e-6)
    assert atm.density(2438.0) == pytest.approx(0.96183, abs=5e-6)
    assert atm.density_ratio(2438.0) == pytest.approx(0.78604, abs=5e-6)
    assert atm.isa(2438.0).pressure_Pa == pytest.approx(75247.0, abs=1.0)


@pytest.mark.parametrize("h", [0.0, 1000.0, 2438.0, 5000.0, 11000.0])
def test_power_altitude_factor_is_von_mises_law(h):
    """Eq. 4: phi = (sigma - 0.15)/0.85, 1 at sea level, lapsing faster than density."""
    sigma = atm.density_ratio(h)
    phi = atm.power_altitude_factor(h)
    assert phi == pytest.approx((sigma - 0.15) / 0.85, rel=1e-12)
    if h == 0.0:
        assert sigma == 1.0 and phi == pytest.approx(1.0, rel=1e-15)
    else:
        assert 0.0 < phi < sigma < 1.0


def test_density_decreases_monotonically():
    """rho(H) strictly decreasing over the whole model, -2 km to 84.852 km."""
    values = [atm.density(-2000.0 + 100.0 * k) for k in range(869)]
    assert all(a > b for a, b in zip(values, values[1:]))


def test_round_off_below_sea_level_is_sea_level():
    """A level flight at 0 m drifts to -5.55e-19 m by round-off: that is sea level."""
    assert atm.density(-5.55e-19) == pytest.approx(atm.SEA_LEVEL_DENSITY_KGPM3, rel=1e-15)


def test_power_factor_is_zero_where_friction_exceeds_indicated_power():
    """(sigma - 0.15)/0.85 would turn negative near 15.2 km: no power, not negative power."""
    assert atm.power_altitude_factor(15000.0) > 0.0
    assert atm.power_altitude_factor(16000.0) == 0.0 == atm.power_altitude_factor(40000.0)


@pytest.mark.parametrize("h", [-2000.001, -5000.0, 84852.01, 90000.0, math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("fn", [atm.isa, atm.density, atm.density_ratio, atm.power_altitude_factor])
def test_altitude_outside_the_model_raises_with_value(fn, h):
    """Outside -2 km .. 84.852 km (or NaN/inf) every function raises AtmosphereRangeError
    naming the value and the range."""
    with pytest.raises(AtmosphereRangeError) as info:
        fn(h)
    message = str(info.value)
    assert "altitude_m" in message and repr(h) in message and "-2000..84852 m" in message


def test_range_error_shows_numpy_scalars_as_plain_numbers():
    """A NumPy altitude (as from a state vector) reads 'altitude_m=-1e-06', not 'np.float64(...)'."""
    with pytest.raises(AtmosphereRangeError) as info:
        atm.density(np.float64(-2000.5))
    assert "altitude_m=-2000.5 " in str(info.value) and "np.float64" not in str(info.value)
