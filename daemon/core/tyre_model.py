"""Magic Formula 5.2 (Pacejka 2006, ch. 4), eq. (6)-(7): the controller's own tyre model.

ISO sign convention, camber zero, all lambda scalings 1 except the friction scaling, which is the
road friction estimate ``mu`` (1 = the surface the coefficient set was measured on). The slip
angle is ``alpha = atan(v_wheel_y / v_wheel_x)`` in the wheel frame, so a tyre moving to the left
(alpha > 0) pushes to the right (Fy < 0) with these coefficients (PDY1, PKY1 < 0).

In the vehicle model the longitudinal force is the input (the in-wheel motor imposes it, eq. 20),
so the longitudinal slip the tyre takes is found by inverting the pure-slip longitudinal curve
(``slip_from_force``); the combined-slip weighting G_y,kappa (Pacejka eq. 4.E62-4.E67) then
reduces the lateral force. The G_x,alpha reduction of Fx is not needed: Fx is given.
On request (``derivative=True`` / ``partials=True``) the functions also return the partial
derivatives the linearisation (eq. 23) needs, analytically; the force values are the same either
way (the nonlinear rollout of eq. 15 asks for values only).

The formulas are module functions over a plain tuple of floats (:class:`TyreParams`), so the
same source also compiles into the LTR rollout's kernel (``fwid.config.kernels``);
:class:`MagicFormulaTyre` is their interface for the rest of the core.
"""

from __future__ import annotations

from dataclasses import fields
from math import asin, atan, copysign, cos, exp, sin, tan
from typing import Literal, NamedTuple, overload

from fwid.config.kernels import kernel_part
from fwid.config.vehicle import TyreCoefficients

_PEAK_UTILISATION = 0.999   # |Fx| / Dx above which the slip is held at (almost) the peak slip
LIFTED_WHEEL_LOAD = 10.0    # N: a lifted wheel is evaluated at this load (no division by zero)


class TyreParams(NamedTuple):
    """The coefficients eq. (6)-(7) read, and constants derived from them, as plain floats."""

    fnomin: float
    phx1: float
    phx2: float
    pdx1: float
    pdx2: float
    pvx1: float
    pvx2: float
    pkx1: float
    pkx2: float
    pkx3: float
    pcx1: float
    pex1: float
    pex2: float
    pex3: float
    phy1: float
    phy2: float
    pcy1: float
    pdy1: float
    pdy2: float
    pey1: float
    pey2: float
    pvy1: float
    pvy2: float
    rey1: float
    rey2: float
    rhy1: float
    rcy1: float
    rby1: float
    rby2: float
    rby3: float
    rvy1: float
    rvy2: float
    rvy4: float
    rvy5: float
    rvy6: float
    kya_scale: float     # K_ya = PKY1 Fz0 sin(2 atan(Fz / (PKY2 Fz0)))
    kya_load: float
    ex_positive: float   # 1 - PEX4 sgn(kappa_x), sgn +1
    ex_negative: float   # sgn -1
    ey_positive: float   # 1 - PEY3 sgn(alpha_y)
    ey_negative: float


def tyre_params(c: TyreCoefficients) -> TyreParams:
    given = {f.name: float(getattr(c, f.name)) for f in fields(c)}
    return TyreParams(
        **{name: given[name] for name in TyreParams._fields if name in given},
        kya_scale=c.pky1 * c.fnomin, kya_load=c.pky2 * c.fnomin,
        ex_positive=1.0 - c.pex4, ex_negative=1.0 + c.pex4,
        ey_positive=1.0 - c.pey3, ey_negative=1.0 + c.pey3)


@kernel_part
def slip_from_force(c: TyreParams, fx: float, fz: float, mu: float,
                    derivative: bool) -> tuple[float, float]:
    """(kappa, d kappa / d fx) of the pure-slip curve at ``fx`` (the derivative 0.0 unless
    asked for); beyond the peak the slip is held at the peak slip (derivative 0)."""
    if fz < LIFTED_WHEEL_LOAD:
        fz = LIFTED_WHEEL_LOAD
    dfz = (fz - c.fnomin) / c.fnomin
    shx = c.phx1 + c.phx2 * dfz
    dx = (c.pdx1 + c.pdx2 * dfz) * mu * fz
    svx = fz * (c.pvx1 + c.pvx2 * dfz) * mu
    kx = fz * (c.pkx1 + c.pkx2 * dfz) * exp(c.pkx3 * dfz)
    cx = c.pcx1
    bx = kx / (cx * dx)
    s = (fx - svx) / dx
    saturated = abs(s) > _PEAK_UTILISATION
    if saturated:
        s = copysign(_PEAK_UTILISATION, s)
    ex_sign = c.ex_negative if s < 0.0 else c.ex_positive
    ex = (c.pex1 + c.pex2 * dfz + c.pex3 * dfz * dfz) * ex_sign
    # Cx*atan(w) = asin(s), w = (1-E) z + E atan z with z = Bx*kappa_x; Newton on z.
    target = tan(asin(s) / cx)
    z = target
    one_ex = 1.0 - ex
    for _ in range(4):
        z -= (one_ex * z + ex * atan(z) - target) / (one_ex + ex / (1.0 + z * z))
    kappa = z / bx - shx
    if saturated or not derivative:
        return kappa, 0.0
    dwdz = one_ex + ex / (1.0 + z * z)
    w = one_ex * z + ex * atan(z)
    dfx_dkappa = dx * cos(cx * atan(w)) * cx / (1.0 + w * w) * dwdz * bx
    return kappa, 1.0 / dfx_dkappa


@kernel_part
def lateral_force(c: TyreParams, alpha: float, kappa: float, fz: float, mu: float,
                  partials: bool) -> tuple[float, float, float, float]:
    """Combined-slip lateral force (eq. 7) and, with ``partials``, d/d alpha, d/d kappa,
    d/d mu (zeros without)."""
    if fz < LIFTED_WHEEL_LOAD:
        fz = LIFTED_WHEEL_LOAD
    dfz = (fz - c.fnomin) / c.fnomin
    # Pure slip, eq. (6) (Pacejka 4.E19-4.E30, camber 0).
    shy = c.phy1 + c.phy2 * dfz
    alpha_y = alpha + shy
    cy = c.pcy1
    mu_y = (c.pdy1 + c.pdy2 * dfz) * mu
    dy = mu_y * fz
    ey = (c.pey1 + c.pey2 * dfz) * (c.ey_negative if alpha_y < 0.0 else c.ey_positive)
    kya = c.kya_scale * sin(2.0 * atan(fz / c.kya_load))
    by = kya / (cy * dy)
    bxa = by * alpha_y
    w = bxa - ey * (bxa - atan(bxa))
    a = cy * atan(w)
    sin_a = sin(a)
    svy = fz * (c.pvy1 + c.pvy2 * dfz) * mu
    fy0 = dy * sin_a + svy
    # Combined slip weighting (Pacejka 4.E62-4.E67), Eyk = REY1 + REY2 dfz.
    eyk = c.rey1 + c.rey2 * dfz
    shyk = c.rhy1
    cyk = c.rcy1
    t = atan(c.rby2 * (alpha - c.rby3))
    byk = c.rby1 * cos(t)
    g0_arg = byk * shyk
    w0 = g0_arg - eyk * (g0_arg - atan(g0_arg))
    a0 = cyk * atan(w0)
    g0 = cos(a0)
    kappa_s = kappa + shyk
    g_arg = byk * kappa_s
    wk = g_arg - eyk * (g_arg - atan(g_arg))
    ak = cyk * atan(wk)
    gk_num = cos(ak)
    gyk = gk_num / g0
    # kappa-induced side force SVyk.
    ra = c.rvy4 * alpha
    cos_ra = cos(atan(ra))
    dvyk_scale = mu_y * fz * (c.rvy1 + c.rvy2 * dfz)
    dvyk = dvyk_scale * cos_ra
    rk = c.rvy6 * kappa
    b = c.rvy5 * atan(rk)
    sin_b = sin(b)
    svyk = dvyk * sin_b
    fy = gyk * fy0 + svyk
    if not partials:
        return fy, 0.0, 0.0, 0.0
    # Pure slip partials; By ~ 1/mu while Dy, SVy ~ mu.
    dw_dbxa = (1.0 - ey) + ey / (1.0 + bxa * bxa)
    da = cos(a) * cy / (1.0 + w * w) * dw_dbxa   # d a / d(By*alpha_y)
    dfy0_dalpha = dy * da * by
    dfy0_dmu = fy0 / mu - dy * da * bxa / mu
    # Weighting partials.
    dbyk_dalpha = -c.rby1 * sin(t) * c.rby2 / (1.0 + (c.rby2 * (alpha - c.rby3)) ** 2)
    dg0_dbyk = (
        -sin(a0) * cyk / (1.0 + w0 * w0)
        * ((1.0 - eyk) + eyk / (1.0 + g0_arg * g0_arg)) * shyk
    )
    dnum_darg = (
        -sin(ak) * cyk / (1.0 + wk * wk)
        * ((1.0 - eyk) + eyk / (1.0 + g_arg * g_arg))
    )
    dgyk_dkappa = dnum_darg * byk / g0
    dgyk_dbyk = (dnum_darg * kappa_s * g0 - gk_num * dg0_dbyk) / (g0 * g0)
    dgyk_dalpha = dgyk_dbyk * dbyk_dalpha
    # SVyk partials.
    ddvyk_dalpha = -dvyk_scale * ra / (1.0 + ra * ra) ** 1.5 * c.rvy4
    dsvyk_dkappa = dvyk * cos(b) * c.rvy5 * c.rvy6 / (1.0 + rk * rk)
    dfy_dalpha = dgyk_dalpha * fy0 + gyk * dfy0_dalpha + ddvyk_dalpha * sin_b
    dfy_dkappa = dgyk_dkappa * fy0 + dsvyk_dkappa
    dfy_dmu = gyk * dfy0_dmu + svyk / mu
    return fy, dfy_dalpha, dfy_dkappa, dfy_dmu


@kernel_part
def slip_mu_derivative(c: TyreParams, kappa: float, fx: float, dkappa_dfx: float, fz: float,
                       mu: float) -> float:
    """d kappa / d mu at constant ``fx`` on the pure-slip curve (``kappa``, ``dkappa_dfx``
    from :func:`slip_from_force`): Dx and SVx scale with mu, Bx with 1 / mu, so at fixed
    kappa dFx/dmu = (Fx - z dFx/dz) / mu with z = Bx (kappa + SHx), and
    d kappa / d mu = ((kappa + SHx) - Fx d kappa / d Fx) / mu."""
    dfz = (max(fz, LIFTED_WHEEL_LOAD) - c.fnomin) / c.fnomin
    return (kappa + c.phx1 + c.phx2 * dfz - fx * dkappa_dfx) / mu


class MagicFormulaTyre:
    """One tyre (all four are equal); plain floats for speed."""

    def __init__(self, c: TyreCoefficients) -> None:
        self.c = c
        self.params = tyre_params(c)

    def longitudinal_peak(self, fz: float, mu: float) -> float:
        """|Dx|, the pure-slip longitudinal peak force at this load (eq. 6)."""
        c = self.c
        dfz = (fz - c.fnomin) / c.fnomin
        return abs((c.pdx1 + c.pdx2 * dfz) * mu * fz)

    def lateral_peak(self, fz: float, mu: float) -> float:
        """|Dy|, the pure-slip lateral peak force at this load (eq. 6)."""
        c = self.c
        dfz = (fz - c.fnomin) / c.fnomin
        return abs((c.pdy1 + c.pdy2 * dfz) * mu * fz)

    @overload
    def slip_from_force(self, fx: float, fz: float, mu: float,
                        derivative: Literal[False] = False) -> float: ...
    @overload
    def slip_from_force(self, fx: float, fz: float, mu: float,
                        derivative: Literal[True]) -> tuple[float, float]: ...

    def slip_from_force(self, fx: float, fz: float, mu: float,
                        derivative: bool = False) -> float | tuple[float, float]:
        """Longitudinal slip kappa giving ``fx`` on the pure-slip curve; with ``derivative``
        (kappa, d kappa / d fx).

        Beyond the peak the slip is held at the peak slip (derivative 0).
        """
        kappa, dkappa_dfx = slip_from_force(self.params, fx, fz, mu, derivative)
        return (kappa, dkappa_dfx) if derivative else kappa

    def slip_mu_derivative(self, kappa: float, fx: float, dkappa_dfx: float, fz: float,
                           mu: float) -> float:
        """d kappa / d mu at constant ``fx`` (:func:`slip_mu_derivative`)."""
        return slip_mu_derivative(self.params, kappa, fx, dkappa_dfx, fz, mu)

    @overload
    def lateral_force(self, alpha: float, kappa: float, fz: float, mu: float,
                      partials: Literal[False] = False) -> float: ...
    @overload
    def lateral_force(self, alpha: float, kappa: float, fz: float, mu: float,
                      partials: Literal[True]) -> tuple[float, float, float, float]: ...

    def lateral_force(self, alpha: float, kappa: float, fz: float, mu: float,
                      partials: bool = False) -> float | tuple[float, float, float, float]:
        """Combined-slip lateral force (eq. 7); with ``partials`` also d/d alpha, d/d kappa,
        d/d mu: (fy, dfy_dalpha, dfy_dkappa, dfy_dmu)."""
        out = lateral_force(self.params, alpha, kappa, fz, mu, partials)
        return out if partials else out[0]
