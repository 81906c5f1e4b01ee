"""The real-time I/O shell: owns the CAN socket, the schedule and the signals.

Each tick (absolute deadlines on the monotonic clock, no drift) the shell waits for the tick
(sleeping to the deadline, or until the sync frame in ``sensor_sync`` mode), drains the socket
into :class:`daemon.tick.ControlTick`, runs the tick and sends its frames. A tick that ends past
the next deadline is an overrun: the missed ticks are skipped, never caught up in a burst. The
socket going away puts the loop in FAILSAFE (no inputs) while it reconnects with backoff.
"""

from __future__ import annotations

import contextlib
import errno
import math
import time
import traceback
from collections.abc import Callable

import can

from fwid.daemon import realtime
from fwid.daemon.health import SystemState, Transition
from fwid.daemon.logs import RateLimitedLog, log
from fwid.daemon.sdnotify import Notifier
from fwid.daemon.settings import Schedule
from fwid.daemon.tick import ControlTick, Frame
from fwid.dbc.canbus import open_bus, send_frame

BusFactory = Callable[[], can.BusABC]


class DaemonService:
    """The loop around a :class:`ControlTick`. Everything it needs from the outside is an
    argument, as opendbc's ``apply(c, now_nanos)`` and ``init(CP, can_recv, can_send)``:
    ``clock`` (monotonic seconds), ``wall_clock`` (the time base of the kernel's receive
    stamps), ``sleep`` and ``bus_factory`` (opens the bus, raises OSError/CanError when it
    cannot), so tests drive it with a fake clock and python-can's ``virtual`` bus."""

    def __init__(self, control: ControlTick, channel: str, interface: str,
                 notifier: Notifier | None = None, *,
                 clock: Callable[[], float] = time.monotonic,
                 wall_clock: Callable[[], float] = time.time,
                 sleep: Callable[[float], None] = time.sleep,
                 bus_factory: BusFactory | None = None) -> None:
        self.control = control
        self._clock = clock
        self._wall_clock = wall_clock
        self._sleep = sleep
        self._open_bus: BusFactory = bus_factory or (
            lambda: open_bus(channel, interface, control.input_ids))
        self.settings = control.settings
        self.stats = control.stats
        self.channel = channel
        self.interface = interface
        self.notifier = notifier or Notifier()
        self.period = control.period
        self.stop_requested = False
        self.ready_sent = False
        self.inputs_valid_seen = False
        self._bus: can.BusABC | None = None
        self._next_reconnect = 0.0
        self._backoff = self.settings.bus.reconnect_backoff_min
        self._opened_at: float | None = None
        self._bus_log = RateLimitedLog()
        self._sync_id = control.contract.messages[self.settings.loop.sync_message].frame_id

    # -- bus -----------------------------------------------------------------------------------
    # Reconnecting: every failure in a row (an open refused, or a bus lost again before it was
    # up for reconnect_backoff_max) doubles the wait, from reconnect_backoff_min up to
    # reconnect_backoff_max; only a bus that stayed up that long resets it. With can0 down the
    # socket opens fine and fails at once (ENETDOWN): that is a failure in a row too. The log
    # lines of one such episode are rate-limited (one per kind per 5 s, with a count).
    def _ensure_bus(self, now: float) -> bool:
        if self._bus is not None:
            return True
        if now < self._next_reconnect:
            return False
        try:
            self._bus = self._open_bus()
        except (OSError, can.CanError) as exc:
            self._retry_later(now, "bus-open-failed", "cannot open %s: %s; retry in %.1f s",
                              exc)
            return False
        self._opened_at = now
        if self.stats.ticks:
            self.stats.reconnects += 1
        self._bus_log.info("bus-open", now, "bus %s open (%s)", self.channel, self.interface)
        return True

    def _retry_later(self, now: float, key: str, message: str, reason: object) -> None:
        delay = self._backoff
        self._next_reconnect = now + delay
        self._backoff = min(2 * delay, self.settings.bus.reconnect_backoff_max)
        self._bus_log.warning(key, now, message, self.channel, reason, delay)

    def _drop_bus(self, now: float, reason: object) -> None:
        if self._bus is not None:
            with contextlib.suppress(OSError, can.CanError):
                self._bus.shutdown()
        self._bus = None
        if self._opened_at is not None and \
                now - self._opened_at >= self.settings.bus.reconnect_backoff_max:
            # It was up long enough: a new episode, retried at once and logged afresh.
            self._backoff = self.settings.bus.reconnect_backoff_min
            self._bus_log = RateLimitedLog()
        self._opened_at = None
        self._retry_later(now, "bus-lost", "bus %s lost: %s; reopening in %.1f s", reason)
        self.control.bus_lost()

    def _reconnect_until(self, deadline: float) -> bool:
        """Try to open the bus at each retry time before ``deadline``: True once it is open,
        False (having slept to ``deadline``) if it is not by then."""
        while not self._ensure_bus(self._clock()):
            if self._next_reconnect >= deadline:
                self._sleep(max(0.0, deadline - self._clock()))
                return False
            self._sleep(max(0.0, self._next_reconnect - self._clock()))
        return True

    def _await_tick(self, deadline: float) -> float:
        """Wait for the next tick and drain the socket; return the time the tick is due at.
        FIXED: sleep to ``deadline``. SENSOR_SYNC: tick when the sync frame arrives, or
        ``sync_timeout`` periods after ``deadline`` if it does not (then due at ``deadline``)."""
        if self._bus is None and not self._reconnect_until(deadline):
            return deadline
        if self.settings.loop.schedule is Schedule.SENSOR_SYNC:
            # Never earlier than half a period after the last tick: a late sync frame followed
            # by a punctual one must not make a burst of commands.
            earliest = deadline - 0.5 * self.period
            self._sleep(max(0.0, earliest - self._clock()))
            timeout_at = deadline + self.settings.loop.sync_timeout * self.period
            synced_at = self._receive(block_until=timeout_at, stop_at_id=self._sync_id)
            self._receive(block_until=None)
            # Without the sync frame the tick keeps the deadline grid (it is late by the
            # timeout, and says so in its lateness) rather than stretching the period.
            return max(synced_at, earliest) if synced_at is not None else deadline
        self._sleep(max(0.0, deadline - self._clock()))
        self._receive(block_until=None)
        return deadline

    def _receive(self, block_until: float | None, stop_at_id: int | None = None
                 ) -> float | None:
        """Feed received frames to the control tick, stamped with their kernel receive time.
        Blocks until ``block_until`` (None: only what is queued) or until the frame
        ``stop_at_id`` arrives, whose receive time is returned."""
        clock_offset = self._clock() - self._wall_clock()   # kernel stamps are wall-clock time
        while self._bus is not None:
            try:
                # What is queued first; the clock is read only to wait (a system call each
                # inside user-mode Linux, dbc/batch_socketcan.py).
                message = self._bus.recv(timeout=0.0)
                if message is None and block_until is not None:
                    message = self._bus.recv(timeout=max(block_until - self._clock(), 0.0))
            except (OSError, can.CanError) as exc:
                self._drop_bus(self._clock(), exc)
                return None
            if message is None:
                return None
            received_at = message.timestamp + clock_offset
            if message.is_error_frame:
                self.control.receive_error_frame(message.arbitration_id, received_at)
                continue
            if message.is_extended_id or message.is_remote_frame:
                self.control.store.unknown_frames += 1
                continue
            usable = self.control.receive(message.arbitration_id, bytes(message.data),
                                          received_at, message.is_fd)
            # Only an intact sync frame is the burst's end: a corrupt one on its identifier
            # (a flood, a babbling node) must not make extra ticks.
            if message.arbitration_id == stop_at_id and usable:
                return received_at
        return None

    def _send(self, frames: list[Frame], now: float) -> None:
        for frame_id, payload in frames:
            if self._bus is None:
                return
            try:
                send_frame(self._bus, frame_id, payload, self.settings.bus.send_retry_budget,
                           self._clock, self._sleep)
            except can.CanOperationError as exc:
                self.stats.send_failures += 1
                self.control.events.warning("send", now, "send 0x%03X failed: %s", frame_id, exc)
                if exc.error_code != errno.ENOBUFS:
                    self._drop_bus(now, exc)

    # -- the loop ------------------------------------------------------------------------------
    def request_stop(self) -> None:
        self.stop_requested = True

    def run(self) -> int:
        """Run until :meth:`request_stop`; then ramp to the safe command and return 0."""
        realtime.apply(self.settings.loop)
        self.notifier.send("STATUS=mode INIT: waiting for valid inputs")
        next_deadline = self._clock() + self.period
        while not self.stop_requested:
            try:
                next_deadline = self._timed_tick(self._await_tick(next_deadline))
            except Exception:  # a bug in the shell must not leave the motors uncommanded
                self.stats.loop_errors += 1
                now = self._clock()
                self.control.events.error("loop-error", now, "loop error %d; the loop goes on",
                                          self.stats.loop_errors,
                                          detail=traceback.format_exc().rstrip())
                next_deadline = now + self.period
        self._shutdown(next_deadline)
        return 0

    def _timed_tick(self, due: float, shutting_down: bool = False) -> float:
        """Run the tick due at ``due``; return the next deadline (skipping missed ones)."""
        start = self._clock()
        frames, transition = self.control.tick(start, self._bus is not None, shutting_down)
        self._send(frames, start)
        end = self._clock()
        stats = self.stats
        stats.ticks += 1
        stats.period_tick_time_max = max(stats.period_tick_time_max, end - start)
        stats.period_lateness_max = max(stats.period_lateness_max, start - due, 0.0)
        next_deadline = due + self.period
        if end > next_deadline:
            missed = math.floor((end - next_deadline) / self.period) + 1
            stats.overruns += 1
            stats.skipped_ticks += missed
            stats.last_overrun_time = end
            next_deadline += missed * self.period
            self.control.events.warning(
                "overrun", end, "overrun: tick took %.1f ms, %d tick(s) skipped",
                (end - start) * 1e3, missed)
        self._after_tick(end, transition)
        realtime.collect_if_slack(self.settings.loop, next_deadline - self._clock(),
                                  self.period)
        return next_deadline

    def _after_tick(self, now: float, transition: Transition | None) -> None:
        state = self.control.health.state
        if not self.ready_sent:
            # READY=1 means "the loop runs" (systemd's start job ends, the watchdog is armed):
            # whether the inputs are valid is the status text and the status frame's business.
            self.notifier.ready(now, self._status_text(transition))
            self.ready_sent = True
            log.info("loop running: ready (mode %s)", state.name)
        elif transition is not None:
            self.notifier.send(f"STATUS={self._status_text(transition)}")
        if transition is not None and not self.inputs_valid_seen and \
                state in (SystemState.ACTIVE, SystemState.DEGRADED):
            self.inputs_valid_seen = True
            log.info("inputs valid: mode %s", state.name)
        self.notifier.watchdog(now)

    def _status_text(self, transition: Transition | None) -> str:
        state = self.control.health.state
        if transition is not None:
            return f"mode {state.name}: {transition.reason}"
        if state is SystemState.INIT:
            return "mode INIT: waiting for valid inputs"
        return f"mode {state.name}"

    def _shutdown(self, deadline: float) -> None:
        log.info("stopping: ramping to the safe command")
        self.notifier.send("STOPPING=1", "STATUS=stopping")
        ramp_end = self._clock() + self.settings.safety.shutdown_ramp_time
        while self._clock() < ramp_end:
            deadline = self._timed_tick(self._await_tick(deadline), shutting_down=True)
        now = self._clock()
        final_frames, _ = self.control.tick(now, self._bus is not None, shutting_down=True)
        self._send(final_frames, now)   # the last command on the bus is the safe command
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None
        self.notifier.close()
        log.info("stopped after %d ticks, %d overruns, %d send failures",
                 self.stats.ticks, self.stats.overruns, self.stats.send_failures)
