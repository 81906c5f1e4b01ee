"""Magic Formula 5.2 tyre, pure and combined slip, no camber (Pacejka 2006, sec. 4.3.2).

ISO sign convention (as the coefficient set of Table A3.1): longitudinal slip
``kappa = (omega*Re - Vcx)/|Vcx|`` (positive drives), slip ``tan(alpha) = Vcy/|Vcx|`` (positive
when the contact point slides to the left), so ``Fy`` has the sign of ``PDY1 < 0`` times alpha.
All zeta factors are 1 (no turn slip); lambdas are 1 except friction (lambda_mu, both
directions), cornering stiffness (lambda_Kya) and longitudinal stiffness (lambda_Kxk).
The formulas are module functions over a tuple of plain floats (:class:`TyreParams`), so the
same source runs as the reference and compiles into the plant's step (``body.py``,
``fwid.config.kernels``); :class:`MagicFormulaTyre` is their interface for everything else.

The tyre set is mirrored: Table A3.1's data are one tyre, mounted on the right; the left tyres
are its mirror images in the vehicle's x-z plane (:meth:`MagicFormulaTyre.mirrored_forces`,
``Fx_L(kappa, alpha) = Fx_R(kappa, -alpha)``, ``Fy_L(kappa, alpha) = -Fy_R(kappa, -alpha)``), so
the asymmetric shift terms (PHY1, PVY1, RHX1, ...: conicity- and ply-steer-like) change sign
with the side. Chosen over zeroing them: the data keep every term, a symmetric vehicle gives
mirror-image results, and straight ahead the two tyres of an axle push against each other like
toe instead of pulling the car to one side.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from fwid.config.kernels import kernel_part
from fwid.config.vehicle import TyreCoefficients

_EPS = 1e-6  # epsilon_x, epsilon_y of (4.E11)/(4.E26): keeps B finite at zero load


class TyreParams(NamedTuple):
    """The coefficients the formulas read (Table A3.1's names) and the three scalings."""

    fz0: float       # FNOMIN
    lam_kya: float   # lambda_Kya, cornering stiffness
    lam_kxk: float   # lambda_Kxk, longitudinal stiffness
    phx1: float
    phx2: float
    pcx1: float
    pdx1: float
    pdx2: float
    pex1: float
    pex2: float
    pex3: float
    pex4: float
    pkx1: float
    pkx2: float
    pkx3: float
    pvx1: float
    pvx2: float
    phy1: float
    phy2: float
    pcy1: float
    pdy1: float
    pdy2: float
    pey1: float
    pey2: float
    pey3: float
    pky1: float
    pky2: float
    pvy1: float
    pvy2: float
    rhx1: float
    rbx1: float
    rbx2: float
    rcx1: float
    rex1: float
    rex2: float
    rhy1: float
    rby1: float
    rby2: float
    rby3: float
    rcy1: float
    rey1: float
    rey2: float
    rvy1: float
    rvy2: float
    rvy4: float
    rvy5: float
    rvy6: float


def tyre_params(c: TyreCoefficients, cornering_stiffness_scale: float = 1.0,
                longitudinal_stiffness_scale: float = 1.0) -> TyreParams:
    given = {name: float(getattr(c, name)) for name in TyreParams._fields[3:]}
    return TyreParams(fz0=float(c.fnomin), lam_kya=float(cornering_stiffness_scale),
                      lam_kxk=float(longitudinal_stiffness_scale), **given)


# --- pure slip -------------------------------------------------------------------------------
@kernel_part
def pure_longitudinal(c: TyreParams, kappa: float, fz: float, mu: float) -> float:
    """Fx0 of (4.E9)-(4.E18)."""
    dfz = (fz - c.fz0) / c.fz0  # (4.E2a)
    kx = kappa + c.phx1 + c.phx2 * dfz  # (4.E10, 4.E17)
    cx = c.pcx1  # (4.E11)
    dx = (c.pdx1 + c.pdx2 * dfz) * mu * fz  # (4.E12-13)
    ex = (c.pex1 + c.pex2 * dfz + c.pex3 * dfz * dfz) * (1.0 - c.pex4 * _sign(kx))  # (4.E14)
    ex = min(ex, 1.0)
    kxk = fz * (c.pkx1 + c.pkx2 * dfz) * math.exp(c.pkx3 * dfz) * c.lam_kxk  # (4.E15)
    bx = kxk / (cx * dx + _EPS)  # (4.E16)
    svx = fz * (c.pvx1 + c.pvx2 * dfz) * _mu_prime(mu)  # (4.E18)
    bk = bx * kx
    return dx * math.sin(cx * math.atan(bk - ex * (bk - math.atan(bk)))) + svx


@kernel_part
def pure_lateral(c: TyreParams, tan_alpha: float, fz: float, mu: float) -> float:
    """Fy0 of (4.E19)-(4.E30), camber zero."""
    dfz = (fz - c.fz0) / c.fz0
    ay = tan_alpha + c.phy1 + c.phy2 * dfz  # (4.E20, 4.E27)
    cy = c.pcy1  # (4.E21)
    dy = (c.pdy1 + c.pdy2 * dfz) * mu * fz  # (4.E22-23)
    ey = min((c.pey1 + c.pey2 * dfz) * (1.0 - c.pey3 * _sign(ay)), 1.0)  # (4.E24)
    kya = cornering_stiffness(c, fz)  # (4.E25)
    by = kya / (cy * dy + (_EPS if dy >= 0.0 else -_EPS))  # (4.E26)
    svy = fz * (c.pvy1 + c.pvy2 * dfz) * _mu_prime(mu)  # (4.E29)
    ba = by * ay
    return dy * math.sin(cy * math.atan(ba - ey * (ba - math.atan(ba)))) + svy


@kernel_part
def cornering_stiffness(c: TyreParams, fz: float) -> float:
    """K_ya of (4.E25): dFy/dtan(alpha) at the curve's origin (negative in ISO)."""
    shape = math.sin(2.0 * math.atan(fz / (c.pky2 * c.fz0)))
    return c.pky1 * c.fz0 * shape * c.lam_kya


@kernel_part
def friction_limits(c: TyreParams, fz: float, mu: float) -> tuple[float, float]:
    """Peak factors D_x and |D_y| (4.E12-13, 4.E22-23), N: the friction ellipse's axes."""
    dfz = (fz - c.fz0) / c.fz0
    return (c.pdx1 + c.pdx2 * dfz) * mu * fz, abs(c.pdy1 + c.pdy2 * dfz) * mu * fz


# --- combined slip ---------------------------------------------------------------------------
@kernel_part
def weight_longitudinal(c: TyreParams, kappa: float, tan_alpha: float, fz: float) -> float:
    """G_xa of (4.E50)-(4.E55): reduces Fx by lateral slip; 1 at alpha = 0."""
    dfz = (fz - c.fz0) / c.fz0
    shxa = c.rhx1  # (4.E57)
    a_s = tan_alpha + shxa  # (4.E53)
    bxa = c.rbx1 * math.cos(math.atan(c.rbx2 * kappa))  # (4.E54)
    cxa = c.rcx1  # (4.E55)
    exa = min(c.rex1 + c.rex2 * dfz, 1.0)  # (4.E56)
    return _cosine_weight(bxa * a_s, cxa, exa) / _cosine_weight(bxa * shxa, cxa, exa)


@kernel_part
def weight_lateral(c: TyreParams, kappa: float, tan_alpha: float, fz: float) -> float:
    """G_yk of (4.E58)-(4.E64): reduces Fy by longitudinal slip; 1 at kappa = 0."""
    dfz = (fz - c.fz0) / c.fz0
    shyk = c.rhy1  # (4.E65), RHY2 = 0
    k_s = kappa + shyk  # (4.E61)
    byk = c.rby1 * math.cos(math.atan(c.rby2 * (tan_alpha - c.rby3)))  # (4.E62)
    cyk = c.rcy1  # (4.E63)
    eyk = min(c.rey1 + c.rey2 * dfz, 1.0)  # (4.E64)
    return _cosine_weight(byk * k_s, cyk, eyk) / _cosine_weight(byk * shyk, cyk, eyk)


@kernel_part
def kappa_induced_lateral(c: TyreParams, kappa: float, tan_alpha: float, fz: float,
                          mu: float) -> float:
    """S_Vyk of (4.E66)-(4.E67): lateral force from longitudinal slip ('ply-steer' part)."""
    dfz = (fz - c.fz0) / c.fz0
    mu_y = (c.pdy1 + c.pdy2 * dfz) * mu
    dvyk = mu_y * fz * (c.rvy1 + c.rvy2 * dfz) * math.cos(math.atan(c.rvy4 * tan_alpha))
    return dvyk * math.sin(c.rvy5 * math.atan(c.rvy6 * kappa))


@kernel_part
def combined_forces(c: TyreParams, kappa: float, tan_alpha: float, fz: float,
                    mu: float) -> tuple[float, float]:
    """Combined-slip (Fx, Fy) in the wheel frame, N (4.E50, 4.E58). Zero at zero load."""
    if fz <= 0.0:
        return 0.0, 0.0
    fx = weight_longitudinal(c, kappa, tan_alpha, fz) * pure_longitudinal(c, kappa, fz, mu)
    fy = weight_lateral(c, kappa, tan_alpha, fz) * pure_lateral(c, tan_alpha, fz, mu)
    return fx, fy + kappa_induced_lateral(c, kappa, tan_alpha, fz, mu)


@kernel_part
def mirrored_forces(c: TyreParams, kappa: float, tan_alpha: float, fz: float,
                    mu: float) -> tuple[float, float]:
    """:func:`combined_forces` of the mirror-image tyre (mounted on the vehicle's left side)."""
    fx, fy = combined_forces(c, kappa, -tan_alpha, fz, mu)
    return fx, -fy


@kernel_part
def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@kernel_part
def _mu_prime(mu: float) -> float:
    """lambda'_mu = A_mu lambda_mu / (1 + (A_mu - 1) lambda_mu), A_mu = 10 (4.E8)."""
    return 10.0 * mu / (1.0 + 9.0 * mu)


@kernel_part
def _cosine_weight(x: float, c: float, e: float) -> float:
    """The cosine form shared by the combined-slip weighting functions (4.E52), (4.E60):
    cos(C atan(x - E (x - atan x))), x being B times the shifted slip."""
    return math.cos(c * math.atan(x - e * (x - math.atan(x))))


class MagicFormulaTyre:
    """One tyre's steady-state force characteristic ``(kappa, tan_alpha, Fz, mu) -> (Fx, Fy)``:
    the functions above bound to one coefficient set."""

    def __init__(
        self,
        c: TyreCoefficients,
        cornering_stiffness_scale: float = 1.0,
        longitudinal_stiffness_scale: float = 1.0,
    ) -> None:
        self.params = tyre_params(c, cornering_stiffness_scale, longitudinal_stiffness_scale)

    def pure_longitudinal(self, kappa: float, fz: float, mu: float = 1.0) -> float:
        return pure_longitudinal(self.params, kappa, fz, mu)

    def pure_lateral(self, tan_alpha: float, fz: float, mu: float = 1.0) -> float:
        return pure_lateral(self.params, tan_alpha, fz, mu)

    def cornering_stiffness(self, fz: float) -> float:
        return cornering_stiffness(self.params, fz)

    def friction_limits(self, fz: float, mu: float) -> tuple[float, float]:
        return friction_limits(self.params, fz, mu)

    def weight_longitudinal(self, kappa: float, tan_alpha: float, fz: float) -> float:
        return weight_longitudinal(self.params, kappa, tan_alpha, fz)

    def weight_lateral(self, kappa: float, tan_alpha: float, fz: float) -> float:
        return weight_lateral(self.params, kappa, tan_alpha, fz)

    def forces(self, kappa: float, tan_alpha: float, fz: float, mu: float) -> tuple[float, float]:
        return combined_forces(self.params, kappa, tan_alpha, fz, mu)

    def mirrored_forces(
        self, kappa: float, tan_alpha: float, fz: float, mu: float
    ) -> tuple[float, float]:
        return mirrored_forces(self.params, kappa, tan_alpha, fz, mu)
