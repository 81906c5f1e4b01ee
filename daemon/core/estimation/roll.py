"""Roll angle: the body's roll over the road, suspension displacements and the tyres'
deflection fused with the gyro roll rate (complementary filter); without valid displacements
the gyro is integrated and pulled toward the steady roll of the measured lateral acceleration
(eq. 4 in steady state). The model's roll state (eq. 4, Table 1's K relative to the wheels) is
the suspension's share of it: the road roll less the tyres' share."""

from __future__ import annotations

import math

from fwid.config.vehicle import VehicleConfig
from fwid.daemon.core.estimation.filters import ComplementaryFilter
from fwid.daemon.core.estimation.vertical_loads import on_the_road
from fwid.daemon.core.measurements import Quad
from fwid.daemon.core.vehicle_model import VehicleModel


def roll_from_displacements(displacement: Quad, vehicle: VehicleConfig) -> float:
    """Suspension roll (right side down +): mean of the axles' (S_right - S_left) / track."""
    body = vehicle.body
    front = (displacement[1] - displacement[0]) / body.track_front
    rear = (displacement[3] - displacement[2]) / body.track_rear
    return 0.5 * (front + rear)


class TyreCompliance:
    """The tyres' share of the roll over the road: each axle's right tyre compressed by
    (Fz_R - Fz0) / k_t, the left one by (Fz_L - Fz0) / k_t, so the axle leans by
    (Fz_R - Fz_L) / (k_t t); the mean of the axles, as for the springs. In the model's loads
    (``VehicleModel.wheel_loads``, no lift) that is linear, kappa phi + gamma a_y, which
    ``suspension_roll`` inverts where the loads come from the model."""

    def __init__(self, vehicle: VehicleConfig, model: VehicleModel) -> None:
        p, k_t = model.params, vehicle.suspension.tyre_vertical_stiffness
        self.lever_front = 1.0 / (k_t * p.track_front)
        self.lever_rear = 1.0 / (k_t * p.track_rear)
        # R - L load difference per axle: 2 (share K phi / t + geo a_y) (wheel_loads).
        front = (p.share_front / p.track_front, p.geo_front)
        rear = ((1.0 - p.share_front) / p.track_rear, p.geo_rear)
        self.per_roll = p.roll_stiffness * (front[0] * self.lever_front + rear[0] * self.lever_rear)
        self.per_ay = front[1] * self.lever_front + rear[1] * self.lever_rear

    def roll(self, loads: Quad) -> float:
        return 0.5 * ((loads[1] - loads[0]) * self.lever_front
                      + (loads[3] - loads[2]) * self.lever_rear)

    def suspension_roll(self, road_roll: float, ay: float) -> float:
        """The suspension roll whose model loads give ``road_roll`` at ``ay``."""
        return (road_roll - self.per_ay * ay) / (1.0 + self.per_roll)

    def road_roll(self, suspension_roll: float, ay: float) -> float:
        return (1.0 + self.per_roll) * suspension_roll + self.per_ay * ay


class RollEstimator:
    def __init__(self, vehicle: VehicleConfig, model: VehicleModel, fusion_time: float,
                 leak_time: float) -> None:
        self.vehicle = vehicle
        self.tyres = TyreCompliance(vehicle, model)
        self.static_loads = model.params.static_loads
        self.fusion_time = fusion_time
        self.leak_time = leak_time
        self.filter = ComplementaryFilter()

    @property
    def road_roll(self) -> float | None:
        """The last estimate of the roll over the road (None before the first update)."""
        return self.filter.value

    def update(self, roll_rate: float, displacement: Quad, loads: Quad,
               dt: float) -> tuple[float, float]:
        """(road roll, suspension roll) from the displacements and the tyres' loads estimated
        from them. While a wheel may be off the road (``on_the_road``) neither tells the
        body's roll (a lifted wheel hangs from the body, its height unmeasured): the gyro alone
        carries the road roll, and the suspension's is the displacements'."""
        springs, tyres = roll_from_displacements(displacement, self.vehicle), \
            self.tyres.roll(loads)
        if not all(on_the_road(loads, self.static_loads)):
            return self.filter.update(springs + tyres, roll_rate, dt, math.inf), springs
        road = self.filter.update(springs + tyres, roll_rate, dt, self.fusion_time)
        return road, road - tyres

    def update_without_suspension(self, roll_rate: float, steady_roll: float, ay: float,
                                  dt: float) -> tuple[float, float]:
        """(road roll, suspension roll) with the suspension group invalid: the gyro pulled
        toward the road roll of ``steady_roll`` (the model's suspension roll at ``ay``)."""
        road = self.filter.update(self.tyres.road_roll(steady_roll, ay), roll_rate, dt,
                                  self.leak_time)
        return road, self.tyres.suspension_roll(road, ay)

    def reset(self) -> None:
        self.filter.reset()
