"""The motor side's own limits on torque commands, whatever the controller sends.

Between an authentic command frame and the motors (:class:`plant_emulator.endpoint.
PlantEndpoint`): each wheel's command is clipped to ``max_torque`` and moves from the last
applied command (the motor's actual torque after a command timeout) within a rate budget that
fills at ``max_torque_rate`` and holds at most two DBC cycles' worth. Authentication failures on the
command identifier are counted in a sliding window; ``lockout_failures`` of them within
``lockout_window`` lock out every command (the plant applies the driver's split, as on a
command timeout) until ``lockout_hold`` has passed without a failure. Every event is
counted for MOTOR_GUARD.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from fwid.dbc.enums import GuardState
from fwid.plant_emulator.settings import MotorGuardSettings

Quad = tuple[float, float, float, float]


BUDGET_CYCLES = 2.0   # the rate budget holds at most two DBC cycles' worth of change


@dataclass
class GuardCounts:
    torque_clipped: int = 0       # commands with a wheel beyond max_torque
    rate_limited: int = 0         # commands with a wheel stepping faster than max_torque_rate
    timeouts: int = 0             # command timeouts entered
    auth_failures: int = 0        # command frames refused by authentication
    lockouts: int = 0             # lockouts entered


class MotorGuard:
    def __init__(self, settings: MotorGuardSettings, command_timeout: float,
                 command_cycle: float) -> None:
        self.settings = settings
        self.command_timeout = command_timeout   # s (plant.yaml command_timeout)
        self.command_cycle = command_cycle       # s (the command's DBC cycle time)
        self.counts = GuardCounts()
        self._failures: deque[float] = deque()
        self._locked_until: float | None = None
        self._last: Quad | None = None          # the last applied command
        self._last_time = 0.0
        self._timeout_counted = True            # the start-up timeout is not counted
        self._budget = [0.0, 0.0, 0.0, 0.0]     # N m of change each wheel may still make

    def locked_out(self, now: float) -> bool:
        return self._locked_until is not None and now < self._locked_until

    def authentication_failed(self, now: float) -> None:
        """A command frame was refused by authentication (bad MAC, replay, jump)."""
        self.counts.auth_failures += 1
        window = self._failures
        window.append(now)
        while window and now - window[0] > self.settings.lockout_window:
            window.popleft()
        if self.locked_out(now):
            self._locked_until = now + self.settings.lockout_hold
        elif len(window) >= self.settings.lockout_failures:
            self.counts.lockouts += 1
            self._locked_until = now + self.settings.lockout_hold

    def limit(self, requested: Quad, now: float, actual: Quad) -> Quad | None:
        """The command to apply for ``requested`` at ``now`` (None while locked out);
        ``actual`` is the motors' torque, the rate limit's reference after a timeout."""
        if self.locked_out(now):
            return None
        timed_out = self._last is None or now - self._last_time > self.command_timeout + 1e-9
        if timed_out and not self._timeout_counted:
            self.counts.timeouts += 1
        reference = actual if timed_out or self._last is None else self._last
        # The rate limit is a budget per wheel (a token bucket): it fills at max_torque_rate
        # and holds at most BUDGET_CYCLES cycles' worth, each step spends it. So the rate
        # holds over any window, while commands that the bus and the scheduler deliver 2 ms
        # and 18 ms apart (jitter, not a faster controller) pass unclipped.
        rate, peak = self.settings.max_torque_rate, self.settings.max_torque
        capacity = rate * BUDGET_CYCLES * self.command_cycle
        fill = capacity if timed_out else rate * max(now - self._last_time, 0.0)
        clipped = rate_limited = False
        out = []
        for i, (want, ref) in enumerate(zip(requested, reference, strict=True)):
            budget = min(capacity, self._budget[i] + fill)
            bounded = max(-peak, min(peak, want))
            clipped = clipped or bounded != want
            step = max(-budget, min(budget, bounded - ref))
            rate_limited = rate_limited or ref + step != bounded
            self._budget[i] = budget - abs(step)
            out.append(ref + step)
        self.counts.torque_clipped += clipped
        self.counts.rate_limited += rate_limited
        applied: Quad = (out[0], out[1], out[2], out[3])
        self._last, self._last_time, self._timeout_counted = applied, now, False
        return applied

    def state(self, now: float, command_timeout: bool) -> GuardState:
        """The state for MOTOR_GUARD; counts a timeout the first time it is seen."""
        if command_timeout and not self._timeout_counted:
            self._timeout_counted = True
            self.counts.timeouts += 1
        if self.locked_out(now):
            return GuardState.LOCKOUT
        return GuardState.TIMEOUT if command_timeout else GuardState.NORMAL

    def signals(self, now: float, command_timeout: bool) -> dict[str, float]:
        counts = self.counts
        return {
            "GUARD_STATE": float(self.state(now, command_timeout)),
            "TORQUE_CLIPPED_COUNT": float(counts.torque_clipped % 4096),
            "RATE_LIMITED_COUNT": float(counts.rate_limited % 4096),
            "CMD_TIMEOUT_COUNT": float(counts.timeouts % 256),
            "AUTH_FAIL_COUNT": float(counts.auth_failures % 4096),
            "LOCKOUT_COUNT": float(counts.lockouts % 64),
        }
