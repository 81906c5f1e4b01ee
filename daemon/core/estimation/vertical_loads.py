"""Vertical wheel loads from the suspension displacement sensors, eq. (21)-(22).

Per axle, the corner force is the wheel-rate spring plus the anti-roll bar coupling
K_arb (S_l - S_r), the damper on the displacement rate and the bar's damping C_arb (S_l' - S_r')
(eq. 21; bar rates such that springs and bar make each axle's share of Table 1's K and C); the
tyre carries that change plus the parts that bypass the springs, so F_z = F_z0 + that change
(eq. 22 with its typo read as PAPER-NOTES says). Displacements are zero at the static design
load. The bypass (the "dF_z/dF_y F_y" and "dF_z/dF_x F_x" K&C terms of eq. 21), per wheel i at
lateral position y_i (left +):

* the links: the lateral force they carry, F_l = F_y,i - m_u a_y (the tyre's lateral force in
  body axes less the wheel's own inertia), has the vertical part F_l h_rc / y_i on the wheel
  through the axle's roll centre. Summed over an axle it moves F_axle h_rc / t to the outer
  wheel; the two wheels' difference jacks the body up, which the springs read as extension
  although the tyres carry it (missing it read the loads ~250 N low in a fishhook). Without
  the tyres' forces (first tick, standstill) F_l is the axle's sprung share of m a_y, halved;
* the unsprung masses' inertia at wheel-centre height h_u: m_u a_y h_u / y_i;
* the anti-dive/squat share of the longitudinal transfer.
"""

from __future__ import annotations

from fwid.config.vehicle import VehicleConfig
from fwid.daemon.core.estimation.filters import FilteredDerivative
from fwid.daemon.core.measurements import Quad
from fwid.daemon.core.vehicle_model import VehicleModel

# A wheel whose estimated load is below this share of its static load may be off the road (the
# estimate's error is ~100 N RMS, 2 % of a static load): its tyre and its speed no longer tell
# the body's roll or speed.
LIFT_LOAD_SHARE = 0.1


def on_the_road(loads: Quad, static_loads: Quad) -> tuple[bool, bool, bool, bool]:
    """Per wheel: its estimated load says it surely touches the road."""
    s = LIFT_LOAD_SHARE
    return (loads[0] >= s * static_loads[0], loads[1] >= s * static_loads[1],
            loads[2] >= s * static_loads[2], loads[3] >= s * static_loads[3])


def anti_roll_bar_rate(axle_roll_stiffness: float, spring_rate: float, track: float) -> float:
    """Bar rate K_arb (N/m of S_l - S_r) so that springs + bar give the axle's roll stiffness.

    In pure roll S_r = -S_l = t phi / 2, the axle moment is (k_s + 2 K_arb) t^2 phi / 2. The
    same holds for damping: C_arb (N s/m of S_l' - S_r') from the axle's roll damping and the
    corner dampers' rate.
    """
    return max(0.0, 0.5 * (2.0 * axle_roll_stiffness / (track * track) - spring_rate))


def bar_rates(vehicle: VehicleConfig, roll_rate: float, front_corner: float,
              rear_corner: float) -> tuple[float, float]:
    """(front, rear) ``anti_roll_bar_rate`` for Table 1's total ``roll_rate`` (K or C) shared
    between the axles as the roll stiffness is, over the corners' own rates."""
    share, body = vehicle.suspension.roll_stiffness_share_front, vehicle.body
    return (anti_roll_bar_rate(share * roll_rate, front_corner, body.track_front),
            anti_roll_bar_rate((1.0 - share) * roll_rate, rear_corner, body.track_rear))


class VerticalLoadEstimator:
    def __init__(self, vehicle: VehicleConfig, model: VehicleModel, rate_filter_time: float):
        susp, body = vehicle.suspension, vehicle.body
        self.spring = (susp.spring_rate_front, susp.spring_rate_rear)
        self.bar = bar_rates(vehicle, susp.roll_stiffness, *self.spring)
        self.damping = (susp.heave_damping_front, susp.heave_damping_rear)
        self.bar_damping = bar_rates(vehicle, susp.roll_damping, *self.damping)
        p = model.params
        self.unsprung = (susp.unsprung_mass_front,) * 2 + (susp.unsprung_mass_rear,) * 2
        roll_centre = (body.roll_centre_height_front,) * 2 + (body.roll_centre_height_rear,) * 2
        self.link_lever = tuple(roll_centre[i] / p.pos_y[i] for i in range(4))   # h_rc / y_i
        self.unsprung_lever = tuple(self.unsprung[i] * vehicle.tyre.effective_radius
                                    / p.pos_y[i] for i in range(4))              # m_u h_u / y_i
        # F_l per unit a_y when the tyres' forces are not known: half the axle's sprung share.
        sprung = p.roll_mass
        self.sprung_share = (0.5 * sprung * body.cg_to_rear_axle / body.wheelbase,) * 2 + (
            0.5 * sprung * body.cg_to_front_axle / body.wheelbase,) * 2
        self.anti_pitch = susp.anti_squat_dive * 0.5 * model.params.pitch_transfer
        self.static = model.params.static_loads
        self.rates = [FilteredDerivative(rate_filter_time) for _ in range(4)]

    def update(self, displacement: Quad, ay: float, ax: float, sample_time: float,
               lateral_forces: Quad | None = None) -> Quad:
        """Loads FL FR RL RR from displacements (compression +) taken at ``sample_time``,
        kinematic a_y and a_x, and the tyres' lateral forces in body axes (N; the last tick's
        estimate, None where there is none)."""
        rate = [self.rates[i].update(displacement[i], sample_time) for i in range(4)]
        bypass = [0.0] * 4                                          # dFz/dFy * Fy term, eq. (21)
        for i in range(4):
            link = (self.sprung_share[i] * ay if lateral_forces is None
                    else lateral_forces[i] - self.unsprung[i] * ay)
            bypass[i] = link * self.link_lever[i] + self.unsprung_lever[i] * ay
        loads = []
        for axle in (0, 1):
            left, right = 2 * axle, 2 * axle + 1
            k_s, k_b, c_s = self.spring[axle], self.bar[axle], self.damping[axle]
            s_l, s_r = displacement[left], displacement[right]
            bar = k_b * (s_l - s_r) + self.bar_damping[axle] * (rate[left] - rate[right])
            pitch = self.anti_pitch * ax * (-1.0 if axle == 0 else 1.0)   # dFz/dFx * Fx term
            f_l = k_s * s_l + c_s * rate[left] + bar - bypass[left] + pitch
            f_r = k_s * s_r + c_s * rate[right] - bar - bypass[right] + pitch
            loads.append(max(self.static[left] + f_l, 0.0))        # eq. (22)
            loads.append(max(self.static[right] + f_r, 0.0))
        return (loads[0], loads[1], loads[2], loads[3])

    def reset(self) -> None:
        for f in self.rates:
            f.reset()
