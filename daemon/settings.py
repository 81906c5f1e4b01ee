"""Schema of ``daemon.yaml``: the real-time loop, input validity and the safety limiter."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path

from fwid.config.loader import bounds, clip, load_file
from fwid.config.vehicle import CONFIG_DIR


class Schedule(enum.Enum):
    FIXED = "fixed"               # tick on absolute deadlines, drain the socket at each tick
    SENSOR_SYNC = "sensor_sync"   # tick when the sync frame arrives (deadline + timeout else)


class SafeCommand(enum.Enum):
    DRIVER_SPLIT = "driver_split"   # the driver's request split equally (passive vehicle)
    ZERO_TORQUE = "zero_torque"


SYNC_MESSAGES = ("WHEEL_SPEEDS", "MOTOR_TORQUE_FB", "SUSPENSION_DISP", "IMU", "STEERING",
                 "DRIVER")


@dataclass(frozen=True)
class LoopSettings:
    rate_hz: float = field(metadata=bounds(10.0, 1000.0))
    schedule: Schedule
    sync_message: str
    sync_timeout: float = field(metadata=bounds(0.0, 1.0))   # periods past the deadline
    realtime_priority: int = field(metadata=bounds(0, 99))   # SCHED_FIFO priority, 0 = off
    cpu_affinity: tuple[int, ...] = field(metadata=bounds(0, 1023))
    lock_memory: bool
    freeze_gc: bool


    def validate(self) -> str | None:
        if self.sync_message not in SYNC_MESSAGES:
            return f"sync_message: expected one of {list(SYNC_MESSAGES)}"
        return None


@dataclass(frozen=True)
class InputSettings:
    timeout_cycles: float = field(metadata=bounds(1.0, 100.0))
    error_threshold: int = field(metadata=bounds(1, 100))
    recovery_hold: float = field(metadata=bounds(0.0, 10.0))


@dataclass(frozen=True)
class SafetySettings:
    max_torque: float = field(metadata=bounds(0.0, 2000.0))
    max_torque_rate: float = field(metadata=bounds(100.0, 1_000_000.0))
    safe_command: SafeCommand
    shutdown_ramp_time: float = field(metadata=bounds(0.0, 0.9))


@dataclass(frozen=True)
class BusSettings:
    interface: str
    channel: str
    send_retry_budget: float = field(metadata=bounds(0.0, 0.01))
    reconnect_backoff_min: float = field(metadata=bounds(0.01, 10.0))
    reconnect_backoff_max: float = field(metadata=bounds(0.01, 60.0))

    def validate(self) -> str | None:
        problem = check_bus(self.interface, self.channel)
        if problem:
            return problem
        if self.reconnect_backoff_min > self.reconnect_backoff_max:
            return (f"reconnect_backoff_min: {self.reconnect_backoff_min} s is above "
                    f"reconnect_backoff_max ({self.reconnect_backoff_max} s)")
        return None


IFNAMSIZ = 16   # Linux: a network interface name is at most 15 characters


def check_bus(interface: str, channel: str) -> str | None:
    """Why ``interface``/``channel`` cannot name a bus, or None. An unknown interface or an empty
    channel would otherwise only show as a daemon retrying to open the bus forever."""
    from can.interfaces import VALID_INTERFACES  # python-can's own list, plug-ins included

    if interface not in VALID_INTERFACES:
        return (f"interface: {clip(interface)!r} is not a python-can interface (one of "
                f"{', '.join(sorted(VALID_INTERFACES))})")
    if not channel.strip():
        return "channel: empty"
    if not channel.isprintable() or any(c.isspace() for c in channel):
        return f"channel: {clip(channel)!r} contains white space or control characters"
    if interface == "socketcan" and (len(channel) >= IFNAMSIZ or "/" in channel):
        return f"channel: {clip(channel)!r} is not a network interface name"
    return None


def torque_limit_problem(settings: DaemonSettings, peak_torque: float) -> str | None:
    """Why these settings' torque limit does not fit motors of ``peak_torque`` (vehicle.yaml
    motor.peak_torque, N m), or None: a limiter above what the motors can give is no limit."""
    limit = settings.safety.max_torque
    if limit > peak_torque:
        return (f"safety.max_torque: {limit} N m is above the motor's peak torque "
                f"(motor.peak_torque {peak_torque} N m)")
    return None


def torque_rate_problem(plan_rate: float, settings: DaemonSettings) -> str | None:
    """Why a controller tuning planning at ``plan_rate`` (controller.yaml
    mpc.torque_rate_max, N m/s) cannot run behind these settings' limiter, or None: one rate
    for the plan and the commands, and a slower limiter would clip the increments the MPC
    plans (a faster one is a looser safety net)."""
    limit = settings.safety.max_torque_rate
    if plan_rate > limit:
        return (f"mpc.torque_rate_max: {plan_rate} N m/s is above the safety limiter's "
                f"safety.max_torque_rate {limit} N m/s: the limiter would clip the increments "
                "the MPC plans")
    return None


@dataclass(frozen=True)
class DaemonSettings:
    loop: LoopSettings
    inputs: InputSettings
    safety: SafetySettings
    bus: BusSettings
    diag_period: float = field(metadata=bounds(0.01, 10.0))


def load_daemon_settings(path: str | Path = CONFIG_DIR / "daemon.yaml") -> DaemonSettings:
    return load_file(path, DaemonSettings)
