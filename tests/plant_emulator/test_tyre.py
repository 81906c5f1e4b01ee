"""Magic Formula tyre against the coefficient set's own D and BCD (Pacejka 2006, 4.E12-25)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwid.plant_emulator.tyre import MagicFormulaTyre

LOADS = (2000.0, 4000.0, 6000.0, 9000.0)


@pytest.mark.parametrize("fz", LOADS)
def test_longitudinal_peak_and_stiffness(vehicle, fz):
    c, tyre = vehicle.tyre, MagicFormulaTyre(vehicle.tyre)
    dfz = (fz - c.fnomin) / c.fnomin
    peak = (c.pdx1 + c.pdx2 * dfz) * fz  # D_x, mu = 1
    stiffness = fz * (c.pkx1 + c.pkx2 * dfz) * math.exp(c.pkx3 * dfz)  # BCD_x = K_xk
    kappas = np.linspace(-0.6, 0.6, 24001)
    forces = np.array([tyre.pure_longitudinal(k, fz) for k in kappas])
    assert forces.max() == pytest.approx(peak, rel=1e-4)  # S_Vx = 0 in this set
    origin = -(c.phx1 + c.phx2 * dfz)  # kappa where kappa_x = 0
    h = 1e-6
    slope = (tyre.pure_longitudinal(origin + h, fz) - tyre.pure_longitudinal(origin - h, fz)) / (
        2 * h
    )
    assert slope == pytest.approx(stiffness, rel=1e-5)


@pytest.mark.parametrize("fz", LOADS)
def test_lateral_peak_and_stiffness(vehicle, fz):
    c, tyre = vehicle.tyre, MagicFormulaTyre(vehicle.tyre)
    dfz = (fz - c.fnomin) / c.fnomin
    peak = abs((c.pdy1 + c.pdy2 * dfz) * fz)  # |D_y|
    stiffness = c.pky1 * c.fnomin * math.sin(2 * math.atan(fz / (c.pky2 * c.fnomin)))
    shift = fz * (c.pvy1 + c.pvy2 * dfz) * 10 / (1 + 9)  # S_Vy at lambda_mu = 1
    alphas = np.linspace(-0.8, 0.8, 32001)
    forces = np.array([tyre.pure_lateral(a, fz) for a in alphas]) - shift
    assert np.abs(forces).max() == pytest.approx(peak, rel=1e-4)
    origin = -(c.phy1 + c.phy2 * dfz)
    h = 1e-6
    slope = (tyre.pure_lateral(origin + h, fz) - tyre.pure_lateral(origin - h, fz)) / (2 * h)
    assert slope == pytest.approx(stiffness, rel=1e-5)
    assert stiffness < 0  # ISO: a positive slip angle gives a negative force


def test_friction_scale_scales_the_peak(vehicle):
    tyre = MagicFormulaTyre(vehicle.tyre)
    kappas = np.linspace(0.0, 0.6, 6001)
    dry = max(tyre.pure_longitudinal(k, 6000.0, 1.0) for k in kappas)
    wet = max(tyre.pure_longitudinal(k, 6000.0, 0.5) for k in kappas)
    assert wet == pytest.approx(0.5 * dry, rel=1e-3)


def test_combined_weights_are_one_at_zero_opposite_slip(vehicle):
    tyre = MagicFormulaTyre(vehicle.tyre)
    for fz in LOADS:
        for kappa in (-0.3, -0.05, 0.0, 0.02, 0.2):
            assert tyre.weight_longitudinal(kappa, 0.0, fz) == pytest.approx(1.0, abs=1e-12)
        for alpha in (-0.3, -0.05, 0.0, 0.02, 0.2):
            assert tyre.weight_lateral(0.0, alpha, fz) == pytest.approx(1.0, abs=1e-12)


def test_combined_weights_fall_monotonically(vehicle):
    tyre = MagicFormulaTyre(vehicle.tyre)
    opposite = np.linspace(0.0, 0.4, 401)
    for fz in LOADS:
        for main in (0.01, 0.05, 0.15):
            gx = [tyre.weight_longitudinal(main, a, fz) for a in opposite]
            gy = [tyre.weight_lateral(k, main, fz) for k in opposite]
            assert np.all(np.diff(gx) < 0) and gx[-1] < 0.5
            assert np.all(np.diff(gy) < 0) and gy[-1] < 0.5
            fx = [abs(tyre.forces(main, a, fz, 1.0)[0]) for a in opposite]
            assert np.all(np.diff(fx) < 0)


def test_no_load_no_force(vehicle):
    assert MagicFormulaTyre(vehicle.tyre).forces(0.1, 0.1, 0.0, 1.0) == (0.0, 0.0)
