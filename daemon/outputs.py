"""The daemon's frames as SI signal dictionaries for the contract encoder.

A value outside its signal's DBC range saturates in the encoder (solver iterations above 1000
are sent as 1000); the overrun counters wrap at their DBC field width instead
(CTRL_STATUS.OVERRUN_COUNT modulo 16, CTRL_DIAG.OVERRUN_TOTAL modulo 1024).
"""

from __future__ import annotations

from dataclasses import dataclass

from fwid.daemon.core.measurements import WHEELS, Quad
from fwid.dbc.contract import Contract
from fwid.dbc.enums import CommandState, SolverStatus, SystemState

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
    overrun_count: int        # total; wrapped at the field width here


class OutputSignals:
    """Signal dictionaries of MOTOR_TORQUE_CMD, CTRL_STATUS and CTRL_DIAG."""

    def __init__(self, contract: Contract) -> None:
        self.overrun_count_modulo = contract.messages["CTRL_STATUS"].signal(
            "OVERRUN_COUNT").modulo
        self.overrun_total_modulo = contract.messages["CTRL_DIAG"].signal(
            "OVERRUN_TOTAL").modulo

    @staticmethod
    def torque_command(torques: Quad, cmd_state: CommandState) -> dict[str, float]:
        signals = {f"TORQUE_CMD_{w}": t for w, t in zip(WHEELS, torques, strict=True)}
        signals["CMD_STATE"] = int(cmd_state)
        return signals

    def status(self, report: StatusReport) -> dict[str, float]:
        signals = {
            "CTRL_MODE": report.mode,
            "SYSTEM_STATE": int(report.state),
            "LTR_PREDICTED": report.ltr_predicted,
            "YAW_RATE_REF": report.yaw_rate_ref,
            "SPEED_REF": max(report.speed_ref, 0.0),
            "OVERRUN_COUNT": report.overrun_count % self.overrun_count_modulo,
        }
        signals.update({name: float(name in report.faults) for name in FAULT_SIGNALS})
        return signals

    @staticmethod
    def security(counts: dict[str, int], fault: bool, syncing: bool) -> dict[str, float]:
        """CTRL_SECURITY: refusals by kind (the encoder wraps them at the field width), the
        fault bit and whether an input is resynchronising its freshness value."""
        return {
            "BAD_MAC_COUNT": counts["bad_mac"] % (1 << 16),
            "STALE_FRESHNESS_COUNT": counts["stale_freshness"] % (1 << 16),
            "COUNTER_JUMP_COUNT": counts["counter_jump"] % (1 << 12),
            "FAULT_AUTH": float(fault),
            "FRESHNESS_SYNCING": float(syncing),
        }

    def diagnostics(self, tick_time_max: float, lateness_max: float, solver_iterations: int,
                    solver_status: SolverStatus, torque_limited: bool, overrun_total: int
                    ) -> dict[str, float]:
        return {
            "TICK_TIME_MAX": tick_time_max,
            "TICK_LATENESS_MAX": lateness_max,
            "SOLVER_ITERATIONS": solver_iterations,
            "SOLVER_STATUS": int(solver_status),
            "TORQUE_LIMITED": float(torque_limited),
            "OVERRUN_TOTAL": overrun_total % self.overrun_total_modulo,
        }
