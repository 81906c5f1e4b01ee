"""The driver: pedals to force, a speed-holding foot, and a path-following (pure pursuit) hand.

The pedal map is the vehicle's (``vehicle.driveline``): full accelerator asks
``max_drive_force``, full brake ``max_brake_force`` (regenerative, through the motors), faded
to zero at standstill so the motors never reverse the car. The passive vehicle applies that
request split equally over the four wheels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fwid.config.vehicle import GRAVITY, VehicleConfig


@dataclass
class DriverInputs:
    steer_wheel_angle: float = 0.0  # rad, positive left
    steer_wheel_rate: float = 0.0  # rad/s
    accel_pedal: float = 0.0  # 0..1
    brake_pedal: float = 0.0  # 0..1


def requested_force(
    vehicle: VehicleConfig, inputs: DriverInputs, speed: float, brake_fade_speed: float
) -> float:
    """Total longitudinal force the pedals ask for, N (eq. 10's F_xd)."""
    d = vehicle.driveline
    fade = min(1.0, max(speed, 0.0) / brake_fade_speed)
    return inputs.accel_pedal * d.max_drive_force - inputs.brake_pedal * d.max_brake_force * fade


def equal_split_torques(vehicle: VehicleConfig, force: float) -> tuple[float, float, float, float]:
    """The passive command: ``force`` split equally, as wheel torques (N m)."""
    torque = force / 4.0 * vehicle.tyre.effective_radius
    return (torque, torque, torque, torque)


class SpeedHolder:
    """PI speed control through the pedals, with drag and rolling-resistance feedforward."""

    def __init__(self, vehicle: VehicleConfig, gain: float = 0.8, integral_gain: float = 0.3):
        self.vehicle = vehicle
        self.gain = gain  # (m/s^2) per (m/s)
        self.integral_gain = integral_gain
        self.integral = 0.0

    def pedals(self, target: float, speed: float, dt: float) -> tuple[float, float]:
        v = self.vehicle
        error = target - speed
        self.integral = max(-2.0, min(2.0, self.integral + self.integral_gain * error * dt))
        resist = (
            0.5 * v.driveline.air_density * v.driveline.drag_area * speed * abs(speed)
            + v.tyre.rolling_resistance * v.body.mass * GRAVITY
        )
        force = v.body.mass * (self.gain * error + self.integral) + resist
        if force >= 0.0:
            return min(1.0, force / v.driveline.max_drive_force), 0.0
        return 0.0, min(1.0, -force / v.driveline.max_brake_force)


class HandwheelActuator:
    """A human arm: rate-limited first-order tracking of a desired handwheel angle."""

    def __init__(self, max_rate: float, time_constant: float) -> None:
        self.max_rate = max_rate
        self.time_constant = time_constant
        self.angle = 0.0
        self.rate = 0.0

    def track(self, desired: float, dt: float) -> None:
        rate = (desired - self.angle) / max(self.time_constant, dt)
        rate = max(-self.max_rate, min(self.max_rate, rate))
        self.angle += rate * dt
        self.rate = rate


def pure_pursuit_steer(
    wheelbase: float, x: float, y: float, yaw: float, target_x: float, target_y: float
) -> float:
    """Road-wheel angle that puts the vehicle on an arc through the target (Coulter 1992)."""
    dx, dy = target_x - x, target_y - y
    lateral = -math.sin(yaw) * dx + math.cos(yaw) * dy  # target in the vehicle frame
    distance_sq = dx * dx + dy * dy
    if distance_sq < 1e-6:
        return 0.0
    return math.atan(2.0 * wheelbase * lateral / distance_sq)
