"""The immutable snapshot the I/O shell hands the control core every tick (SI units)."""

from __future__ import annotations

from dataclasses import dataclass

WHEELS = ("FL", "FR", "RL", "RR")

Quad = tuple[float, float, float, float]


@dataclass(frozen=True)
class InputValidity:
    """Which input groups are fresh and valid this tick (one flag per CAN message)."""

    wheel_speeds: bool = True
    motor_torques: bool = True
    suspension: bool = True
    imu: bool = True
    steering: bool = True
    driver: bool = True

    @property
    def all_valid(self) -> bool:
        return all(
            (self.wheel_speeds, self.motor_torques, self.suspension, self.imu, self.steering,
             self.driver)
        )


@dataclass(frozen=True)
class SampleTimes:
    """When each input group's newest values were sent (s, the core's clock, on the sender's
    cycle grid: ``fwid.daemon.sender_clock``; None: at the snapshot's ``time``). Derivatives
    and the steering extrapolation are timed by these, so neither a tick that comes before its
    cycle's frame nor a frame's varying latency bends them."""

    wheel_speeds: float | None = None
    motor_torques: float | None = None
    suspension: float | None = None
    imu: float | None = None
    steering: float | None = None
    driver: float | None = None


@dataclass(frozen=True)
class Measurements:
    """Latest decoded inputs, SI units, wheel order FL, FR, RL, RR."""

    time: float                      # s, the core's clock (monotonic in the daemon)
    wheel_speeds: Quad               # rad/s
    motor_torques: Quad              # N m, inverter feedback
    suspension_displacements: Quad   # m, positive in compression
    yaw_rate: float                  # rad/s, positive to the left (ISO 8855)
    lateral_accel: float             # m/s^2, body-fixed, includes the gravity part of roll
    longitudinal_accel: float        # m/s^2, body-fixed
    roll_rate: float                 # rad/s, positive right side down (ISO 8855)
    steering_wheel_angle: float      # rad, positive to the left
    steering_wheel_rate: float       # rad/s
    accel_pedal: float               # 0..1
    brake_pedal: float               # 0..1
    enable_request: bool
    validity: InputValidity = InputValidity()
    sample_times: SampleTimes = SampleTimes()

    def sample_time(self, group: str) -> float:
        """When the values of ``group`` (an :class:`InputValidity` field) were sent, s."""
        sent = getattr(self.sample_times, group)
        return self.time if sent is None else sent
