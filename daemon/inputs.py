"""Turn the signal store into the core's immutable :class:`Measurements` snapshot: the newest
value of every input, and when it was sent (daemon/sender_clock.py)."""

from __future__ import annotations

from fwid.daemon.core.measurements import WHEELS, InputValidity, Measurements, Quad, SampleTimes
from fwid.daemon.signal_store import SignalStore

# Input group (InputValidity field) -> the CAN message that carries it.
INPUT_MESSAGES = {
    "wheel_speeds": "WHEEL_SPEEDS",
    "motor_torques": "MOTOR_TORQUE_FB",
    "suspension": "SUSPENSION_DISP",
    "imu": "IMU",
    "steering": "STEERING",
    "driver": "DRIVER",
}

# Neutral values used for a message that has never been received (its validity flag is False).
_NEUTRAL = {
    "WHEEL_SPEEDS": {f"WHEEL_SPEED_{w}": 0.0 for w in WHEELS},
    "MOTOR_TORQUE_FB": {f"TORQUE_FB_{w}": 0.0 for w in WHEELS},
    "SUSPENSION_DISP": {f"SUSP_DISP_{w}": 0.0 for w in WHEELS},
    "IMU": {"YAW_RATE": 0.0, "LAT_ACCEL": 0.0, "LONG_ACCEL": 0.0, "ROLL_RATE": 0.0},
    "STEERING": {"STEER_WHEEL_ANGLE": 0.0, "STEER_WHEEL_RATE": 0.0},
    "DRIVER": {"ACCEL_PEDAL": 0.0, "BRAKE_PEDAL": 0.0, "CTRL_ENABLE_REQ": 0.0},
}


def validity(store: SignalStore, now: float) -> InputValidity:
    return InputValidity(**{group: store.valid(message, now)
                            for group, message in INPUT_MESSAGES.items()})


def _quad(values: dict[str, float], prefix: str) -> Quad:
    fl, fr, rl, rr = (values[f"{prefix}{w}"] for w in WHEELS)
    return (fl, fr, rl, rr)


def snapshot(store: SignalStore, now: float) -> Measurements:
    """The newest value of every input, SI units, with a validity flag per input group."""
    def latest(message: str) -> dict[str, float]:
        return store.values(message) or _NEUTRAL[message]

    wheels = latest("WHEEL_SPEEDS")
    torques = latest("MOTOR_TORQUE_FB")
    suspension = latest("SUSPENSION_DISP")
    imu = latest("IMU")
    steering = latest("STEERING")
    driver = latest("DRIVER")
    return Measurements(
        time=now,
        wheel_speeds=_quad(wheels, "WHEEL_SPEED_"),
        motor_torques=_quad(torques, "TORQUE_FB_"),
        suspension_displacements=_quad(suspension, "SUSP_DISP_"),
        yaw_rate=imu["YAW_RATE"],
        lateral_accel=imu["LAT_ACCEL"],
        longitudinal_accel=imu["LONG_ACCEL"],
        roll_rate=imu["ROLL_RATE"],
        steering_wheel_angle=steering["STEER_WHEEL_ANGLE"],
        steering_wheel_rate=steering["STEER_WHEEL_RATE"],
        accel_pedal=driver["ACCEL_PEDAL"],
        brake_pedal=driver["BRAKE_PEDAL"],
        enable_request=driver["CTRL_ENABLE_REQ"] >= 0.5,
        validity=validity(store, now),
        sample_times=SampleTimes(**{group: store.states[message].sample_time
                                    for group, message in INPUT_MESSAGES.items()}),
    )
