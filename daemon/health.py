"""The daemon's degradation state machine: INIT, ACTIVE, DEGRADED, FAILSAFE.

- INIT: not every input has been valid yet; commands stay passive.
- ACTIVE: every input valid; the controller's commands go out.
- DEGRADED: a non-critical group (suspension, torque feedback) lost; the controller runs on
  its fallback estimates.
- FAILSAFE: a critical group (wheel speeds, IMU, steering, driver) lost, or the core faulted;
  commands ramp to the safe command.
Leaving INIT, DEGRADED or FAILSAFE needs the inputs valid for ``recovery_hold`` seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from fwid.daemon.core.measurements import InputValidity
from fwid.dbc.enums import SystemState

CRITICAL_GROUPS = ("wheel_speeds", "imu", "steering", "driver")
NON_CRITICAL_GROUPS = ("suspension", "motor_torques")


@dataclass(frozen=True)
class Transition:
    time: float
    old: SystemState
    new: SystemState
    reason: str


def lost_groups(validity: InputValidity) -> tuple[str, ...]:
    return tuple(f.name for f in fields(validity) if not getattr(validity, f.name))


class HealthMonitor:
    def __init__(self, recovery_hold: float) -> None:
        self.recovery_hold = recovery_hold
        self.state = SystemState.INIT
        self._all_valid_since: float | None = None
        self._critical_valid_since: float | None = None

    def update(self, now: float, validity: InputValidity, core_fault: bool,
               bus_up: bool) -> Transition | None:
        lost = lost_groups(validity)
        critical_lost = [g for g in lost if g in CRITICAL_GROUPS]
        if not bus_up:
            critical_lost.append("bus")
        if core_fault:
            critical_lost.append("core")
        self._all_valid_since = _since(self._all_valid_since, now, not lost and not critical_lost)
        self._critical_valid_since = _since(self._critical_valid_since, now, not critical_lost)
        new = self._next_state(now, critical_lost, lost)
        if new is self.state:
            return None
        reason = ", ".join(critical_lost or lost) or "inputs valid"
        transition = Transition(now, self.state, new, reason)
        self.state = new
        return transition

    def _held(self, since: float | None, now: float) -> bool:
        return since is not None and now - since >= self.recovery_hold

    def _next_state(self, now: float, critical_lost: list[str], lost: tuple[str, ...]
                    ) -> SystemState:
        state = self.state
        if state is SystemState.INIT:
            return SystemState.ACTIVE if self._held(self._all_valid_since, now) else state
        if critical_lost:
            return SystemState.FAILSAFE
        if state is SystemState.FAILSAFE:
            if not self._held(self._critical_valid_since, now):
                return state
            return SystemState.ACTIVE if self._held(self._all_valid_since, now) \
                else SystemState.DEGRADED
        if lost:
            return SystemState.DEGRADED
        if state is SystemState.DEGRADED and not self._held(self._all_valid_since, now):
            return state
        return SystemState.ACTIVE


def _since(since: float | None, now: float, condition: bool) -> float | None:
    if not condition:
        return None
    return now if since is None else since
