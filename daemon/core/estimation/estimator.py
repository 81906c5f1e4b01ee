"""One estimation step per tick: measurements -> ``VehicleEstimate`` (section 3.2)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from fwid.config.kernels import Kernel
from fwid.config.vehicle import GRAVITY, VehicleConfig
from fwid.daemon.core.estimation.filters import ComplementaryFilter, FilteredDerivative
from fwid.daemon.core.estimation.lateral import SideslipFrictionEkf
from fwid.daemon.core.estimation.roll import RollEstimator
from fwid.daemon.core.estimation.velocity import LongitudinalVelocityEstimator
from fwid.daemon.core.estimation.vertical_loads import VerticalLoadEstimator
from fwid.daemon.core.estimation.wheel_forces import LongitudinalForceEstimator
from fwid.daemon.core.measurements import Measurements, Quad
from fwid.daemon.core.tuning import EstimationTuning
from fwid.daemon.core.vehicle_model import State, VehicleModel

_MIN_SPEED_FOR_SLIP = 1.0   # m/s: below it slip angles are undefined, vy is pulled to zero


@dataclass(frozen=True)
class VehicleEstimate:
    state: State                  # vx, vy, yaw rate, roll (the suspension's, eq. 4), roll rate
    road_roll: float              # rad, the body's roll over the road: suspension and tyres
    delta: float                  # front road-wheel angle, rad
    fx: Quad                      # N, eq. (20)
    fy: Quad                      # N, combined slip at the estimated slip angles
    fz: Quad                      # N, eq. (21)-(22) or the model (suspension invalid)
    mu: float
    ay_kin: float                 # m/s^2, measured lateral accel minus the gravity part of roll
    rear_slip_angle: float        # rad, beta_r of eq. (12), vehicle-dynamics sign (vy - l_r r)/vx
    ltr_now: float                # from the estimated loads: (right - left) / total
    wheel_accels: Quad            # rad/s^2, filtered
    vx_confidence: float          # 0..1
    vy_std: float                 # m/s, EKF standard deviation
    mu_confidence: float          # 0..1
    loads_from_suspension: bool

    @property
    def sideslip(self) -> float:
        return math.atan2(self.state[1], max(self.state[0], _MIN_SPEED_FOR_SLIP))


class StateEstimator:
    def __init__(self, vehicle: VehicleConfig, model: VehicleModel,
                 tuning: EstimationTuning, kernel: Kernel = Kernel.PYTHON) -> None:
        self.vehicle = vehicle
        self.model = model
        self.forces = LongitudinalForceEstimator(vehicle, tuning.wheel_accel_filter_time)
        self.loads = VerticalLoadEstimator(vehicle, model, tuning.suspension_rate_filter_time)
        self.roll = RollEstimator(vehicle, model, tuning.roll_fusion_time, tuning.roll_leak_time)
        self.velocity = LongitudinalVelocityEstimator(vehicle, model.tyre, tuning, kernel)
        self.lateral = SideslipFrictionEkf(tuning, vehicle.road_friction,
                                           abs(vehicle.tyre.pdy1))
        self.yaw_accel = FilteredDerivative(tuning.yaw_accel_filter_time)   # of the gyro
        self.yaw_rate = ComplementaryFilter()   # the gyro fused with eq. (3)'s yaw acceleration
        self.yaw_rate_fusion_time = tuning.yaw_rate_fusion_time
        self.body_lateral_forces: Quad | None = None   # the last tick's, for the loads

    def reset(self) -> None:
        self.forces.reset()
        self.loads.reset()
        self.roll.reset()
        self.velocity.reset()
        self.lateral.reset()
        self.yaw_accel.reset()
        self.yaw_rate.reset()
        self.body_lateral_forces = None

    def update(self, m: Measurements, dt: float) -> VehicleEstimate:
        driveline = self.vehicle.driveline
        delta = m.steering_wheel_angle / driveline.steering_ratio
        suspension_ok = m.validity.suspension
        previous_roll = self.roll.road_roll if self.roll.road_roll is not None else 0.0
        # The loads take a_y less the gravity part of the last tick's roll: they feed this one's.
        ay_kin = m.lateral_accel - GRAVITY * math.sin(previous_roll)
        ax = m.longitudinal_accel
        if suspension_ok:
            fz = self.loads.update(m.suspension_displacements, ay_kin, ax,
                                   m.sample_time("suspension"), self.body_lateral_forces)
            road_roll, roll = self.roll.update(m.roll_rate, m.suspension_displacements, fz, dt)
        else:
            road_roll, roll = self.roll.update_without_suspension(m.roll_rate, ay_kin, dt)
        ay_kin = m.lateral_accel - GRAVITY * math.sin(road_roll)
        if not suspension_ok:
            fz = self.model.wheel_loads(roll, m.roll_rate, ay_kin, ax)
        torques = m.motor_torques if m.validity.motor_torques else (0.0, 0.0, 0.0, 0.0)
        fx, wheel_accels = self.forces.update(m.wheel_speeds, torques, fz,
                                              m.sample_time("wheel_speeds"))
        ekf = self.lateral
        vx = self.velocity.update(m.wheel_speeds, wheel_accels, fx, fz, ekf.mu, delta, ekf.vy,
                                  m.yaw_rate, ax, dt)
        ekf.predict(ay_kin, vx, m.yaw_rate, dt)
        yaw_accel = self.yaw_accel.update(m.yaw_rate, m.sample_time("imu"))
        fy: Quad = (0.0, 0.0, 0.0, 0.0)
        model_yaw_accel = 0.0
        if vx > _MIN_SPEED_FOR_SLIP:
            x_pred: State = (vx, ekf.vy, m.yaw_rate, roll, m.roll_rate)
            # The tyres' lateral forces follow their slip through the relaxation length: while
            # the handwheel turns they see the steer of sigma_y / vx ago.
            lag = self.vehicle.tyre.relaxation_length_y / vx
            delta_seen = delta - lag * m.steering_wheel_rate / driveline.steering_ratio
            prior = self.model.linearise(x_pred, fx, delta_seen, fz, ekf.mu)
            ekf.correct(ay_kin, yaw_accel, ax, prior)
            fy = prior.lateral_forces   # at the prior vy: one model evaluation per tick
            model_yaw_accel = prior.xdot[2]   # eq. (3): M_z / I_z
            cd, sd = math.cos(delta), math.sin(delta)
            self.body_lateral_forces = (fx[0] * sd + fy[0] * cd, fx[1] * sd + fy[1] * cd,
                                        fy[2], fy[3])
        else:
            ekf.vy = 0.0
            self.body_lateral_forces = None
        yaw_rate = self.yaw_rate.update(m.yaw_rate, model_yaw_accel, dt,
                                        self.yaw_rate_fusion_time)
        state: State = (vx, ekf.vy, yaw_rate, roll, m.roll_rate)
        total = sum(fz)
        ltr_now = (fz[1] + fz[3] - fz[0] - fz[2]) / total if total > 0.0 else 0.0
        lr = self.vehicle.body.cg_to_rear_axle
        rear_slip = math.atan((state[1] - lr * yaw_rate) / max(vx, _MIN_SPEED_FOR_SLIP))
        return VehicleEstimate(
            state=state, road_roll=road_roll, delta=delta, fx=fx, fy=fy, fz=fz, mu=ekf.mu,
            ay_kin=ay_kin,
            rear_slip_angle=rear_slip, ltr_now=ltr_now, wheel_accels=wheel_accels,
            vx_confidence=self.velocity.confidence, vy_std=ekf.vy_std,
            mu_confidence=ekf.mu_confidence, loads_from_suspension=suspension_ok,
        )
