"""What the vehicle's sensors report: true values plus configured bias and white noise.

Quantisation is the DBC codec's job. Noise comes from one seeded generator, so a run is
repeatable for a seed and a call sequence. IMU at the CoG, body-fixed: a specific-force sensor
tilted by roll reads ``a_y cos(phi) + g sin(phi)`` laterally (roll positive = right side
down) and ``a_x cos(theta) - g sin(theta)`` longitudinally (pitch positive = nose down).
Suspension displacement (positive = compression) is the spring travel the body's roll and
pitch put at each corner; the geometric and unsprung load paths do not move the springs.
"""

from __future__ import annotations

import math
import random

from fwid.config.vehicle import GRAVITY, VehicleConfig
from fwid.plant_emulator.settings import PlantSettings

WHEELS = ("FL", "FR", "RL", "RR")


class SuspensionKinematics:
    """Corner spring travel from roll and the spring-borne part of the pitch transfer."""

    def __init__(self, vehicle: VehicleConfig, settings: PlantSettings) -> None:
        b, s = vehicle.body, vehicle.suspension
        self.half_track = (0.5 * b.track_front, 0.5 * b.track_front, 0.5 * b.track_rear,
                           0.5 * b.track_rear)  # fmt: skip
        self.side = (-1.0, 1.0, -1.0, 1.0)  # positive roll compresses the right side
        self.spring = (s.spring_rate_front, s.spring_rate_front, s.spring_rate_rear,
                       s.spring_rate_rear)  # fmt: skip
        self.axle = (1.0, 1.0, -1.0, -1.0)
        self.cg_height = b.cg_height + settings.mismatch.cg_height_offset
        self.spring_share = 1.0 - s.anti_squat_dive
        self.wheelbase = b.wheelbase

    def displacements(self, roll: float, fx_ground: float) -> list[float]:
        """Compression of FL, FR, RL, RR (m) for suspension roll and ground force sum."""
        per_wheel = -fx_ground * self.cg_height / self.wheelbase / 2.0 * self.spring_share
        return [
            self.side[i] * self.half_track[i] * math.sin(roll)
            + self.axle[i] * per_wheel / self.spring[i]
            for i in range(4)
        ]

    def pitch(self, fx_ground: float) -> float:
        """Quasi-static pitch angle, rad, positive nose down."""
        d = self.displacements(0.0, fx_ground)
        return (d[0] - d[2]) / self.wheelbase


class Sensors:
    """Adds bias and seeded Gaussian noise to true signal values."""

    def __init__(self, settings: PlantSettings, seed: int) -> None:
        scale = settings.mismatch.sensor_noise_scale
        self.noise = {k: v * scale for k, v in settings.sensors.noise.items()}
        self.bias = dict(settings.sensors.bias)
        self._rng = random.Random(seed)

    def measure(self, name: str, value: float) -> float:
        sigma = self.noise.get(name, 0.0)
        noise = self._rng.gauss(0.0, sigma) if sigma > 0.0 else 0.0
        return value + self.bias.get(name, 0.0) + noise


def imu_specific_force(
    long_accel: float, lat_accel: float, roll: float, pitch: float
) -> tuple[float, float]:
    """Body-fixed accelerometer readings (longitudinal, lateral), m/s^2."""
    return (
        long_accel * math.cos(pitch) - GRAVITY * math.sin(pitch),
        lat_accel * math.cos(roll) + GRAVITY * math.sin(roll),
    )
