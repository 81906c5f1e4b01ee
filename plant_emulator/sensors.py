"""What the vehicle's sensors report: true values plus configured bias and white noise.

Quantisation is the DBC codec's job. Noise comes from one seeded generator, so a run is
repeatable for a seed and a call sequence.

IMU: mounted at the sprung mass's CoG, fixed to the body (it rolls and pitches with it). Its
gyro reads the body's yaw and roll rates; its accelerometers read specific force along the
body's axes: laterally ``a_y cos(phi) + (a_z + g) sin(phi)``, longitudinally
``a_x cos(theta) - (a_z + g) sin(theta)`` (roll positive = right side down, pitch positive =
nose down), where a_y is that point's lateral acceleration (the roll axis's ``a_ra`` less
``h phi''``: not the whole car's sum of tyre forces over mass), a_x the vehicle's longitudinal
and a_z the body's heave acceleration.

Suspension displacement (positive = compression) is each corner's spring travel, a state of
the corner suspension (``suspension.py``): body roll, heave and pitch against the wheel's own
motion on its tyre. The geometric, unsprung and link load paths do not move the springs.
"""

from __future__ import annotations

import math
import random

from fwid.config.vehicle import GRAVITY
from fwid.plant_emulator.settings import PlantSettings

WHEELS = ("FL", "FR", "RL", "RR")


class Sensors:
    """Adds bias and seeded Gaussian noise to true signal values."""

    def __init__(self, settings: PlantSettings, seed: int) -> None:
        mismatch = settings.mismatch
        self.noise = {k: v * mismatch.sensor_noise_scale for k, v in settings.sensors.noise.items()}
        self.bias = dict(settings.sensors.bias)
        for name, offset in mismatch.sensor_bias().items():
            self.bias[name] = self.bias.get(name, 0.0) + offset
        self._rng = random.Random(seed)

    def measure(self, name: str, value: float) -> float:
        sigma = self.noise.get(name, 0.0)
        noise = self._rng.gauss(0.0, sigma) if sigma > 0.0 else 0.0
        return value + self.bias.get(name, 0.0) + noise


def imu_specific_force(
    long_accel: float, lat_accel: float, vertical_accel: float, roll: float, pitch: float
) -> tuple[float, float]:
    """Body-fixed accelerometer readings (longitudinal, lateral), m/s^2."""
    up = vertical_accel + GRAVITY
    return (
        long_accel * math.cos(pitch) - up * math.sin(pitch),
        lat_accel * math.cos(roll) + up * math.sin(roll),
    )
