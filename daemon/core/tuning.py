"""Schema of ``config/controller.yaml``: the controller's tuning (see the comments there).

Angles are configured in degrees (``_deg`` keys); the properties without suffix return radians.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from pathlib import Path

from fwid.config.kernels import Kernel
from fwid.config.loader import bounds, load_file
from fwid.config.vehicle import CONFIG_DIR


class OperatingMode(enum.Enum):
    PASSIVE = "passive"   # driver's request split equally: the baseline, no torque vectoring
    ACTIVE = "active"     # supervisor + MPC torque vectoring


@dataclass(frozen=True)
class EstimationTuning:
    wheel_accel_filter_time: float = field(metadata=bounds(0.001, 0.5))
    suspension_rate_filter_time: float = field(metadata=bounds(0.001, 0.5))
    roll_fusion_time: float = field(metadata=bounds(0.01, 5.0))
    roll_leak_time: float = field(metadata=bounds(0.05, 10.0))
    vx_accel_noise: float = field(metadata=bounds(0.01, 10.0))
    vx_wheel_noise: float = field(metadata=bounds(0.001, 5.0))
    vx_innovation_gate: float = field(metadata=bounds(0.1, 20.0))
    vx_trust_utilisation: float = field(metadata=bounds(0.1, 1.0))
    vx_wheel_accel_gate: float = field(metadata=bounds(0.1, 50.0))
    vx_coast_confidence_time: float = field(metadata=bounds(0.1, 30.0))
    vy_accel_noise: float = field(metadata=bounds(0.01, 10.0))
    ay_noise: float = field(metadata=bounds(0.01, 10.0))
    mu_process_noise: float = field(metadata=bounds(0.0, 10.0))
    mu_min: float = field(metadata=bounds(0.05, 1.5))
    mu_max: float = field(metadata=bounds(0.05, 2.0))
    mu_excitation: float = field(metadata=bounds(0.0, 20.0))
    yaw_accel_filter_time: float = field(metadata=bounds(0.001, 0.5))
    yaw_accel_noise: float = field(metadata=bounds(0.01, 50.0))
    yaw_rate_fusion_time: float = field(metadata=bounds(0.001, 1.0))
    mu_yaw_excitation: float = field(metadata=bounds(0.0, 50.0))

    def validate(self) -> str | None:
        if self.mu_min >= self.mu_max:
            return "mu_min: must be below mu_max"
        return None


@dataclass(frozen=True)
class SupervisorTuning:
    min_speed: float = field(metadata=bounds(0.5, 20.0))
    understeer_quad: float = field(metadata=bounds(1e-6, 0.1))
    beta_act_deg: float = field(metadata=bounds(0.1, 20.0))
    beta_lim_deg: float = field(metadata=bounds(0.2, 30.0))
    beta_exit_deg: float = field(metadata=bounds(0.05, 20.0))
    k_gamma_s: float = field(metadata=bounds(0.01, 0.999))
    ltr_max: float = field(metadata=bounds(0.2, 1.0))
    ltr_enter: float = field(metadata=bounds(0.1, 1.5))
    ltr_exit: float = field(metadata=bounds(0.05, 1.5))
    ltr_margin_no_suspension: float = field(metadata=bounds(0.0, 0.5))
    min_dwell: float = field(metadata=bounds(0.0, 5.0))
    release_delay: float = field(metadata=bounds(0.0, 5.0))
    k1: float = field(metadata=bounds(0.0, 100.0))
    k2: float = field(metadata=bounds(0.0, 100.0))
    tau: float = field(metadata=bounds(0.001, 5.0))
    rollover_yaw_ref_rate: float = field(metadata=bounds(0.1, 100.0))
    exit_yaw_ref_rate: float = field(metadata=bounds(0.1, 100.0))
    accel_filter_time: float = field(metadata=bounds(0.0, 1.0))
    ltr_full_intervention: float = field(metadata=bounds(0.1, 2.0))
    rollover_speed_decel: float = field(metadata=bounds(0.1, 100.0))
    rollover_speed_decel_share: float = field(metadata=bounds(0.01, 1.0))
    rollover_speed_release: float = field(metadata=bounds(0.0, 1.0))

    @property
    def beta_act(self) -> float:
        return math.radians(self.beta_act_deg)

    @property
    def beta_lim(self) -> float:
        return math.radians(self.beta_lim_deg)

    @property
    def beta_exit(self) -> float:
        return math.radians(self.beta_exit_deg)

    def validate(self) -> str | None:
        if not self.beta_exit_deg < self.beta_act_deg < self.beta_lim_deg:
            return "beta_act_deg: need beta_exit_deg < beta_act_deg < beta_lim_deg"
        if self.ltr_exit >= self.ltr_enter:
            return "ltr_exit: must be below ltr_enter (hysteresis)"
        if self.ltr_full_intervention <= self.ltr_enter:
            return "ltr_full_intervention: must be above ltr_enter"
        return None


@dataclass(frozen=True)
class PredictionTuning:
    n_predict: int = field(metadata=bounds(1, 200))
    step: float = field(metadata=bounds(0.002, 0.1))
    steering_fit_window: float = field(metadata=bounds(0.02, 1.0))
    steering_hold_after: float = field(metadata=bounds(0.0, 2.0))
    max_steering_wheel_angle_deg: float = field(metadata=bounds(90.0, 1500.0))
    max_steering_wheel_rate_deg_s: float = field(metadata=bounds(100.0, 3000.0))
    steering_stall_factor: float = field(metadata=bounds(1.5, 100.0))
    steering_ramp_end_rate_deg_s: float = field(metadata=bounds(10.0, 3000.0))
    steering_ramp_end_ratio: float = field(metadata=bounds(0.0, 0.9))

    @property
    def steering_ramp_end_rate(self) -> float:
        return math.radians(self.steering_ramp_end_rate_deg_s)

    @property
    def max_steering_wheel_angle(self) -> float:
        return math.radians(self.max_steering_wheel_angle_deg)

    @property
    def max_steering_wheel_rate(self) -> float:
        return math.radians(self.max_steering_wheel_rate_deg_s)


@dataclass(frozen=True)
class SolverTuning:
    max_iter: int = field(metadata=bounds(10, 100_000))
    eps_abs: float = field(metadata=bounds(1e-8, 1e-1))
    eps_rel: float = field(metadata=bounds(1e-8, 1e-1))
    rho: float = field(metadata=bounds(1e-6, 1e3))
    check_termination: int = field(metadata=bounds(1, 1000))


@dataclass(frozen=True)
class MpcTuning:
    step: float = field(metadata=bounds(0.002, 0.1))
    horizon: int = field(metadata=bounds(2, 100))
    n_control: int = field(metadata=bounds(1, 100))
    weight_speed: float = field(metadata=bounds(0.0, 1e6))
    weight_yaw_rate: float = field(metadata=bounds(0.0, 1e8))
    weight_move: float = field(metadata=bounds(0.0, 1e6))
    weight_driver_split: float = field(metadata=bounds(0.0, 1e6))
    torque_rate_max: float = field(metadata=bounds(100.0, 1e6))
    hold_torque_rate: float = field(metadata=bounds(100.0, 1e6))
    full_rate_steering_rate_deg: float = field(metadata=bounds(1.0, 1e5))
    full_rate_after_entry: float = field(metadata=bounds(0.0, 10.0))
    adhesion_margin: float = field(metadata=bounds(0.1, 1.0))
    rollover_front_trade: bool
    rollover_rear_trade: bool
    ltr_soft_constraint: bool
    ltr_slack_weight: float = field(metadata=bounds(0.0, 1e9))
    plan_max_age: int = field(metadata=bounds(0, 100))
    solver: SolverTuning

    def validate(self) -> str | None:
        if self.n_control > self.horizon:
            return "n_control: must not exceed horizon"
        if self.hold_torque_rate > self.torque_rate_max:
            return "hold_torque_rate: must not exceed torque_rate_max"
        return None


@dataclass(frozen=True)
class ControllerTuning:
    mode: OperatingMode
    estimation: EstimationTuning
    supervisor: SupervisorTuning
    prediction: PredictionTuning
    mpc: MpcTuning
    kernel: Kernel = Kernel.PYTHON


def load_tuning(path: str | Path = CONFIG_DIR / "controller.yaml") -> ControllerTuning:
    return load_file(path, ControllerTuning)
