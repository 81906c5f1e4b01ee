"""The real-time I/O shell: owns the CAN socket, the schedule and the signals.

Each tick (absolute deadlines on ``time.monotonic()``, no drift): frames received since the
last tick are already in the signal store (the loop drains the socket while it waits), the core
runs on a snapshot, the safety limiter clips its commands, and MOTOR_TORQUE_CMD plus
CTRL_STATUS go out. A tick that ends past the next deadline is an overrun: the missed ticks are
skipped, never caught up in a burst.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections import Counter
from dataclasses import dataclass, field

import can

from config.vehicle import VehicleConfig
from daemon import realtime
from daemon.core.controller import Commands, StabilityController, Status, passive_torques
from daemon.core.measurements import Measurements, Quad
from daemon.health import HealthMonitor, SystemState, Transition
from daemon.inputs import INPUT_MESSAGES, snapshot
from daemon.outputs import StatusReport, diagnostics, status, torque_command
from daemon.safety import SafetyLimiter
from daemon.sdnotify import Notifier
from daemon.settings import DaemonSettings, SafeCommand, Schedule
from daemon.signal_store import SignalStore
from dbc.canbus import open_bus, send_frame
from dbc.contract import Contract, FrameChecker, FrameEncoder, Verdict
from dbc.error_frames import error_classes

log = logging.getLogger("fwid.daemon")

GROUP_FAULTS = {
    "wheel_speeds": "FAULT_WHEEL_SPEED", "imu": "FAULT_IMU", "steering": "FAULT_STEERING",
    "driver": "FAULT_DRIVER", "suspension": "FAULT_SUSPENSION", "motor_torques": "FAULT_TORQUE_FB",
}


@dataclass
class LoopStatistics:
    ticks: int = 0
    overruns: int = 0
    skipped_ticks: int = 0
    send_failures: int = 0
    reconnects: int = 0
    error_frames: Counter[str] = field(default_factory=Counter)
    period_tick_time_max: float = 0.0
    period_lateness_max: float = 0.0


class RateLimitedLog:
    """One line per event; the same event again within ``interval`` s is counted, not logged."""

    def __init__(self, interval: float = 5.0) -> None:
        self.interval = interval
        self._last: dict[str, float] = {}
        self._suppressed: Counter[str] = Counter()

    def warning(self, key: str, now: float, message: str, *args: object) -> None:
        last = self._last.get(key)
        if last is not None and now - last < self.interval:
            self._suppressed[key] += 1
            return
        extra = f" ({self._suppressed.pop(key)} more since)" if key in self._suppressed else ""
        self._last[key] = now
        log.warning(message + extra, *args)


class DaemonService:
    def __init__(self, settings: DaemonSettings, vehicle: VehicleConfig,
                 controller: StabilityController, channel: str, interface: str,
                 notifier: Notifier | None = None) -> None:
        self.settings = settings
        self.vehicle = vehicle
        self.controller = controller
        self.channel = channel
        self.interface = interface
        self.notifier = notifier or Notifier()
        self.contract = Contract()
        self.encoder = FrameEncoder(self.contract)
        self.checker = FrameChecker(self.contract)
        self.store = SignalStore(self.contract, tuple(INPUT_MESSAGES.values()),
                                 settings.inputs.timeout_cycles, settings.inputs.error_threshold)
        self.health = HealthMonitor(settings.inputs.recovery_hold)
        self.limiter = SafetyLimiter(settings.safety.max_torque, settings.safety.max_torque_rate)
        self.stats = LoopStatistics()
        self.period = 1.0 / settings.loop.rate_hz
        self.stop_requested = False
        self.ready_sent = False
        self._bus: can.BusABC | None = None
        self._next_reconnect = 0.0
        self._backoff = settings.bus.reconnect_backoff_min
        self._last_status: Status | None = None
        self._next_diag = 0.0
        self._events = RateLimitedLog()
        self._error_frames_seen = 0
        self._input_ids = tuple(self.contract.messages[m].frame_id
                                for m in INPUT_MESSAGES.values())
        self._sync_id = self.contract.messages[settings.loop.sync_message].frame_id
        self._last_overrun_time: float | None = None

    # -- bus ---------------------------------------------------------------------------------
    def _ensure_bus(self, now: float) -> bool:
        if self._bus is not None:
            return True
        if now < self._next_reconnect:
            return False
        try:
            self._bus = open_bus(self.channel, self.interface, self._input_ids)
        except (OSError, can.CanError) as exc:
            self._next_reconnect = now + self._backoff
            self._events.warning("bus-open", now, "cannot open %s: %s; retry in %.1f s",
                                 self.channel, exc, self._backoff)
            self._backoff = min(self._backoff * 2, self.settings.bus.reconnect_backoff_max)
            return False
        if self.stats.ticks:
            self.stats.reconnects += 1
        log.info("bus %s open (%s)", self.channel, self.interface)
        self._backoff = self.settings.bus.reconnect_backoff_min
        self.checker.reset()
        return True

    def _drop_bus(self, now: float, reason: object) -> None:
        log.warning("bus %s lost: %s; reconnecting", self.channel, reason)
        if self._bus is not None:
            with contextlib.suppress(OSError, can.CanError):
                self._bus.shutdown()
        self._bus = None
        self._next_reconnect = now + self._backoff
        self.store.invalidate_all()

    def _await_tick(self, deadline: float) -> float:
        """Wait for the next tick and drain the socket into the store; return the time the
        tick is due at. FIXED: sleep to ``deadline``. SENSOR_SYNC: tick when the sync frame
        arrives, or ``sync_timeout`` periods after ``deadline`` if it does not."""
        if self._bus is None and not self._ensure_bus(time.monotonic()):
            time.sleep(max(0.0, min(deadline, self._next_reconnect) - time.monotonic()))
            return max(deadline, time.monotonic())
        if self.settings.loop.schedule is Schedule.SENSOR_SYNC:
            timeout_at = deadline + self.settings.loop.sync_timeout * self.period
            synced_at = self._receive(block_until=timeout_at, stop_at_id=self._sync_id)
            self._receive(block_until=None)
            return synced_at if synced_at is not None else timeout_at
        remaining = deadline - time.monotonic()
        if remaining > 0:
            time.sleep(remaining)
        self._receive(block_until=None)
        return deadline

    def _receive(self, block_until: float | None, stop_at_id: int | None = None
                 ) -> float | None:
        """Feed received frames into the store, stamped with their kernel receive time.
        Blocks until ``block_until`` (None: only what is queued) or until the frame
        ``stop_at_id`` arrives, whose receive time is returned."""
        clock_offset = time.monotonic() - time.time()   # kernel stamps are wall-clock time
        while self._bus is not None:
            timeout = 0.0 if block_until is None else max(block_until - time.monotonic(), 0.0)
            try:
                message = self._bus.recv(timeout=timeout)
            except (OSError, can.CanError) as exc:
                self._drop_bus(time.monotonic(), exc)
                return None
            if message is None:
                return None
            received_at = message.timestamp + clock_offset
            self._handle(message, received_at)
            if message.arbitration_id == stop_at_id and not message.is_error_frame:
                return received_at
        return None

    def _handle(self, message: can.Message, now: float) -> None:
        if message.is_error_frame:
            for name in error_classes(message.arbitration_id):
                self.stats.error_frames[name] += 1
                self._events.warning(f"errframe-{name}", now, "CAN error frame: %s", name)
            return
        if message.is_extended_id or message.is_remote_frame or message.is_fd:
            self.store.unknown_frames += 1
            return
        frame = self.checker.check(message.arbitration_id, message.data)
        if frame.verdict is not Verdict.OK and frame.verdict is not Verdict.FIRST and \
                frame.name in self.store.states:
            self._events.warning(f"verdict-{frame.name}-{frame.verdict.value}", now,
                                 "%s frame: %s", frame.name, frame.verdict.value)
        self.store.feed(frame, now)

    def _send(self, name: str, signals: dict[str, float], now: float) -> None:
        if self._bus is None:
            return
        frame_id, payload = self.encoder.encode(name, signals)
        try:
            send_frame(self._bus, frame_id, payload, self.settings.bus.send_retry_budget)
        except can.CanOperationError as exc:
            self.stats.send_failures += 1
            self._events.warning("send", now, "send %s failed: %s", name, exc)
            if "No buffer space" not in str(exc):
                self._drop_bus(now, exc)

    # -- one tick ----------------------------------------------------------------------------
    def _safe_command(self, measurements: Measurements) -> Quad:
        if self.settings.safety.safe_command is SafeCommand.DRIVER_SPLIT and \
                measurements.validity.driver:
            return passive_torques(measurements, self.vehicle)
        return (0.0, 0.0, 0.0, 0.0)

    def _run_core(self, measurements: Measurements) -> tuple[Commands | None, Status | None]:
        try:
            commands, core_status = self.controller.step(measurements)
        except Exception:  # the core must never take the loop down
            log.exception("controller core raised; FAILSAFE")
            return None, None
        if not all(math.isfinite(t) for t in commands.torques):
            return None, core_status
        return commands, core_status

    def tick(self, now: float, shutting_down: bool = False) -> Transition | None:
        measurements = snapshot(self.store, now)
        commands, core_status = self._run_core(measurements)
        core_fault = commands is None or (core_status is not None and core_status.core_fault)
        transition = self.health.update(now, measurements.validity, core_fault,
                                        self._bus is not None)
        if transition is not None:
            log.info("state %s -> %s (%s)", transition.old.name, transition.new.name,
                     transition.reason)
        state = self.health.state
        if shutting_down or state is SystemState.FAILSAFE:
            requested, cmd_state = self._safe_command(measurements), "SAFE_RAMP"
        elif state is SystemState.INIT or commands is None:
            requested, cmd_state = self._safe_command(measurements), "PASSIVE"
        else:
            requested, cmd_state = commands.torques, commands.state
        torques = self.limiter.limit(requested, self.period)
        if cmd_state == "SAFE_RAMP" and self.settings.safety.safe_command is \
                SafeCommand.ZERO_TORQUE and not any(torques):
            cmd_state = "ZERO_TORQUE"
        self._send("MOTOR_TORQUE_CMD", torque_command(torques, cmd_state), now)
        if core_status is not None:
            self._last_status = core_status
        self._send("CTRL_STATUS", status(self._report(measurements, core_fault)), now)
        return transition

    def _report(self, measurements: Measurements, core_fault: bool) -> StatusReport:
        faults = {fault for group, fault in GROUP_FAULTS.items()
                  if not getattr(measurements.validity, group)}
        core = self._last_status
        if core is not None and core.solver_fallback:
            faults.add("FAULT_SOLVER")
        if core_fault:
            faults.add("FAULT_CORE")
        if self._bus is None or sum(self.stats.error_frames.values()) > self._error_frames_seen:
            faults.add("FAULT_BUS")
        self._error_frames_seen = sum(self.stats.error_frames.values())
        recent = self.store.recent_errors()
        if recent & {Verdict.BAD_CRC, Verdict.BAD_DLC, Verdict.COUNTER_REPEATED,
                     Verdict.COUNTER_SKIPPED}:
            faults.add("FAULT_E2E")
        if Verdict.OUT_OF_RANGE in recent:
            faults.add("FAULT_RANGE")
        if self._last_overrun_time is not None and \
                measurements.time - self._last_overrun_time < 1.0:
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

    # -- the loop ----------------------------------------------------------------------------
    def request_stop(self) -> None:
        self.stop_requested = True

    def run(self) -> int:
        """Run until :meth:`request_stop`; then ramp to the safe command and return 0."""
        realtime.apply(self.settings.loop)
        self.notifier.send("STATUS=waiting for valid inputs")
        next_deadline = time.monotonic() + self.period
        while not self.stop_requested:
            next_deadline = self._timed_tick(self._await_tick(next_deadline))
        self._shutdown(next_deadline)
        return 0

    def _timed_tick(self, deadline: float, shutting_down: bool = False) -> float:
        """Run the tick due at ``deadline``; return the next deadline (skipping missed ones)."""
        start = time.monotonic()
        lateness = start - deadline
        transition = self.tick(start, shutting_down)
        end = time.monotonic()
        stats = self.stats
        stats.ticks += 1
        stats.period_tick_time_max = max(stats.period_tick_time_max, end - start)
        stats.period_lateness_max = max(stats.period_lateness_max, max(lateness, 0.0))
        next_deadline = deadline + self.period
        if end > next_deadline:
            missed = math.floor((end - next_deadline) / self.period) + 1
            stats.overruns += 1
            stats.skipped_ticks += missed
            self._last_overrun_time = end
            next_deadline += missed * self.period
            self._events.warning("overrun", end, "overrun: tick took %.1f ms, %d tick(s) skipped",
                                 (end - start) * 1e3, missed)
        self._after_tick(end, transition)
        realtime.collect_if_slack(self.settings.loop, next_deadline - time.monotonic(),
                                  self.period)
        return next_deadline

    def _after_tick(self, now: float, transition: Transition | None) -> None:
        state = self.health.state
        if transition is not None:
            self.notifier.send(f"STATUS=mode {state.name}: {transition.reason}")
        if not self.ready_sent and state is SystemState.ACTIVE:
            self.notifier.send("READY=1", "STATUS=mode ACTIVE")
            self.ready_sent = True
            log.info("inputs valid: ready")
        self.notifier.watchdog(now)
        if now >= self._next_diag:
            # Absolute schedule: the next boundary, or one period on if we fell behind.
            self._next_diag += self.settings.diag_period
            if self._next_diag <= now:
                self._next_diag = now + self.settings.diag_period
            core = self._last_status
            self._send("CTRL_DIAG", diagnostics(
                self.stats.period_tick_time_max, self.stats.period_lateness_max,
                core.solver_iterations if core is not None else 0,
                int(core.solver_status) if core is not None else 5,
                self.stats.overruns), now)
            self.stats.period_tick_time_max = 0.0
            self.stats.period_lateness_max = 0.0

    def _shutdown(self, deadline: float) -> None:
        log.info("stopping: ramping to the safe command")
        self.notifier.send("STOPPING=1", "STATUS=stopping")
        ramp_end = time.monotonic() + self.settings.safety.shutdown_ramp_time
        while time.monotonic() < ramp_end:
            deadline = self._timed_tick(self._await_tick(deadline), shutting_down=True)
        now = time.monotonic()
        final = self.limiter.limit(self._safe_command(snapshot(self.store, now)), self.period)
        self._send("MOTOR_TORQUE_CMD", torque_command(final, "SAFE_RAMP"), now)
        self._send("CTRL_STATUS", status(self._report(snapshot(self.store, now), False)), now)
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None
        self.notifier.close()
        log.info("stopped after %d ticks, %d overruns, %d send failures",
                 self.stats.ticks, self.stats.overruns, self.stats.send_failures)
