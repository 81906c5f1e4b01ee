"""The daemon's frames as SI signal dictionaries for the contract encoder."""

from __future__ import annotations

from dataclasses import dataclass

from fwid.daemon.core.measurements import WHEELS, Quad
from fwid.daemon.health import SystemState

CMD_STATES = {"ZERO_TORQUE": 0, "PASSIVE": 1, "ACTIVE": 2, "SAFE_RAMP": 3}

FAULT_SIGNALS = (
    "FAULT_WHEEL_SPEED", "FAULT_IMU", "FAULT_STEERING", "FAULT_DRIVER", "FAULT_SUSPENSION",
    "FAULT_TORQUE_FB", "FAULT_E2E", "FAULT_RANGE", "FAULT_SOLVER", "FAULT_CORE", "FAULT_BUS",
    "FAULT_OVERRUN",
)


@dataclass(frozen=True)
class StatusReport:
    mode: int                 # CTRL_MODE value
    state: SystemState
    ltr_predicted: float
    yaw_rate_ref: float       # rad/s
    speed_ref: float          # m/s
    faults: frozenset[str]    # names from FAULT_SIGNALS
    overrun_count: int


def torque_command(torques: Quad, cmd_state: str) -> dict[str, float]:
    signals = {f"TORQUE_CMD_{w}": t for w, t in zip(WHEELS, torques, strict=True)}
    signals["CMD_STATE"] = CMD_STATES[cmd_state]
    return signals


def status(report: StatusReport) -> dict[str, float]:
    signals = {
        "CTRL_MODE": report.mode,
        "SYSTEM_STATE": int(report.state),
        "LTR_PREDICTED": report.ltr_predicted,
        "YAW_RATE_REF": report.yaw_rate_ref,
        "SPEED_REF": max(report.speed_ref, 0.0),
        "OVERRUN_COUNT": report.overrun_count % 16,
    }
    signals.update({name: float(name in report.faults) for name in FAULT_SIGNALS})
    return signals


def diagnostics(tick_time_max: float, lateness_max: float, solver_iterations: int,
                solver_status: int, overrun_total: int) -> dict[str, float]:
    return {
        "TICK_TIME_MAX": tick_time_max,
        "TICK_LATENESS_MAX": lateness_max,
        "SOLVER_ITERATIONS": min(solver_iterations, 1000),
        "SOLVER_STATUS": solver_status,
        "OVERRUN_TOTAL": overrun_total % 1024,
    }
