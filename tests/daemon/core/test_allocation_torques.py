"""The passive split, the motor's torque-speed limit, the ellipse's floor and forces -> torques
(inverse of eq. 20), by hand (the ellipse itself: test_allocation.py)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from fwid.daemon.core.allocation import (
    force_limits,
    forces_to_torques,
    motor_torque_limit,
    passive_forces,
    passive_torques,
)
from fwid.daemon.core.estimation.wheel_forces import rolling_resistance_moment
from fwid.daemon.core.measurements import Measurements
from fwid.daemon.core.tyre_model import MagicFormulaTyre

PEDALS = Measurements(time=0.0, wheel_speeds=(50.0,) * 4, motor_torques=(0.0,) * 4,
                      suspension_displacements=(0.0,) * 4, yaw_rate=0.0, lateral_accel=0.0,
                      longitudinal_accel=0.0, roll_rate=0.0, steering_wheel_angle=0.0,
                      steering_wheel_rate=0.0, accel_pedal=0.4, brake_pedal=0.1,
                      enable_request=True)


def test_the_passive_split_as_torques_and_as_forces(vehicle):
    d, r = vehicle.driveline, vehicle.tyre.effective_radius
    force = 0.4 * d.max_drive_force - 0.1 * d.max_brake_force
    assert passive_torques(PEDALS, vehicle) == (force / 4 * r,) * 4
    assert passive_forces(PEDALS, vehicle) == pytest.approx((force / 4,) * 4, rel=1e-12)
    braking = dataclasses.replace(PEDALS, accel_pedal=0.0, brake_pedal=0.5)
    assert passive_torques(braking, vehicle)[0] == -0.5 * d.max_brake_force / 4 * r


def test_motor_limit_is_peak_torque_up_to_the_corner_speed_then_peak_power(vehicle):
    m = vehicle.motor
    corner = m.peak_power / m.peak_torque                 # rad/s where T_max omega = P_max
    assert motor_torque_limit(0.0, vehicle) == m.peak_torque
    assert motor_torque_limit(corner, vehicle) == m.peak_torque
    assert motor_torque_limit(-0.5 * corner, vehicle) == m.peak_torque
    for omega in (2.0 * corner, -3.0 * corner):
        assert motor_torque_limit(omega, vehicle) == pytest.approx(m.peak_power / abs(omega),
                                                                   rel=1e-12)


def test_a_used_up_ellipse_leaves_the_five_percent_floor(vehicle):
    tyre = MagicFormulaTyre(vehicle.tyre)
    dy = tyre.lateral_peak(6000.0, 1.0)
    hi = force_limits((10.0,) * 4, (6000.0,) * 4, (2.0 * dy,) * 4, 1.0, 0.95, tyre, vehicle)[1]
    assert hi == pytest.approx((0.05 * tyre.longitudinal_peak(6000.0, 1.0),) * 4, rel=1e-12)


def test_a_lifted_wheel_keeps_a_finite_ellipse(vehicle):
    tyre = MagicFormulaTyre(vehicle.tyre)
    lo, hi = force_limits((10.0,) * 4, (0.0,) * 4, (50.0,) * 4, 1.0, 0.95, tyre, vehicle)
    assert all(math.isfinite(v) and v >= 0.0 for v in hi) and lo == tuple(-h for h in hi)


def test_forces_to_torques_is_the_inverse_of_eq20_clipped_to_the_motor(vehicle):
    r, inertia = vehicle.tyre.effective_radius, vehicle.motor.wheel_spin_inertia
    forces = (1000.0, -800.0, 10000.0, 0.0)
    fz = (5000.0, 6000.0, 5500.0, 6500.0)
    omega = (40.0, 40.0, 40.0, -40.0)
    torques = forces_to_torques(forces, fz, omega, 2.0, vehicle)
    for i in (0, 1, 3):
        expected = forces[i] * r + rolling_resistance_moment(fz[i], omega[i], vehicle) + (
            inertia * 2.0)
        assert torques[i] == pytest.approx(expected, rel=1e-12)
    assert torques[2] == motor_torque_limit(40.0, vehicle)   # 3600 N m asked: clipped
    assert forces_to_torques((-10000.0,) * 4, fz, omega, 0.0, vehicle)[0] == (
        -motor_torque_limit(40.0, vehicle))
