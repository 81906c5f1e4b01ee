"""Roll angle: the body's roll over the road, suspension displacements and the tyres'
deflection fused with the gyro roll rate (complementary filter); without valid displacements
the gyro is integrated and pulled toward eq. (4)'s response to the measured lateral
acceleration (``RollResponse``). The model's roll state (eq. 4, Table 1's K relative to the
wheels) is the suspension's share of it: the road roll less the tyres' share."""

from __future__ import annotations

import math

from fwid.config.vehicle import VehicleConfig
from fwid.daemon.core.estimation.filters import ComplementaryFilter
from fwid.daemon.core.estimation.vertical_loads import on_the_road
from fwid.daemon.core.measurements import Quad
from fwid.daemon.core.vehicle_model import VehicleModel, state_derivative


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


class RollResponse:
    """Eq. (4) driven by the measured lateral acceleration: the suspension roll the model's
    body has at it, its inertia and damping included (the steady roll is this settled)."""

    def __init__(self, model: VehicleModel) -> None:
        self.model = model
        self.roll: float | None = None
        self.rate = 0.0

    def follow(self, roll: float, rate: float) -> None:
        """Take the measured state (while the displacements are valid)."""
        self.roll, self.rate = roll, rate

    def step(self, ay: float, dt: float) -> float:
        """The roll after ``dt`` at the kinematic lateral acceleration ``ay`` (semi-implicit
        Euler; the roll mode's omega_n dt is 0.06 at 10 ms). Starts at the steady roll."""
        if self.roll is None:
            self.roll, self.rate = self.model.steady_roll(ay), 0.0
            return self.roll
        p = self.model.params
        roll_accel = state_derivative(p, (0.0, 0.0, 0.0, self.roll, self.rate), 0.0,
                                      p.mass * ay, 0.0)[4]   # eq. (4), sum Fy = m a_y
        self.rate += dt * roll_accel
        self.roll += dt * self.rate
        return self.roll

    def reset(self) -> None:
        self.roll, self.rate = None, 0.0


class RollEstimator:
    def __init__(self, vehicle: VehicleConfig, model: VehicleModel, fusion_time: float,
                 leak_time: float) -> None:
        self.vehicle = vehicle
        self.tyres = TyreCompliance(vehicle, model)
        self.static_loads = model.params.static_loads
        self.fusion_time = fusion_time
        self.leak_time = leak_time
        self.filter = ComplementaryFilter()
        self.response = RollResponse(model)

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
        suspension_rate = roll_rate / (1.0 + self.tyres.per_roll)
        if not all(on_the_road(loads, self.static_loads)):
            road = self.filter.update(springs + tyres, roll_rate, dt, math.inf)
            self.response.follow(springs, suspension_rate)
            return road, springs
        road = self.filter.update(springs + tyres, roll_rate, dt, self.fusion_time)
        self.response.follow(road - tyres, suspension_rate)
        return road, road - tyres

    def update_without_suspension(self, roll_rate: float, ay: float,
                                  dt: float) -> tuple[float, float]:
        """(road roll, suspension roll) with the suspension group invalid: the gyro pulled
        toward the road roll of eq. (4)'s response to the kinematic a_y ``ay``."""
        modelled = self.response.step(ay, dt)
        road = self.filter.update(self.tyres.road_roll(modelled, ay), roll_rate, dt,
                                  self.leak_time)
        return road, self.tyres.suspension_roll(road, ay)

    def reset(self) -> None:
        self.filter.reset()
        self.response.reset()
