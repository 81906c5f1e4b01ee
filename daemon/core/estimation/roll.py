"""Roll angle: suspension displacements fused with the gyro roll rate (complementary filter);
without valid displacements the gyro is integrated and pulled toward the steady roll of the
measured lateral acceleration (eq. 4 in steady state)."""

from __future__ import annotations

from fwid.config.vehicle import VehicleConfig
from fwid.daemon.core.estimation.filters import ComplementaryFilter
from fwid.daemon.core.measurements import Quad


def roll_from_displacements(displacement: Quad, vehicle: VehicleConfig) -> float:
    """Suspension roll (right side down +): mean of the axles' (S_right - S_left) / track."""
    body = vehicle.body
    front = (displacement[1] - displacement[0]) / body.track_front
    rear = (displacement[3] - displacement[2]) / body.track_rear
    return 0.5 * (front + rear)


class RollEstimator:
    def __init__(self, vehicle: VehicleConfig, fusion_time: float, leak_time: float) -> None:
        self.vehicle = vehicle
        self.fusion_time = fusion_time
        self.leak_time = leak_time
        self.filter = ComplementaryFilter()

    @property
    def roll(self) -> float | None:
        """The last estimate (None before the first update)."""
        return self.filter.value

    def update(self, roll_rate: float, displacement: Quad | None, steady_roll: float,
               dt: float) -> float:
        """``displacement`` None means the suspension group is invalid."""
        if displacement is not None:
            target, time_constant = roll_from_displacements(displacement, self.vehicle), \
                self.fusion_time
        else:
            target, time_constant = steady_roll, self.leak_time
        return self.filter.update(target, roll_rate, dt, time_constant)

    def reset(self) -> None:
        self.filter.reset()
