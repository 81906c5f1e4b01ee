"""Longitudinal tyre force from the in-wheel motor torque feedback, eq. (20)."""

from __future__ import annotations

from fwid.config.vehicle import VehicleConfig
from fwid.daemon.core.estimation.filters import FilteredDerivative
from fwid.daemon.core.measurements import Quad

_ROLLING_SIGN_SPEED = 1.0   # rad/s over which the rolling-resistance moment changes sign


def rolling_resistance_moment(fz: float, wheel_speed: float, vehicle: VehicleConfig) -> float:
    """M_RR of eq. (20): f_rr Fz r, opposing the wheel's rotation (smoothed through zero)."""
    direction = max(-1.0, min(1.0, wheel_speed / _ROLLING_SIGN_SPEED))
    return vehicle.tyre.rolling_resistance * fz * vehicle.tyre.effective_radius * direction


class LongitudinalForceEstimator:
    """Fx = (T - M_RR - I_w omega_dot) / r per wheel, omega_dot from filtered wheel speeds."""

    def __init__(self, vehicle: VehicleConfig, accel_filter_time: float) -> None:
        self.vehicle = vehicle
        self.accel = [FilteredDerivative(accel_filter_time) for _ in range(4)]

    def update(self, wheel_speeds: Quad, torques: Quad, fz: Quad, sample_time: float
               ) -> tuple[Quad, Quad]:
        """(Fx per wheel, filtered wheel accelerations) from wheel speeds taken at
        ``sample_time``."""
        inertia = self.vehicle.motor.wheel_spin_inertia
        radius = self.vehicle.tyre.effective_radius
        fx, acc = [], []
        for i in range(4):
            omega_dot = self.accel[i].update(wheel_speeds[i], sample_time)
            m_rr = rolling_resistance_moment(fz[i], wheel_speeds[i], self.vehicle)
            fx.append((torques[i] - m_rr - inertia * omega_dot) / radius)   # eq. (20)
            acc.append(omega_dot)
        return (fx[0], fx[1], fx[2], fx[3]), (acc[0], acc[1], acc[2], acc[3])

    def reset(self) -> None:
        for f in self.accel:
            f.reset()
