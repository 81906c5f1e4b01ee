"""Lateral velocity and road friction: a two-state EKF on (vy, mu), after ref. [8] of the paper.

Prediction: vy_dot = a_y,kin - vx r (kinematics, eq. 2), mu a random walk. Two measurements,
each against the tyre model at (vy, mu): the kinematic lateral acceleration a_y,kin = a_y,meas -
g sin(roll) against sum(Fy)/m, and the yaw acceleration (the gyro's filtered derivative)
against eq. (3)'s M_z / I_z (the model at the steer the relaxed tyres see, ``StateEstimator``).
The first fixes the sum of the axle forces, the second their split between front and rear:
with a_y alone, a friction guessed too high is explained away by a
wrong vy (mu 0.3 road, 35 km/h fishhook: mu 0.82 and vy -0.9 m/s against the true +0.7, and
the controller spun the car). mu is observable only when the tyres are used near their limit
(the sensitivity to mu is small at small slip): each measurement updates it only when its
sensitivity exceeds its excitation threshold; otherwise mu keeps its value. The measured total
acceleration is a hard lower bound on mu (no tyre gives more than its peak).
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

    def correct(self, ay_kin: float, yaw_accel: float, ax: float,
                model: Linearisation) -> None:
        """``model`` is the linearisation at the predicted (vy, mu); ``yaw_accel`` is the
        measured one (rad/s^2)."""
        t = self.tuning
        self._update(ay_kin - model.lateral_accel, model.a[1][1], model.lateral_accel_d_mu,
                     t.mu_excitation, t.ay_noise)
        self._update(yaw_accel - model.xdot[2], model.a[2][1], model.yaw_accel_d_mu,
                     t.mu_yaw_excitation, t.yaw_accel_noise)
        lower = math.hypot(ax, ay_kin) / (GRAVITY * self.peak_coefficient)
        self.mu = min(max(self.mu, t.mu_min, lower), t.mu_max)

    def _update(self, innovation: float, h_vy: float, h_mu: float, excitation: float,
                noise: float) -> None:
        """One scalar measurement: innovation z - h(x), sensitivities (h_vy, h_mu)."""
        if abs(h_mu) < excitation:
            h_mu = 0.0
        else:
            self.since_excited = 0.0
        p = self.p
        ph0 = p[0][0] * h_vy + p[0][1] * h_mu
        ph1 = p[1][0] * h_vy + p[1][1] * h_mu
        s = h_vy * ph0 + h_mu * ph1 + noise ** 2
        k0, k1 = ph0 / s, ph1 / s
        self.vy += k0 * innovation
        self.mu += k1 * innovation
        # Joseph-free covariance update (P - K H P), symmetric by construction here.
        self.p = [
            [p[0][0] - k0 * ph0, p[0][1] - k0 * ph1],
            [p[1][0] - k1 * ph0, p[1][1] - k1 * ph1],
        ]

    @property
    def vy_std(self) -> float:
        return math.sqrt(max(self.p[0][0], 0.0))

    @property
    def mu_confidence(self) -> float:
        return max(0.0, 1.0 - self.since_excited / _MU_CONFIDENCE_TIME)
