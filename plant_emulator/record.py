"""Event bookkeeping for a run: extreme values, wheel lifts with durations, tip-up, rollover.

Rollover criterion reported here: a *two-wheel lift* is both wheels of one side at zero load
at the same time (the vehicle tilts about its outer contact line); it is a *tip-up* in the
NHTSA sense when the inner wheels rise by at least 2 in (50.8 mm) during that lift (each
tyre's height above the road is a plant state), and a *rollover* when the body's roll passes
``settings.rollover_tilt``. Single-wheel lift (one wheel at
zero load) is counted and timed too. LTR is (right - left)/total of the clamped loads.

Sideslip is recorded at every speed, so a spin shows whole. A *spin-out* is |sideslip| above
90 deg: the CoG moves more sideways-backwards than forwards, which includes every instant of
rolling backwards (vx < 0 gives |atan2(vy, vx)| > 90 deg).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

TIP_UP_HEIGHT = 0.0508  # m, NHTSA fishhook: 2 in simultaneous lift of both wheels of one side
SPIN_OUT_SIDESLIP = math.pi / 2  # rad: beyond this the vehicle has spun (issue 11)
LIFT_LOAD = 1.0  # N: a wheel at or below this load is off the ground


@dataclass
class LiftEvent:
    wheel: str  # "FL".."RR", or "LEFT"/"RIGHT" for a two-wheel lift
    start: float  # s
    duration: float = 0.0  # s, updated while the lift lasts
    max_height: float = 0.0  # m (two-wheel lifts: the lower of the two lifted tyres' heights)


@dataclass
class RunRecord:
    """Summary of everything a manoeuvre table needs from one run."""

    max_abs_ltr: float = 0.0
    max_abs_roll: float = 0.0  # rad, body relative to road
    max_abs_sideslip: float = 0.0  # rad, at the CoG, at every speed
    max_abs_lat_accel: float = 0.0  # m/s^2
    wheel_lifts: list[LiftEvent] = field(default_factory=list)
    two_wheel_lifts: list[LiftEvent] = field(default_factory=list)
    rolled_over: bool = False
    timeout_time: float = 0.0  # s spent with the command timeout active
    _open: dict[str, LiftEvent] = field(default_factory=dict, repr=False)

    @property
    def two_wheel_lift(self) -> bool:
        return bool(self.two_wheel_lifts)

    @property
    def two_wheel_lift_time(self) -> float:
        return sum(e.duration for e in self.two_wheel_lifts)

    @property
    def tip_up(self) -> bool:
        return any(e.max_height >= TIP_UP_HEIGHT for e in self.two_wheel_lifts)

    @property
    def spun_out(self) -> bool:
        return self.max_abs_sideslip > SPIN_OUT_SIDESLIP

    @property
    def max_lift_height(self) -> float:
        return max((e.max_height for e in self.two_wheel_lifts), default=0.0)

    def update(
        self,
        time: float,
        step: float,
        loads: tuple[float, float, float, float],
        ltr: float,
        roll: float,
        sideslip: float,
        lat_accel: float,
        lift_heights: Sequence[float],  # m, each tyre's height above the road, FL FR RL RR
        timeout: bool,
        rolled_over: bool,
    ) -> None:
        self.max_abs_ltr = max(self.max_abs_ltr, abs(ltr))
        self.max_abs_roll = max(self.max_abs_roll, abs(roll))
        self.max_abs_sideslip = max(self.max_abs_sideslip, abs(sideslip))
        self.max_abs_lat_accel = max(self.max_abs_lat_accel, abs(lat_accel))
        self.rolled_over = self.rolled_over or rolled_over
        if timeout:
            self.timeout_time += step
        lifted = [load <= LIFT_LOAD for load in loads]
        if not self._open and not any(lifted):
            return   # nothing lifted, no lift to end (the common step, 1000 a second)
        for name, up in zip(("FL", "FR", "RL", "RR"), lifted, strict=True):
            self._track(name, up, time, step, 0.0, self.wheel_lifts)
        left = min(lift_heights[0], lift_heights[2])  # both wheels of a side at least this high
        right = min(lift_heights[1], lift_heights[3])
        self._track("LEFT", lifted[0] and lifted[2], time, step, left, self.two_wheel_lifts)
        self._track("RIGHT", lifted[1] and lifted[3], time, step, right, self.two_wheel_lifts)

    def _track(
        self, key: str, up: bool, time: float, step: float, height: float, log: list[LiftEvent]
    ) -> None:
        event = self._open.get(key)
        if up:
            if event is None:
                event = LiftEvent(key, time)
                self._open[key] = event
                log.append(event)
            event.duration += step
            event.max_height = max(event.max_height, height)
        elif event is not None:
            del self._open[key]
