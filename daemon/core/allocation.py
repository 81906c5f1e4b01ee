"""Wheel force limits, the passive split, and forces -> motor torques (inverse of eq. 20)."""

from __future__ import annotations

import math

from fwid.config.vehicle import VehicleConfig
from fwid.daemon.core.estimation.wheel_forces import rolling_resistance_moment
from fwid.daemon.core.measurements import Measurements, Quad
from fwid.daemon.core.tyre_model import MagicFormulaTyre

_MIN_ADHESION_SHARE = 0.05   # the friction-ellipse bound never shrinks below this share of Dx
NO_WHEEL = (False, False, False, False)     # FL, FR, RL, RR (measurements.WHEELS)


def passive_torques(measurements: Measurements, vehicle: VehicleConfig) -> Quad:
    """The driver's request split equally: F = a_pedal F_drive,max - b_pedal F_brake,max,
    T = F / 4 * r at each wheel (the baseline and the daemon's fail-safe)."""
    d = vehicle.driveline
    force = measurements.accel_pedal * d.max_drive_force - measurements.brake_pedal * (
        d.max_brake_force)
    torque = force / 4.0 * vehicle.tyre.effective_radius
    return (torque, torque, torque, torque)


def passive_forces(measurements: Measurements, vehicle: VehicleConfig) -> Quad:
    """The passive split as tyre forces (the MPC's driver reference and the LTR prediction)."""
    t = passive_torques(measurements, vehicle)
    r = vehicle.tyre.effective_radius
    return (t[0] / r, t[1] / r, t[2] / r, t[3] / r)


def motor_torque_limit(wheel_speed: float, vehicle: VehicleConfig) -> float:
    """min(peak torque, peak power / |omega|), N m, symmetric for motoring and regenerating."""
    m = vehicle.motor
    speed = abs(wheel_speed)
    return m.peak_torque if speed * m.peak_torque <= m.peak_power else m.peak_power / speed


def force_limits(wheel_speeds: Quad, fz: Quad, fy: Quad, mu: float, margin: float,
                 tyre: MagicFormulaTyre, vehicle: VehicleConfig,
                 trade_lateral: tuple[bool, bool, bool, bool] = NO_WHEEL) -> tuple[Quad, Quad]:
    """Box limits of eq. (26) per wheel: the motor at the current wheel speed and the friction
    ellipse (Fx/Dx)^2 + (Fy/Dy)^2 <= margin^2 at the estimated Fz, mu and Fy.

    A wheel marked in ``trade_lateral`` is bounded by margin x Dx instead of the ellipse: it
    may be given longitudinal force its present lateral force leaves no room for, and the tyre
    then gives up lateral force for it (combined slip; the MPC's model has the trade through
    dFy/dFx, ``VehicleModel.linearise``)."""
    r = vehicle.tyre.effective_radius
    lo, hi = [], []
    for i in range(4):
        motor = motor_torque_limit(wheel_speeds[i], vehicle) / r
        dx = tyre.longitudinal_peak(fz[i], mu)
        dy = max(tyre.lateral_peak(fz[i], mu), 1.0)
        used = 0.0 if trade_lateral[i] else min(1.0, (fy[i] / dy) ** 2 / (margin * margin))
        adhesion = max(margin * dx * math.sqrt(1.0 - used), _MIN_ADHESION_SHARE * dx)
        limit = min(motor, adhesion)
        lo.append(-limit)
        hi.append(limit)
    return (lo[0], lo[1], lo[2], lo[3]), (hi[0], hi[1], hi[2], hi[3])


def forces_to_torques(forces: Quad, fz: Quad, wheel_speeds: Quad, wheel_accel: float,
                      vehicle: VehicleConfig) -> Quad:
    """Inverse of eq. (20): T = Fx r + M_RR + I_w omega_dot, clipped to the motor limits.

    ``wheel_accel`` is the wheel acceleration the plan implies (vehicle acceleration / r), not
    the measured one: feeding a spinning wheel's measured acceleration back would add torque.
    """
    r = vehicle.tyre.effective_radius
    inertia = vehicle.motor.wheel_spin_inertia
    out = []
    for i in range(4):
        torque = forces[i] * r + rolling_resistance_moment(fz[i], wheel_speeds[i], vehicle) + (
            inertia * wheel_accel)
        limit = motor_torque_limit(wheel_speeds[i], vehicle)
        out.append(max(-limit, min(limit, torque)))
    return (out[0], out[1], out[2], out[3])
