"""Magic Formula 5.2 tyre, pure and combined slip, no camber (Pacejka 2006, sec. 4.3.2).

ISO sign convention (as the coefficient set of Table A3.1): longitudinal slip
``kappa = (omega*Re - Vcx)/|Vcx|`` (positive drives), slip ``tan(alpha) = Vcy/|Vcx|`` (positive
when the contact point slides to the left), so ``Fy`` has the sign of ``PDY1 < 0`` times alpha.
All zeta factors are 1 (no turn slip); lambdas are 1 except friction (lambda_mu, both
directions), cornering stiffness (lambda_Kya) and longitudinal stiffness (lambda_Kxk).
Plain floats: the plant calls this four times per millisecond, and numpy on length-4 arrays
costs more in call overhead than it saves.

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

from fwid.config.vehicle import TyreCoefficients

_EPS = 1e-6  # epsilon_x, epsilon_y of (4.E11)/(4.E26): keeps B finite at zero load


class MagicFormulaTyre:
    """One tyre's steady-state force characteristic ``(kappa, tan_alpha, Fz, mu) -> (Fx, Fy)``."""

    def __init__(
        self,
        c: TyreCoefficients,
        cornering_stiffness_scale: float = 1.0,
        longitudinal_stiffness_scale: float = 1.0,
    ) -> None:
        self.c = c
        self.fz0 = c.fnomin
        self.lam_kya = cornering_stiffness_scale
        self.lam_kxk = longitudinal_stiffness_scale
        # Combined-slip normalisers G_xa0 and G_yk0 at zero opposite slip (4.E55, 4.E63):
        # they make G = 1 exactly at alpha = 0 (resp. kappa = 0).
        self._gxa0_cache: dict[float, float] = {}

    # --- pure slip ---------------------------------------------------------------------------
    def pure_longitudinal(self, kappa: float, fz: float, mu: float = 1.0) -> float:
        """Fx0 of (4.E9)-(4.E18)."""
        c = self.c
        dfz = (fz - self.fz0) / self.fz0  # (4.E2a)
        kx = kappa + c.phx1 + c.phx2 * dfz  # (4.E10, 4.E17)
        cx = c.pcx1  # (4.E11)
        dx = (c.pdx1 + c.pdx2 * dfz) * mu * fz  # (4.E12-13)
        ex = (c.pex1 + c.pex2 * dfz + c.pex3 * dfz * dfz) * (1.0 - c.pex4 * _sign(kx))  # (4.E14)
        ex = min(ex, 1.0)
        kxk = fz * (c.pkx1 + c.pkx2 * dfz) * math.exp(c.pkx3 * dfz) * self.lam_kxk  # (4.E15)
        bx = kxk / (cx * dx + _EPS)  # (4.E16)
        svx = fz * (c.pvx1 + c.pvx2 * dfz) * _mu_prime(mu)  # (4.E18)
        bk = bx * kx
        return dx * math.sin(cx * math.atan(bk - ex * (bk - math.atan(bk)))) + svx

    def pure_lateral(self, tan_alpha: float, fz: float, mu: float = 1.0) -> float:
        """Fy0 of (4.E19)-(4.E30), camber zero."""
        c = self.c
        dfz = (fz - self.fz0) / self.fz0
        ay = tan_alpha + c.phy1 + c.phy2 * dfz  # (4.E20, 4.E27)
        cy = c.pcy1  # (4.E21)
        dy = (c.pdy1 + c.pdy2 * dfz) * mu * fz  # (4.E22-23)
        ey = min((c.pey1 + c.pey2 * dfz) * (1.0 - c.pey3 * _sign(ay)), 1.0)  # (4.E24)
        kya = c.pky1 * self.fz0 * math.sin(2.0 * math.atan(fz / (c.pky2 * self.fz0)))  # (4.E25)
        kya *= self.lam_kya
        by = kya / (cy * dy + (_EPS if dy >= 0.0 else -_EPS))  # (4.E26)
        svy = fz * (c.pvy1 + c.pvy2 * dfz) * _mu_prime(mu)  # (4.E29)
        ba = by * ay
        return dy * math.sin(cy * math.atan(ba - ey * (ba - math.atan(ba)))) + svy

    def cornering_stiffness(self, fz: float) -> float:
        """K_ya of (4.E25): dFy/dtan(alpha) at the curve's origin (negative in ISO)."""
        c = self.c
        shape = math.sin(2.0 * math.atan(fz / (c.pky2 * self.fz0)))
        return c.pky1 * self.fz0 * shape * self.lam_kya

    def slip_stiffness(self, fz: float) -> float:
        """K_xk of (4.E15): dFx/dkappa at the curve's origin."""
        c = self.c
        dfz = (fz - self.fz0) / self.fz0
        return fz * (c.pkx1 + c.pkx2 * dfz) * math.exp(c.pkx3 * dfz) * self.lam_kxk

    def friction_limits(self, fz: float, mu: float) -> tuple[float, float]:
        """Peak factors D_x and |D_y| (4.E12-13, 4.E22-23), N: the friction ellipse's axes."""
        c = self.c
        dfz = (fz - self.fz0) / self.fz0
        return (c.pdx1 + c.pdx2 * dfz) * mu * fz, abs(c.pdy1 + c.pdy2 * dfz) * mu * fz

    # --- combined slip -----------------------------------------------------------------------
    def weight_longitudinal(self, kappa: float, tan_alpha: float, fz: float) -> float:
        """G_xa of (4.E50)-(4.E55): reduces Fx by lateral slip; 1 at alpha = 0."""
        c = self.c
        dfz = (fz - self.fz0) / self.fz0
        shxa = c.rhx1  # (4.E57)
        a_s = tan_alpha + shxa  # (4.E53)
        bxa = c.rbx1 * math.cos(math.atan(c.rbx2 * kappa))  # (4.E54)
        cxa = c.rcx1  # (4.E55)
        exa = min(c.rex1 + c.rex2 * dfz, 1.0)  # (4.E56)
        return _cosine_weight(bxa * a_s, cxa, exa) / _cosine_weight(bxa * shxa, cxa, exa)

    def weight_lateral(self, kappa: float, tan_alpha: float, fz: float) -> float:
        """G_yk of (4.E58)-(4.E64): reduces Fy by longitudinal slip; 1 at kappa = 0."""
        c = self.c
        dfz = (fz - self.fz0) / self.fz0
        shyk = c.rhy1  # (4.E65), RHY2 = 0
        k_s = kappa + shyk  # (4.E61)
        byk = c.rby1 * math.cos(math.atan(c.rby2 * (tan_alpha - c.rby3)))  # (4.E62)
        cyk = c.rcy1  # (4.E63)
        eyk = min(c.rey1 + c.rey2 * dfz, 1.0)  # (4.E64)
        return _cosine_weight(byk * k_s, cyk, eyk) / _cosine_weight(byk * shyk, cyk, eyk)

    def kappa_induced_lateral(self, kappa: float, tan_alpha: float, fz: float, mu: float) -> float:
        """S_Vyk of (4.E66)-(4.E67): lateral force from longitudinal slip ('ply-steer' part)."""
        c = self.c
        dfz = (fz - self.fz0) / self.fz0
        mu_y = (c.pdy1 + c.pdy2 * dfz) * mu
        dvyk = mu_y * fz * (c.rvy1 + c.rvy2 * dfz) * math.cos(math.atan(c.rvy4 * tan_alpha))
        return dvyk * math.sin(c.rvy5 * math.atan(c.rvy6 * kappa))

    def forces(self, kappa: float, tan_alpha: float, fz: float, mu: float) -> tuple[float, float]:
        """Combined-slip (Fx, Fy) in the wheel frame, N (4.E50, 4.E58). Zero at zero load."""
        if fz <= 0.0:
            return 0.0, 0.0
        fx = self.weight_longitudinal(kappa, tan_alpha, fz) * self.pure_longitudinal(kappa, fz, mu)
        fy = self.weight_lateral(kappa, tan_alpha, fz) * self.pure_lateral(tan_alpha, fz, mu)
        return fx, fy + self.kappa_induced_lateral(kappa, tan_alpha, fz, mu)

    def mirrored_forces(
        self, kappa: float, tan_alpha: float, fz: float, mu: float
    ) -> tuple[float, float]:
        """:meth:`forces` of the mirror-image tyre (mounted on the vehicle's left side)."""
        fx, fy = self.forces(kappa, -tan_alpha, fz, mu)
        return fx, -fy


def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _mu_prime(mu: float) -> float:
    """lambda'_mu = A_mu lambda_mu / (1 + (A_mu - 1) lambda_mu), A_mu = 10 (4.E8)."""
    return 10.0 * mu / (1.0 + 9.0 * mu)


def _cosine_weight(x: float, c: float, e: float) -> float:
    """The cosine form shared by the combined-slip weighting functions (4.E52), (4.E60):
    cos(C atan(x - E (x - atan x))), x being B times the shifted slip."""
    return math.cos(c * math.atan(x - e * (x - math.atan(x))))
