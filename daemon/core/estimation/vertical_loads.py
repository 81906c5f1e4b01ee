"""Vertical wheel loads from the suspension displacement sensors, eq. (21)-(22).

Per axle, the corner force is the wheel-rate spring plus the anti-roll bar coupling
K_arb (S_l - S_r) plus the damper on the displacement rate (eq. 21); the tyre carries that change
plus the parts that bypass the springs (the "dF_z/dF_y F_y" K&C term of eq. 21: lateral force
through the roll centre, read here as the axle's sprung share of m a_y times h_rc / t, plus the
unsprung masses' inertia at wheel-centre height, and the anti-dive/squat share of the
longitudinal transfer), so F_z = F_z0 + that change (eq. 22 with its typo read as PAPER-NOTES
says). Displacements are zero at the static design load.
"""

from __future__ import annotations

from fwid.config.vehicle import VehicleConfig
from fwid.daemon.core.estimation.filters import FilteredDerivative
from fwid.daemon.core.measurements import Quad
from fwid.daemon.core.vehicle_model import VehicleModel


def anti_roll_bar_rate(axle_roll_stiffness: float, spring_rate: float, track: float) -> float:
    """Bar rate K_arb (N/m of S_l - S_r) so that springs + bar give the axle's roll stiffness.

    In pure roll S_r = -S_l = t phi / 2, the axle moment is (k_s + 2 K_arb) t^2 phi / 2.
    """
    return max(0.0, 0.5 * (2.0 * axle_roll_stiffness / (track * track) - spring_rate))


class VerticalLoadEstimator:
    def __init__(self, vehicle: VehicleConfig, model: VehicleModel, rate_filter_time: float):
        susp, body = vehicle.suspension, vehicle.body
        share = susp.roll_stiffness_share_front
        self.spring = (susp.spring_rate_front, susp.spring_rate_rear)
        self.bar = (
            anti_roll_bar_rate(share * susp.roll_stiffness, susp.spring_rate_front,
                               body.track_front),
            anti_roll_bar_rate((1.0 - share) * susp.roll_stiffness, susp.spring_rate_rear,
                               body.track_rear),
        )
        self.damping = (susp.heave_damping_front, susp.heave_damping_rear)
        self.geometric = (model.params.geo_front, model.params.geo_rear)
        self.anti_pitch = susp.anti_squat_dive * 0.5 * model.params.pitch_transfer
        self.static = model.params.static_loads
        self.rates = [FilteredDerivative(rate_filter_time) for _ in range(4)]

    def update(self, displacement: Quad, ay: float, ax: float, sample_time: float) -> Quad:
        """Loads FL FR RL RR from displacements (compression +) taken at ``sample_time``,
        kinematic a_y and a_x."""
        rate = [self.rates[i].update(displacement[i], sample_time) for i in range(4)]
        loads = []
        for axle in (0, 1):
            left, right = 2 * axle, 2 * axle + 1
            k_s, k_b, c_s = self.spring[axle], self.bar[axle], self.damping[axle]
            s_l, s_r = displacement[left], displacement[right]
            bypass = self.geometric[axle] * ay                     # dFz/dFy * Fy term, eq. (21)
            pitch = self.anti_pitch * ax * (-1.0 if axle == 0 else 1.0)   # dFz/dFx * Fx term
            f_l = k_s * s_l + k_b * (s_l - s_r) + c_s * rate[left] - bypass + pitch
            f_r = k_s * s_r + k_b * (s_r - s_l) + c_s * rate[right] + bypass + pitch
            loads.append(max(self.static[left] + f_l, 0.0))        # eq. (22)
            loads.append(max(self.static[right] + f_r, 0.0))
        return (loads[0], loads[1], loads[2], loads[3])

    def reset(self) -> None:
        for f in self.rates:
            f.reset()
