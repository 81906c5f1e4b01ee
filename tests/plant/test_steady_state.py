"""Steady cornering and straight-line motion against analytic references from the same data.

References: linear bicycle model (Gillespie 1992, ch. 6) with axle cornering stiffness from
MF 4.E25 at the static loads; roll gradient from the roll-moment balance; lateral load transfer
from the elastic + geometric + unsprung formula (Milliken 1995, ch. 18); Newton's law with the
wheels' rotational inertia; the analytic coast-down solution of m_eff v' = -f_r m g - c v^2.
"""

from __future__ import annotations

import math

import pytest

from config.vehicle import GRAVITY
from plant_emulator.driver import DriverInputs
from plant_emulator.plant import Plant


def _axle_cornering_stiffness(vehicle, fz: float) -> float:
    c = vehicle.tyre
    return 2 * abs(c.pky1 * c.fnomin * math.sin(2 * math.atan(fz / (c.pky2 * c.fnomin))))


def _bicycle(vehicle, speed):
    """Understeer gradient at the axle loads of steady driving against drag: the tyres push
    ``drag`` at the ground, which moves ``drag * h_cg / L`` from the front to the rear axle
    (the gradient is a small difference, so this 1-2 % load shift changes it by 5-15 %)."""
    b, d = vehicle.body, vehicle.driveline
    drag = 0.5 * d.air_density * d.drag_area * speed**2
    shift = drag * b.cg_height / b.wheelbase / 2  # per wheel
    fl, _, rl, _ = vehicle.static_wheel_loads()
    cf = _axle_cornering_stiffness(vehicle, fl - shift)
    cr = _axle_cornering_stiffness(vehicle, rl + shift)
    understeer = b.mass * (b.cg_to_rear_axle / cf - b.cg_to_front_axle / cr) / b.wheelbase
    return understeer  # rad per m/s^2 of lateral acceleration


@pytest.mark.parametrize("speed", [15.0, 25.0])
def test_understeer_gradient_and_yaw_rate_gain(vehicle, steady_turn, speed):
    swa = 6.0  # deg handwheel: about 1 m/s^2, the linear range
    left, right = steady_turn(speed, swa), steady_turn(speed, -swa)
    # Half the left-right difference removes the tyre data's conicity/ply-steer offsets.
    yaw_rate = 0.5 * (left.body.yaw_rate - right.body.yaw_rate)
    lat = 0.5 * (left.body.lat_accel - right.body.lat_accel)
    delta = math.radians(swa) / vehicle.driveline.steering_ratio
    b, k = vehicle.body, _bicycle(vehicle, speed)
    gain_reference = speed / (b.wheelbase + k * speed**2)
    understeer = delta / lat - b.wheelbase / speed**2
    # Conditioning: K = m (l_r/C_f - l_f/C_r)/L is a difference of two terms 11x larger than
    # itself here, so a 0.7 % axle-stiffness effect the linear model leaves out (MF curvature at
    # the S_Hy-shifted operating point, combined slip from the drive torque, lateral transfer)
    # moves K by 8 %. Measured: +16 % at both speeds (yaw-rate gain -0.8 % / -2.2 %).
    assert yaw_rate / delta == pytest.approx(gain_reference, rel=0.03)
    assert understeer == pytest.approx(k, rel=0.20)


def test_steady_roll_gradient(vehicle, steady_turn):
    plant = steady_turn(20.0, 40.0)
    ms, h = plant.body.sprung_mass, plant.body.roll_lever
    k = vehicle.suspension.roll_stiffness
    gradient = ms * h / (k - ms * GRAVITY * h)  # rad per m/s^2, phi = K^-1 (m_s h a + m_s g h phi)
    assert plant.body.roll / plant.body.lat_accel == pytest.approx(gradient, rel=0.005)
    assert abs(plant.body.roll_rate) < 1e-3


def test_steady_lateral_load_transfer(vehicle, steady_turn):
    plant = steady_turn(20.0, 60.0)
    body, b, s = plant.body, vehicle.body, vehicle.suspension
    a = body.lat_accel
    ms = body.sprung_mass
    h = body.roll_lever
    roll = ms * h * a / (s.roll_stiffness - ms * GRAVITY * h)
    share = s.roll_stiffness_share_front
    r_u = vehicle.tyre.effective_radius
    front = (share * s.roll_stiffness * roll
             + ms * a * b.cg_to_rear_axle / b.wheelbase * b.roll_centre_height_front
             + 2 * s.unsprung_mass_front * a * r_u) / b.track_front  # fmt: skip
    rear = ((1 - share) * s.roll_stiffness * roll
            + ms * a * b.cg_to_front_axle / b.wheelbase * b.roll_centre_height_rear
            + 2 * s.unsprung_mass_rear * a * r_u) / b.track_rear  # fmt: skip
    loads = body.loads
    assert a > 4.0 and min(loads) > 0.0
    assert 0.5 * (loads[1] - loads[0]) == pytest.approx(front, rel=0.01)
    assert 0.5 * (loads[3] - loads[2]) == pytest.approx(rear, rel=0.01)
    # The geometric path is a real share (PAPER-NOTES: eq. 15 alone misses it).
    geometric = ms * a * b.roll_centre_height_front * b.cg_to_rear_axle / b.wheelbase
    assert geometric / b.track_front > 0.1 * front


def _straight(vehicle, settings, speed, torque, seconds):
    plant = Plant(vehicle, settings)
    plant.body.reset(speed)
    samples = []
    for _ in range(round(seconds / 0.01)):
        plant.apply_motor_commands((torque,) * 4, "ACTIVE")
        plant.step(0.01)
        samples.append((plant.time, plant.body.vx))
    return samples


def _reference_speed(vehicle, v0, torque, seconds):
    """RK4 on m_eff v' = 4T/R - f_r m g - c v|v| (an independent integrator)."""
    m, r = vehicle.body.mass, vehicle.tyre.effective_radius
    m_eff = m + 4 * vehicle.motor.wheel_spin_inertia / r**2
    c = 0.5 * vehicle.driveline.air_density * vehicle.driveline.drag_area

    def f(v):
        return (
            4 * torque / r - vehicle.tyre.rolling_resistance * m * GRAVITY - c * v * abs(v)
        ) / m_eff

    v, h = v0, 1e-3
    for _ in range(round(seconds / h)):
        k1 = f(v)
        k2 = f(v + h / 2 * k1)
        k3 = f(v + h / 2 * k2)
        k4 = f(v + h * k3)
        v += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return v


def test_constant_torque_follows_newton(vehicle, settings):
    torque = 300.0  # N m per wheel, well inside adhesion and motor limits
    samples = _straight(vehicle, settings, 10.0, torque, 8.0)
    t0, v0 = samples[199]  # after the motor lag and slip transients (2 s)
    t1, v1 = samples[-1]
    assert v1 == pytest.approx(_reference_speed(vehicle, v0, torque, t1 - t0), rel=2e-3)
    assert v1 - v0 > 3.0


def test_coast_down_matches_the_analytic_decay(vehicle, settings):
    samples = _straight(vehicle, settings, 30.0, 0.0, 30.0)
    m, r = vehicle.body.mass, vehicle.tyre.effective_radius
    m_eff = m + 4 * vehicle.motor.wheel_spin_inertia / r**2
    a = vehicle.tyre.rolling_resistance * m * GRAVITY
    c = 0.5 * vehicle.driveline.air_density * vehicle.driveline.drag_area
    t0, v0 = samples[99]
    for t, v in samples[100::300]:
        # v(t) = sqrt(a/c) tan(atan(v0 sqrt(c/a)) - sqrt(a c) (t - t0) / m_eff)
        reference = math.sqrt(a / c) * math.tan(
            math.atan(v0 * math.sqrt(c / a)) - math.sqrt(a * c) * (t - t0) / m_eff
        )
        assert v == pytest.approx(reference, rel=2e-3)
    assert samples[-1][1] < 0.8 * 30.0


def test_standstill_start_and_stop(vehicle, settings):
    plant = Plant(vehicle, settings)
    plant.set_driver_inputs(DriverInputs(accel_pedal=0.5))
    plant.step(5.0)
    assert plant.body.vx > 5.0
    plant.set_driver_inputs(DriverInputs(brake_pedal=1.0))
    plant.step(8.0)
    assert abs(plant.body.vx) < 0.05 and all(abs(w) < 0.5 for w in plant.body.omega)
