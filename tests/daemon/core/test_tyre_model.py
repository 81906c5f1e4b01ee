"""Magic Formula values against an independent write-out of Pacejka's equations (also for a
coefficient set whose zero terms are made non-zero), partials against central finite
differences, the slip inversion against the pure-slip longitudinal curve (4.E9-4.E18)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from fwid.daemon.core.tyre_model import LIFTED_WHEEL_LOAD, MagicFormulaTyre


def pure_fx(c, kappa: float, fz: float, mu: float) -> float:
    """MF 5.2 pure longitudinal force, written out independently of the module."""
    dfz = (fz - c.fnomin) / c.fnomin
    kx = kappa + c.phx1 + c.phx2 * dfz
    d = (c.pdx1 + c.pdx2 * dfz) * mu * fz
    e = (c.pex1 + c.pex2 * dfz + c.pex3 * dfz**2) * (1 - c.pex4 * math.copysign(1, kx))
    k = fz * (c.pkx1 + c.pkx2 * dfz) * math.exp(c.pkx3 * dfz)
    b = k / (c.pcx1 * d)
    return d * math.sin(c.pcx1 * math.atan(b * kx - e * (b * kx - math.atan(b * kx)))) + (
        fz * (c.pvx1 + c.pvx2 * dfz) * mu)


CASES = [  # alpha, kappa, fz, mu
    (0.02, 0.01, 6000.0, 1.0),
    (-0.05, -0.03, 4000.0, 0.9),
    (0.12, 0.08, 9000.0, 1.0),
    (-0.20, 0.15, 2500.0, 0.5),
    (0.004, -0.002, 7000.0, 1.1),
]


@pytest.mark.parametrize("coefficients", ["vehicle", "other"])
@pytest.mark.parametrize(("alpha", "kappa", "fz", "mu"), CASES)
def test_lateral_force_partials_match_central_differences(vehicle, coefficients, alpha, kappa,
                                                          fz, mu):
    tyre = MagicFormulaTyre(vehicle.tyre if coefficients == "vehicle"
                            else other_tyre(vehicle.tyre))
    _, d_alpha, d_kappa, d_mu = tyre.lateral_force(alpha, kappa, fz, mu, partials=True)
    h = 1e-6
    fd_alpha = (tyre.lateral_force(alpha + h, kappa, fz, mu)
                - tyre.lateral_force(alpha - h, kappa, fz, mu)) / (2 * h)
    fd_kappa = (tyre.lateral_force(alpha, kappa + h, fz, mu)
                - tyre.lateral_force(alpha, kappa - h, fz, mu)) / (2 * h)
    fd_mu = (tyre.lateral_force(alpha, kappa, fz, mu + h)
             - tyre.lateral_force(alpha, kappa, fz, mu - h)) / (2 * h)
    assert d_alpha == pytest.approx(fd_alpha, rel=1e-5, abs=1e-2)
    assert d_kappa == pytest.approx(fd_kappa, rel=1e-5, abs=1e-2)
    assert d_mu == pytest.approx(fd_mu, rel=1e-5, abs=1e-2)


def test_lateral_force_signs_iso(vehicle):
    """ISO: a tyre sliding left (alpha > 0) pushes right; longitudinal slip reduces |Fy|."""
    tyre = MagicFormulaTyre(vehicle.tyre)
    fy_pure = tyre.lateral_force(0.05, 0.0, 6000.0, 1.0)
    fy_comb = tyre.lateral_force(0.05, 0.1, 6000.0, 1.0)
    assert fy_pure < -3000.0
    assert abs(fy_comb) < abs(fy_pure)
    assert abs(fy_pure) < tyre.lateral_peak(6000.0, 1.0) + abs(0.05 * 6000.0)


@pytest.mark.parametrize("share", [-0.95, -0.6, -0.2, 0.0, 0.3, 0.7, 0.95])
@pytest.mark.parametrize("fz", [2000.0, 6000.0, 10000.0])
def test_slip_from_force_inverts_the_pure_curve(vehicle, share, fz):
    tyre = MagicFormulaTyre(vehicle.tyre)
    mu = 0.9
    fx = share * tyre.longitudinal_peak(fz, mu)
    kappa, dkappa = tyre.slip_from_force(fx, fz, mu, derivative=True)
    assert pure_fx(vehicle.tyre, kappa, fz, mu) == pytest.approx(fx, abs=1e-6 * fz)
    h = 1e-3
    fd = (tyre.slip_from_force(fx + h, fz, mu) - tyre.slip_from_force(fx - h, fz, mu)) / (
        2 * h)
    assert dkappa == pytest.approx(fd, rel=1e-5)


def test_slip_beyond_the_peak_is_held_and_lifted_wheel_is_finite(vehicle):
    tyre = MagicFormulaTyre(vehicle.tyre)
    peak = tyre.longitudinal_peak(6000.0, 1.0)
    k1, d1 = tyre.slip_from_force(1.5 * peak, 6000.0, 1.0, derivative=True)
    k2 = tyre.slip_from_force(3.0 * peak, 6000.0, 1.0)
    assert k1 == k2 and d1 == 0.0 and 0.05 < k1 < 0.5
    assert all(math.isfinite(v) for v in tyre.lateral_force(0.1, 0.1, 0.0, 1.0, partials=True))


@pytest.mark.parametrize(("alpha", "kappa", "fz", "mu"), [*CASES, (0.1, 0.1, 0.0, 1.0)])
def test_value_only_evaluation_equals_the_full_one(vehicle, alpha, kappa, fz, mu):
    """The partial-free path (the eq. 15 rollout) gives bit-identical force and slip values."""
    tyre = MagicFormulaTyre(vehicle.tyre)
    assert tyre.lateral_force(alpha, kappa, fz, mu) == (
        tyre.lateral_force(alpha, kappa, fz, mu, partials=True)[0])
    for fx in (-1.5 * tyre.longitudinal_peak(fz, mu), 0.0, 300.0 * kappa, 2.0 * fz * mu):
        assert tyre.slip_from_force(fx, fz, mu) == tyre.slip_from_force(
            fx, fz, mu, derivative=True)[0]


def combined_fy(c, alpha: float, kappa: float, fz: float, mu: float) -> float:
    """MF 5.2 combined-slip lateral force, camber zero (Pacejka 2006 4.E19-4.E30 pure slip,
    4.E58-4.E67 weighting), written out independently of the module."""
    dfz = (fz - c.fnomin) / c.fnomin
    alpha_y = alpha + c.phy1 + c.phy2 * dfz
    mu_y = (c.pdy1 + c.pdy2 * dfz) * mu
    d = mu_y * fz
    e = (c.pey1 + c.pey2 * dfz) * (1 - c.pey3 * math.copysign(1, alpha_y))
    k = c.pky1 * c.fnomin * math.sin(2 * math.atan(fz / (c.pky2 * c.fnomin)))
    b = k / (c.pcy1 * d)
    fy0 = d * math.sin(c.pcy1 * math.atan(b * alpha_y - e * (b * alpha_y - math.atan(
        b * alpha_y)))) + fz * (c.pvy1 + c.pvy2 * dfz) * mu
    byk = c.rby1 * math.cos(math.atan(c.rby2 * (alpha - c.rby3)))
    eyk = c.rey1 + c.rey2 * dfz

    def weight(x: float) -> float:
        return math.cos(c.rcy1 * math.atan(byk * x - eyk * (byk * x - math.atan(byk * x))))

    gyk = weight(kappa + c.rhy1) / weight(c.rhy1)
    dvyk = mu_y * fz * (c.rvy1 + c.rvy2 * dfz) * math.cos(math.atan(c.rvy4 * alpha))
    return gyk * fy0 + dvyk * math.sin(c.rvy5 * math.atan(c.rvy6 * kappa))


def other_tyre(c):
    """The same tyre with the coefficients this vehicle's set leaves at zero made non-zero
    (E asymmetry PEX4, vertical shifts PVX1/PVX2, combined-slip curvature REY1/REY2), so
    every term of the formulas counts."""
    return dataclasses.replace(c, pex4=0.12, pvx1=0.02, pvx2=-0.01, rey1=0.3, rey2=-0.2)


@pytest.mark.parametrize("coefficients", ["vehicle", "other"])
@pytest.mark.parametrize(("alpha", "kappa", "fz", "mu"),
                         [*CASES, (0.08, -0.05, 3000.0, 0.7), (-0.03, 0.02, 11000.0, 1.0)])
def test_lateral_force_is_the_magic_formula(vehicle, coefficients, alpha, kappa, fz, mu):
    c = vehicle.tyre if coefficients == "vehicle" else other_tyre(vehicle.tyre)
    assert MagicFormulaTyre(c).lateral_force(alpha, kappa, fz, mu) == pytest.approx(
        combined_fy(c, alpha, kappa, fz, mu), rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("fz", [1500.0, 6000.0, 11000.0])
@pytest.mark.parametrize("mu", [0.4, 1.0])
def test_peaks_are_the_load_dependent_d_factors(vehicle, fz, mu):
    c = vehicle.tyre
    dfz = (fz - c.fnomin) / c.fnomin
    tyre = MagicFormulaTyre(c)
    assert tyre.longitudinal_peak(fz, mu) == pytest.approx(
        abs((c.pdx1 + c.pdx2 * dfz) * mu * fz), rel=1e-12)
    assert tyre.lateral_peak(fz, mu) == pytest.approx(
        abs((c.pdy1 + c.pdy2 * dfz) * mu * fz), rel=1e-12)


@pytest.mark.parametrize("share", [-0.9, -0.4, 0.4, 0.9])
@pytest.mark.parametrize("fz", [2500.0, 9000.0])
def test_slip_inversion_with_e_asymmetry_and_vertical_shift(vehicle, share, fz):
    c = other_tyre(vehicle.tyre)
    tyre = MagicFormulaTyre(c)
    fx = share * tyre.longitudinal_peak(fz, 0.8)
    assert pure_fx(c, tyre.slip_from_force(fx, fz, 0.8), fz, 0.8) == pytest.approx(
        fx, abs=1e-6 * fz)


def test_a_lifted_wheel_is_evaluated_at_the_floor_load(vehicle):
    tyre = MagicFormulaTyre(vehicle.tyre)
    floor = LIFTED_WHEEL_LOAD
    for fz in (0.0, floor / 2, floor):
        assert tyre.lateral_force(0.05, 0.02, fz, 1.0) == tyre.lateral_force(0.05, 0.02, floor,
                                                                             1.0)
        assert tyre.slip_from_force(5.0, fz, 1.0) == tyre.slip_from_force(5.0, floor, 1.0)
    assert tyre.lateral_force(0.05, 0.02, 2 * floor, 1.0) != tyre.lateral_force(
        0.05, 0.02, floor, 1.0)
