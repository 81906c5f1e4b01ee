"""In-wheel motors: torque and power limits at the wheel speed, then a first-order lag.

Each motor follows ``tau * dT/dt = T_lim - T`` with ``|T_lim| <= min(T_peak, P_peak/|omega|)``
for driving and regenerating alike. The lag is integrated exactly over a step (zero-order hold
of the target), so it is stable for any step.
"""

from __future__ import annotations

import math

from fwid.config.vehicle import MotorParameters


class Motors:
    """Four motor torque states (N m at the wheel, FL FR RL RR)."""

    def __init__(self, params: MotorParameters, step: float, lag_scale: float = 1.0,
                 torque_scale: float = 1.0, power_scale: float = 1.0) -> None:
        self.peak_torque = params.peak_torque * torque_scale
        self.peak_power = params.peak_power * power_scale
        self.time_constant = params.time_constant * lag_scale
        self._blend = 1.0 - math.exp(-step / self.time_constant)
        self.torque = [0.0, 0.0, 0.0, 0.0]

    def limit(self, request: float, wheel_speed: float) -> float:
        """The torque the inverter can deliver at ``wheel_speed`` (rad/s)."""
        cap = self.peak_torque
        speed = abs(wheel_speed)
        if speed * cap > self.peak_power:
            cap = self.peak_power / speed
        return max(-cap, min(cap, request))

    def step(self, targets: list[float], wheel_speeds: list[float]) -> list[float]:
        """Advance one integration step toward ``targets``; return the actual torques."""
        blend = self._blend
        torque = self.torque
        for i in range(4):
            torque[i] += (self.limit(targets[i], wheel_speeds[i]) - torque[i]) * blend
        return torque
