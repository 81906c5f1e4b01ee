"""Wheel force limits of eq. (26): the motor at the wheel speed and the friction ellipse, against
the Magic Formula peaks computed by hand from the coefficients (Pacejka eq. 4.E13, 4.E24)."""

from __future__ import annotations

import math

import pytest

from fwid.daemon.core.allocation import NO_WHEEL, force_limits
from fwid.daemon.core.measurements import WHEELS
from fwid.daemon.core.tyre_model import MagicFormulaTyre


def peaks_by_hand(vehicle, fz: float, mu: float) -> tuple[float, float]:
    c = vehicle.tyre
    dfz = (fz - c.fnomin) / c.fnomin
    return abs((c.pdx1 + c.pdx2 * dfz) * mu * fz), abs((c.pdy1 + c.pdy2 * dfz) * mu * fz)


@pytest.mark.parametrize("lateral_share", [0.0, 0.5, 0.8])
def test_the_longitudinal_bound_lies_on_the_friction_ellipse(vehicle, lateral_share):
    """Where adhesion binds (low load, low mu, below the motor limit) the bound F satisfies
    (F / Dx)^2 + (Fy / Dy)^2 = margin^2: the more lateral force a tyre carries, the less
    longitudinal force it is given."""
    margin, mu = 0.95, 0.5
    fz = (3000.0, 3500.0, 2500.0, 4000.0)
    tyre = MagicFormulaTyre(vehicle.tyre)
    fy = tuple(lateral_share * margin * peaks_by_hand(vehicle, f, mu)[1] for f in fz)
    omega = 10.0   # rad/s: the motor allows its peak torque, 1000 N m / 0.36 m = 2.8 kN
    lo, hi = force_limits((omega,) * 4, fz, fy, mu, margin, tyre, vehicle)
    for i in range(4):
        dx, dy = peaks_by_hand(vehicle, fz[i], mu)
        expected = margin * dx * math.sqrt(1.0 - lateral_share ** 2)
        assert expected < vehicle.motor.peak_torque / vehicle.tyre.effective_radius
        assert hi[i] == pytest.approx(expected, rel=1e-9)
        assert lo[i] == pytest.approx(-expected, rel=1e-9)
        assert (hi[i] / dx) ** 2 + (fy[i] / dy) ** 2 == pytest.approx(margin ** 2, rel=1e-9)


def test_the_motor_limits_a_tyre_with_grip_to_spare(vehicle):
    """High load and friction, no lateral force: the motor's power at the wheel speed binds,
    P / (|omega| r) (75 kW at 150 rad/s: 500 N m)."""
    tyre = MagicFormulaTyre(vehicle.tyre)
    omega = 150.0
    lo, hi = force_limits((omega,) * 4, (6500.0,) * 4, (0.0,) * 4, 1.0, 0.95, tyre, vehicle)
    expected = vehicle.motor.peak_power / omega / vehicle.tyre.effective_radius
    assert hi == pytest.approx((expected,) * 4, rel=1e-9)
    assert lo == pytest.approx((-expected,) * 4, rel=1e-9)


def test_a_traded_wheel_is_bounded_by_its_longitudinal_peak_alone(vehicle):
    """A wheel marked in trade_lateral gets margin x Dx whatever lateral force it carries (it
    gives that up for the longitudinal force); the others stay on their ellipse."""
    margin, mu = 0.95, 0.5
    fz = (3000.0, 3500.0, 2500.0, 4000.0)
    tyre = MagicFormulaTyre(vehicle.tyre)
    fy = tuple(0.9 * margin * peaks_by_hand(vehicle, f, mu)[1] for f in fz)
    fronts = (True, True, False, False)
    lo, hi = force_limits((10.0,) * 4, fz, fy, mu, margin, tyre, vehicle, fronts)
    for i in range(4):
        dx = peaks_by_hand(vehicle, fz[i], mu)[0]
        expected = margin * dx * (1.0 if i < 2 else math.sqrt(1.0 - 0.9 ** 2))
        assert hi[i] == pytest.approx(expected, rel=1e-9)
        assert lo[i] == pytest.approx(-expected, rel=1e-9)


def test_the_wheels_are_ordered_fronts_first():
    """The controller's (front, front, rear, rear) trade flags follow this order."""
    assert WHEELS == ("FL", "FR", "RL", "RR")
    assert not any(NO_WHEEL)
