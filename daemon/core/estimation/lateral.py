"""Lateral velocity and road friction: a two-state EKF on (vy, mu), after ref. [8] of the paper.

Prediction: vy_dot = a_y,kin - vx r (kinematics, eq. 2), mu a random walk. Measurement: the
kinematic lateral acceleration a_y,kin = a_y,meas - g sin(roll) against the tyre model's
sum(Fy)/m at (vy, mu). The tyre model makes vy observable while the tyres are in their linear
range; mu is observable only when the tyres are used near their limit (the sensitivity
d a_y / d mu is small at small slip): it is updated only when that sensitivity exceeds
``mu_excitation`` and otherwise keeps its last value. The measured total acceleration is a hard
lower bound on mu (no tyre gives more than its peak).
"""

from __future__ import annotations

import math

from fwid.config.vehicle import GRAVITY
from fwid.daemon.core.tuning import EstimationTuning
from fwid.daemon.core.vehicle_model import Linearisation

_MU_CONFIDENCE_TIME = 2.0   # s over which the mu confidence decays after the last excitation


class SideslipFrictionEkf:
    def __init__(self, tuning: EstimationTuning, mu_nominal: float, peak_coefficient: float):
        self.tuning = tuning
        self.mu_nominal = mu_nominal
        self.peak_coefficient = peak_coefficient   # |PDY1|: tyre peak friction at mu = 1
        self.reset()

    def reset(self) -> None:
        self.vy = 0.0
        self.mu = self.mu_nominal
        self.p = [[0.1, 0.0], [0.0, 0.04]]
        self.since_excited = math.inf

    def predict(self, ay_kin: float, vx: float, yaw_rate: float, dt: float) -> None:
        t = self.tuning
        self.vy += dt * (ay_kin - vx * yaw_rate)
        self.p[0][0] += t.vy_accel_noise ** 2 * dt
        self.p[1][1] += t.mu_process_noise ** 2 * dt
        self.since_excited += dt

    def correct(self, ay_kin: float, ax: float, model: Linearisation) -> None:
        """``model`` is the linearisation at the predicted (vy, mu)."""
        t = self.tuning
        h_vy = model.a[1][1]                       # d(sum Fy / m)/d vy = d vy_dot / d vy
        h_mu = model.lateral_accel_d_mu
        if abs(h_mu) < t.mu_excitation:
            h_mu = 0.0
        else:
            self.since_excited = 0.0
        p = self.p
        ph0 = p[0][0] * h_vy + p[0][1] * h_mu
        ph1 = p[1][0] * h_vy + p[1][1] * h_mu
        s = h_vy * ph0 + h_mu * ph1 + t.ay_noise ** 2
        k0, k1 = ph0 / s, ph1 / s
        innovation = ay_kin - model.lateral_accel
        self.vy += k0 * innovation
        self.mu += k1 * innovation
        # Joseph-free covariance update (P - K H P), symmetric by construction here.
        self.p = [
            [p[0][0] - k0 * ph0, p[0][1] - k0 * ph1],
            [p[1][0] - k1 * ph0, p[1][1] - k1 * ph1],
        ]
        lower = math.hypot(ax, ay_kin) / (GRAVITY * self.peak_coefficient)
        self.mu = min(max(self.mu, t.mu_min, lower), t.mu_max)

    @property
    def vy_std(self) -> float:
        return math.sqrt(max(self.p[0][0], 0.0))

    @property
    def mu_confidence(self) -> float:
        return max(0.0, 1.0 - self.since_excited / _MU_CONFIDENCE_TIME)
