"""The motor side's own limits on torque commands, whatever the controller sends.

Between an authentic command frame and the motors (:class:`plant_emulator.endpoint.
PlantEndpoint`): each wheel's command is clipped to ``max_torque`` and moves from the last
applied command by at most ``max_torque_rate`` times the time since it, at most one DBC cycle
(from the motor's actual torque after a command timeout). Authentication failures on the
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
        # The step allowed is the rate times the time since the last command, at most one
        # DBC cycle: a command after a gap (or the first) moves at most one cycle's step.
        elapsed = self.command_cycle if timed_out else min(now - self._last_time,
                                                            self.command_cycle)
        step_max = self.settings.max_torque_rate * max(elapsed, 0.0)
        peak = self.settings.max_torque
        clipped = rate_limited = False
        out = []
        for want, ref in zip(requested, reference, strict=True):
            bounded = max(-peak, min(peak, want))
            clipped = clipped or bounded != want
            stepped = max(ref - step_max, min(ref + step_max, bounded))
            rate_limited = rate_limited or stepped != bounded
            out.append(stepped)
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
