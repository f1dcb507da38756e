"""Table 3 aerodynamic model of the ANCE (angles in rad, rates non-dimensional).

C_L  = C_L0 + C_La a + C_Lq q^ + C_Lde de
C_D  = C_D0 + k C_L^2
C_m  = C_m0 + C_ma a + C_mde de + C_mq q^
C_Y  = C_Yb b + C_Ydr dr + C_Yda da + C_Yp p^ + C_Yr r^
C_l  = C_lb b + C_lp p^ + C_lr r^ + C_lda da + C_ldr dr
C_n  = C_nb b + C_np p^ + C_nr r^ + C_nda da + C_ndr dr
with p^ = p b/(2V), q^ = q c/(2V), r^ = r b/(2V). Signs as restored in docs/model.md.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass
from functools import cached_property


@dataclass(frozen=True)
class AeroCoefficients:
    CL0: float = 0.3273
    CL_alpha: float = 5.42018
    CL_q: float = 6.22089
    CL_elevator: float = 0.0
    CD0: float = 0.0266
    CD_k: float = 0.0488
    Cm0: float = -0.0959
    Cm_alpha: float = -3.83882
    Cm_elevator: float = -2.687172
    Cm_q: float = -18.6627
    CY_beta: float = -0.32659
    CY_rudder: float = 0.2807
    CY_aileron: float = 0.002865
    CY_p: float = 0.00483
    CY_r: float = 0.421165
    Cl_beta: float = -0.13751
    Cl_p: float = -1.12683
    Cl_r: float = 0.210582
    Cl_aileron: float = 0.17419
    Cl_rudder: float = 0.042972
    Cn_beta: float = 0.189076
    Cn_p: float = -0.0322
    Cn_r: float = -0.52642
    Cn_aileron: float = 0.0292208
    Cn_rudder: float = -0.017189

    @cached_property
    def values(self) -> tuple:
        """All coefficients in field order (computed once; the dataclass is frozen)."""
        return astuple(self)


def coefficients(
    c: AeroCoefficients,
    alpha: float,
    beta: float,
    p_hat: float,
    q_hat: float,
    r_hat: float,
    elevator: float,
    aileron: float,
    rudder: float,
):
    """Return (C_L, C_D, C_Y, C_l, C_m, C_n) of Table 3."""
    (
        CL0,
        CLa,
        CLq,
        CLde,
        CD0,
        CDk,
        Cm0,
        Cma,
        Cmde,
        Cmq,
        CYb,
        CYdr,
        CYda,
        CYp,
        CYr,
        Clb,
        Clp,
        Clr,
        Clda,
        Cldr,
        Cnb,
        Cnp,
        Cnr,
        Cnda,
        Cndr,
    ) = c.values
    cl = CL0 + CLa * alpha + CLq * q_hat + CLde * elevator
    cd = CD0 + CDk * cl * cl
    cm = Cm0 + Cma * alpha + Cmde * elevator + Cmq * q_hat
    cy = CYb * beta + CYdr * rudder + CYda * aileron + CYp * p_hat + CYr * r_hat
    cl_roll = Clb * beta + Clp * p_hat + Clr * r_hat + Clda * aileron + Cldr * rudder
    cn = Cnb * beta + Cnp * p_hat + Cnr * r_hat + Cnda * aileron + Cndr * rudder
    return cl, cd, cy, cl_roll, cm, cn
