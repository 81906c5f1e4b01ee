"""Schema of ``config/plant.yaml``: how the plant integrates, times out, measures and deviates.

The mismatch knobs let robustness tests make the plant differ from the controller's nominal
vehicle (``config/vehicle.yaml``); their defaults (all 1.0 or 0.0) make the plant nominal.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fwid.config.kernels import Kernel
from fwid.config.loader import bounds, load_file
from fwid.config.vehicle import CONFIG_DIR

# Every noisy signal the plant publishes (DBC signal names); noise/bias keys must be among them.
SENSOR_SIGNALS = (
    "WHEEL_SPEED_FL", "WHEEL_SPEED_FR", "WHEEL_SPEED_RL", "WHEEL_SPEED_RR",
    "TORQUE_FB_FL", "TORQUE_FB_FR", "TORQUE_FB_RL", "TORQUE_FB_RR",
    "SUSP_DISP_FL", "SUSP_DISP_FR", "SUSP_DISP_RL", "SUSP_DISP_RR",
    "YAW_RATE", "LAT_ACCEL", "LONG_ACCEL", "ROLL_RATE",
    "STEER_WHEEL_ANGLE", "STEER_WHEEL_RATE",
)


@dataclass(frozen=True)
class Mismatch:
    """Plant-side deviations from the nominal vehicle (robustness tests); defaults are nominal."""

    mass_scale: float = field(default=1.0, metadata=bounds(0.5, 2.0))
    cg_height_offset: float = field(default=0.0, metadata=bounds(-0.3, 0.5))
    friction_scale: float = field(default=1.0, metadata=bounds(0.05, 1.5))
    tyre_cornering_stiffness_scale: float = field(default=1.0, metadata=bounds(0.3, 2.0))
    tyre_longitudinal_stiffness_scale: float = field(default=1.0, metadata=bounds(0.3, 2.0))
    sensor_noise_scale: float = field(default=1.0, metadata=bounds(0.0, 10.0))
    motor_lag_scale: float = field(default=1.0, metadata=bounds(0.1, 10.0))
    motor_torque_limit_scale: float = field(default=1.0, metadata=bounds(0.1, 2.0))  # x T_peak
    motor_power_limit_scale: float = field(default=1.0, metadata=bounds(0.1, 2.0))   # x P_peak
    # Sensor offsets added to plant.yaml's sensors.bias (SI units, as the DBC signal after decoding)
    yaw_rate_bias: float = field(default=0.0, metadata=bounds(-0.2, 0.2))          # rad/s
    roll_rate_bias: float = field(default=0.0, metadata=bounds(-0.2, 0.2))         # rad/s
    lat_accel_bias: float = field(default=0.0, metadata=bounds(-2.0, 2.0))         # m/s^2
    steer_angle_bias: float = field(default=0.0, metadata=bounds(-0.35, 0.35))     # rad, handwheel

    def sensor_bias(self) -> dict[str, float]:
        """The bias knobs by the DBC signal they offset."""
        return {"YAW_RATE": self.yaw_rate_bias, "ROLL_RATE": self.roll_rate_bias,
                "LAT_ACCEL": self.lat_accel_bias, "STEER_WHEEL_ANGLE": self.steer_angle_bias}


@dataclass(frozen=True)
class MotorGuardSettings:
    """The inverters' own limits on received commands, independent of STAB_CTRL (the motor
    side's answer to a forged or buggy command; the panda firmware's role for openpilot)."""

    max_torque: float = field(default=1000.0, metadata=bounds(0.0, 2000.0))  # N m per wheel
    # N m/s per wheel: 250 N m per 10 ms, above the daemon's 200 so that a command the
    # daemon's limiter passed is never clipped again at a late frame (9 ms gaps and less).
    max_torque_rate: float = field(default=25_000.0, metadata=bounds(100.0, 1e6))
    # Authentication failures on the command identifier within lockout_window that lock out
    # commands (the driver split is applied); the lockout ends after lockout_hold without a
    # failure. 20 per second caps a MAC search at 20 guesses/s: 2^31 / 20 s = 3.4 years for
    # an even chance at the 32-bit MAC, while a spoofer below that rate changes nothing.
    lockout_failures: int = field(default=20, metadata=bounds(1, 10_000))
    lockout_window: float = field(default=1.0, metadata=bounds(0.01, 60.0))   # s
    lockout_hold: float = field(default=2.0, metadata=bounds(0.01, 600.0))    # s


@dataclass(frozen=True)
class LowSpeedTyre:
    """Damping added to the relaxation-length slip states below ``fade_speed`` (Pacejka 2006
    sec. 8.6 recommends such a term: at standstill the relaxed slip is an undamped spring)."""

    fade_speed: float = field(metadata=bounds(0.1, 10.0))  # m/s
    longitudinal_damping: float = field(metadata=bounds(0.0, 50_000.0))  # N s/m at FNOMIN
    lateral_damping: float = field(metadata=bounds(0.0, 50_000.0))  # N s/m at FNOMIN


@dataclass(frozen=True)
class Geometry:
    front_overhang: float = field(metadata=bounds(0.2, 2.0))  # m ahead of the front axle
    rear_overhang: float = field(metadata=bounds(0.2, 2.0))  # m behind the rear axle


@dataclass(frozen=True)
class Sensors:
    noise: dict[str, float] = field(metadata=bounds(0.0, 1000.0))  # 1-sigma, SI units
    bias: dict[str, float] = field(metadata=bounds(-1000.0, 1000.0))  # SI units

    def validate(self) -> str | None:
        for group, values in (("noise", self.noise), ("bias", self.bias)):
            for key in values:
                if key not in SENSOR_SIGNALS:
                    return f"{group}.{key}: not a sensor signal"
        return None


@dataclass(frozen=True)
class PlantSettings:
    integration_step: float = field(metadata=bounds(1e-5, 0.001))  # s, fixed
    driver_step: float = field(metadata=bounds(0.001, 0.1))  # s, driver model update period
    command_timeout: float = field(metadata=bounds(0.005, 5.0))  # s without a valid command
    fallback_ramp_rate: float = field(metadata=bounds(10.0, 1e6))  # N m/s toward driver split
    brake_fade_speed: float = field(metadata=bounds(0.05, 5.0))  # m/s: regen braking fades out
    rollover_tilt: float = field(metadata=bounds(0.1, 1.5))  # rad of body roll = rolled over
    low_speed_tyre: LowSpeedTyre
    geometry: Geometry
    sensors: Sensors
    mismatch: Mismatch = field(default_factory=Mismatch)
    kernel: Kernel = Kernel.PYTHON   # how the body's step runs (body.py)
    motor_guard: MotorGuardSettings = field(default_factory=MotorGuardSettings)

    def validate(self) -> str | None:
        ratio = self.driver_step / self.integration_step
        if abs(ratio - round(ratio)) > 1e-6:
            return "driver_step: must be a whole number of integration steps"
        return None


def load_plant_settings(path: str | Path = CONFIG_DIR / "plant.yaml") -> PlantSettings:
    return load_file(path, PlantSettings)
