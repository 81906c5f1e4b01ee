"""Everything one control tick does, without sockets or clocks (time is an argument).

Received frames go through the contract check into the signal store; each tick builds the
measurement snapshot, runs the control core, updates the degradation state machine, applies the
safety limiter and returns the frames to send (MOTOR_TORQUE_CMD, CTRL_STATUS, and CTRL_DIAG
and CTRL_SECURITY when due). Inputs are authenticated first (contract version 2): a refused
frame is counted and logged, never used, and does not count as an E2E error. The real-time
shell (:mod:`daemon.service`) and the offline lockstep runner both drive this class, so both
run the same code.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from fwid.config.keys import published_key_ring
from fwid.config.vehicle import VehicleConfig
from fwid.daemon.core.controller import (
    Commands,
    CoreFault,
    StabilityController,
    Status,
    passive_torques,
)
from fwid.daemon.core.measurements import Measurements, Quad
from fwid.daemon.health import HealthMonitor, SystemState, Transition
from fwid.daemon.inputs import INPUT_MESSAGES, snapshot
from fwid.daemon.logs import RateLimitedLog, log
from fwid.daemon.outputs import OutputSignals, StatusReport
from fwid.daemon.safety import SafetyLimiter
from fwid.daemon.settings import DaemonSettings, SafeCommand
from fwid.daemon.signal_store import SignalStore
from fwid.dbc.contract import Contract, FrameChecker, FrameEncoder, Verdict
from fwid.dbc.enums import CommandState, SolverStatus
from fwid.dbc.error_frames import error_classes
from fwid.dbc.secoc import NodeSecurity, node_security

GROUP_FAULTS = {
    "wheel_speeds": "FAULT_WHEEL_SPEED", "imu": "FAULT_IMU", "steering": "FAULT_STEERING",
    "driver": "FAULT_DRIVER", "suspension": "FAULT_SUSPENSION", "motor_torques": "FAULT_TORQUE_FB",
}
E2E_VERDICTS = {Verdict.BAD_CRC, Verdict.BAD_DLC, Verdict.COUNTER_REPEATED,
                Verdict.COUNTER_SKIPPED}
AUTH_REFUSALS = (Verdict.BAD_MAC, Verdict.STALE_FRESHNESS, Verdict.COUNTER_JUMP)
FAULT_HOLD = 1.0   # s a transient fault (overrun, E2E or range error) stays set in the status

Frame = tuple[int, bytes]


@dataclass
class LoopStatistics:
    """Timing figures the I/O shell records and the diagnostics frame reports."""

    ticks: int = 0
    overruns: int = 0
    skipped_ticks: int = 0
    send_failures: int = 0
    reconnects: int = 0
    loop_errors: int = 0
    last_overrun_time: float | None = None
    error_frames: Counter[str] = field(default_factory=Counter)
    period_tick_time_max: float = 0.0
    period_lateness_max: float = 0.0


class ControlTick:
    def __init__(self, settings: DaemonSettings, vehicle: VehicleConfig,
                 controller: StabilityController, contract: Contract | None = None,
                 security: NodeSecurity | None = None) -> None:
        """``security``: the keys and freshness state (default: the repository's test keys,
        freshness in memory, as the offline runner's simulated daemon uses them)."""
        self.settings = settings
        self.vehicle = vehicle
        self.controller = controller
        self.contract = contract or Contract()
        self.security = security or node_security("STAB_CTRL", published_key_ring().keys, None)
        self.encoder = FrameEncoder(self.contract, self.security.signers)
        self.checker = FrameChecker(self.contract, self.security.verifiers)
        self.store = SignalStore(self.contract, tuple(INPUT_MESSAGES.values()),
                                 settings.inputs.timeout_cycles, settings.inputs.error_threshold)
        self.health = HealthMonitor(settings.inputs.recovery_hold)
        self.limiter = SafetyLimiter(settings.safety.max_torque, settings.safety.max_torque_rate)
        self.stats = LoopStatistics()
        self.period = 1.0 / settings.loop.rate_hz
        self.input_ids = tuple(self.contract.messages[m].frame_id for m in INPUT_MESSAGES.values())
        self.last_status: Status | None = None
        self.last_fault: CoreFault | None = None   # the core's latest fault, None once it runs
        self.last_commanded: Quad = (0.0, 0.0, 0.0, 0.0)
        self.events = RateLimitedLog()
        self._next_diag = 0.0
        self._error_frames_reported = 0
        self._limited_reported = 0
        self.outputs = OutputSignals(self.contract)

    # -- input ---------------------------------------------------------------------------------
    def receive(self, frame_id: int, data: bytes, now: float, is_fd: bool | None = None
                ) -> bool:
        """A data frame from the bus (CAN FD if ``is_fd``), received at ``now``; whether it
        passed the contract check (the shell ticks only on a sync frame that did)."""
        frame = self.checker.check(frame_id, data, now, is_fd)
        refused = frame.verdict.is_error or frame.verdict in AUTH_REFUSALS
        if refused and frame.name in self.store.states:
            self.events.warning(f"verdict-{frame.name}-{frame.verdict.value}", now,
                                "%s frame: %s", frame.name, frame.verdict.value)
        self.store.feed(frame, now)
        return frame.verdict.usable

    def receive_error_frame(self, arbitration_id: int, now: float) -> None:
        for name in error_classes(arbitration_id):
            self.stats.error_frames[name] += 1
            self.events.warning(f"errframe-{name}", now, "CAN error frame: %s", name)

    def bus_lost(self) -> None:
        """The interface went away: every input is stale, counters start afresh."""
        self.store.invalidate_all()
        self.checker.reset()

    # -- one tick ------------------------------------------------------------------------------
    def tick(self, now: float, bus_up: bool = True, shutting_down: bool = False
             ) -> tuple[list[Frame], Transition | None]:
        measurements = snapshot(self.store, now)
        commands, core_status = self._run_core(measurements)
        core_fault = commands is None or (core_status is not None and core_status.core_fault)
        transition = self.health.update(now, measurements.validity, core_fault, bus_up)
        if transition is not None:
            log.info("state %s -> %s (%s)", transition.old.name, transition.new.name,
                     transition.reason)
        if core_status is not None:
            self.last_status = core_status
        torques, cmd_state = self._command(measurements, commands, shutting_down)
        frames = [
            self.encoder.encode("MOTOR_TORQUE_CMD",
                                self.outputs.torque_command(torques, cmd_state)),
            self.encoder.encode("CTRL_STATUS", self.outputs.status(
                self._report(now, measurements, core_fault, bus_up))),
        ]
        if now >= self._next_diag:
            frames.append(self.encoder.encode("CTRL_DIAG", self._diagnostics()))
            frames.append(self.encoder.encode("CTRL_SECURITY", self._security_report(now)))
            # Absolute schedule: the next boundary, or one period on if we fell behind.
            self._next_diag += self.settings.diag_period
            if self._next_diag <= now:
                self._next_diag = now + self.settings.diag_period
        return frames, transition

    def safe_command(self, measurements: Measurements) -> Quad:
        if self.settings.safety.safe_command is SafeCommand.DRIVER_SPLIT and \
                measurements.validity.driver:
            return passive_torques(measurements, self.vehicle)
        return (0.0, 0.0, 0.0, 0.0)

    def _run_core(self, measurements: Measurements) -> tuple[Commands | None, Status | None]:
        """The core's commands, or None (FAILSAFE) if it faulted: raised (``step`` catches its
        own errors; this catches a core that does not), reported a fault, or returned
        non-finite torques. Each fault is logged with its traceback, once per 5 s."""
        now = measurements.time
        try:
            commands, core_status = self.controller.step(measurements)
        except Exception as exc:  # the core must never take the loop down
            self._core_fault(now, CoreFault.from_exception(exc))
            return None, None
        if core_status.fault is not None:
            self._core_fault(now, core_status.fault)
        elif not all(math.isfinite(t) for t in commands.torques):
            self._core_fault(now, CoreFault("NonFiniteTorques", repr(commands.torques), ()))
            return None, core_status
        else:
            self.last_fault = None
        return commands, core_status

    def _core_fault(self, now: float, fault: CoreFault) -> None:
        self.last_fault = fault
        self.events.error(f"core-{fault.kind}-{fault.where}", now, "core fault: %s; FAILSAFE",
                          fault.text, detail=fault.traceback() if fault.stack else "")

    def _command(self, measurements: Measurements, commands: Commands | None,
                 shutting_down: bool) -> tuple[Quad, CommandState]:
        state = self.health.state
        if shutting_down or state is SystemState.FAILSAFE:
            requested, cmd_state = self.safe_command(measurements), CommandState.SAFE_RAMP
        elif state is SystemState.INIT or commands is None:
            requested, cmd_state = self.safe_command(measurements), CommandState.PASSIVE
        else:
            requested, cmd_state = commands.torques, commands.state
        torques = self.limiter.limit(requested, self.period)
        if cmd_state is CommandState.SAFE_RAMP and not any(torques):
            cmd_state = CommandState.ZERO_TORQUE
        self.last_commanded = torques
        return torques, cmd_state

    def _report(self, now: float, measurements: Measurements, core_fault: bool, bus_up: bool
                ) -> StatusReport:
        faults = {fault for group, fault in GROUP_FAULTS.items()
                  if not getattr(measurements.validity, group)}
        core = self.last_status
        if core is not None and core.solver_fallback:
            faults.add("FAULT_SOLVER")
        if core_fault:
            faults.add("FAULT_CORE")
        error_frames = sum(self.stats.error_frames.values())
        if not bus_up or error_frames > self._error_frames_reported:
            faults.add("FAULT_BUS")
        self._error_frames_reported = error_frames
        recent = self.store.recent_errors(now, FAULT_HOLD)
        if recent & E2E_VERDICTS:
            faults.add("FAULT_E2E")
        if Verdict.OUT_OF_RANGE in recent:
            faults.add("FAULT_RANGE")
        last_overrun = self.stats.last_overrun_time
        if last_overrun is not None and now - last_overrun < FAULT_HOLD:
            faults.add("FAULT_OVERRUN")
        return StatusReport(
            mode=int(core.mode) if core is not None else 0,
            state=self.health.state,
            ltr_predicted=core.ltr_predicted if core is not None else 0.0,
            yaw_rate_ref=core.yaw_rate_ref if core is not None else 0.0,
            speed_ref=core.speed_ref if core is not None else 0.0,
            faults=frozenset(faults),
            overrun_count=self.stats.overruns,
        )

    def auth_refusals(self) -> dict[str, int]:
        """Input frames refused by authentication since start, by verdict."""
        return {v.value: self.store.error_count(v) for v in AUTH_REFUSALS}

    def _security_report(self, now: float) -> dict[str, float]:
        fault = bool(self.store.recent_errors(now, FAULT_HOLD) & set(AUTH_REFUSALS))
        syncing = any(w.syncing for v in self.security.verifiers.values()
                      for w in v.windows.values())
        return self.outputs.security(self.auth_refusals(), fault, syncing)

    def _diagnostics(self) -> dict[str, float]:
        core = self.last_status
        limited = self.limiter.limited_count > self._limited_reported
        self._limited_reported = self.limiter.limited_count
        signals = self.outputs.diagnostics(
            self.stats.period_tick_time_max, self.stats.period_lateness_max,
            core.solver_iterations if core is not None else 0,
            core.solver_status if core is not None else SolverStatus.NOT_RUN,
            limited, self.stats.overruns)
        self.stats.period_tick_time_max = 0.0
        self.stats.period_lateness_max = 0.0
        return signals
