"""Vertical wheel loads: static + longitudinal + lateral (elastic, geometric, unsprung) transfer.

Quasi-static corner loads from the body state (Milliken & Milliken 1995, ch. 18; Gillespie
1992, ch. 6). Per axle, the lateral transfer T (N, added to the right wheel, taken from the
left; roll positive = right side down, ISO 8855) is

    T_axle * t_axle = K_axle*phi + C_axle*phi_dot     (elastic: springs, bars, dampers)
                    + m_s*(b/L)*a_y*h_rc_axle           (geometric: through the roll centre)
                    + m_u_axle*a_y*h_u                  (unsprung masses at wheel-centre height)

Loads never go negative. When an axle's inner wheel reaches zero load, the torsionally rigid
body passes the rest of that axle's roll moment to the other axle; when both inner wheels are
at zero, the remaining overturning moment tilts the whole vehicle about the outer contact line
(two-wheel lift). The tilt is a rigid-body DOF integrated by the plant:
``I_o * tilt_acc = M_excess + m g h_cg sin(tilt)``, with ``M_excess`` the moment the inner
wheels would have had to pull down (the gravity lever shrinks as the CoG rises over the outer
wheels). Inner wheels lift by ``track * sin(tilt)``; NHTSA counts a tip-up at 2 in (50.8 mm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fwid.config.vehicle import GRAVITY


@dataclass(frozen=True)
class LoadModel:
    """Mass and geometry behind the load transfer, with the plant's mismatch applied."""

    mass: float
    sprung_mass: float
    unsprung_mass_front: float  # per axle (two corners)
    unsprung_mass_rear: float
    cg_height: float  # above ground
    cg_to_front_axle: float
    cg_to_rear_axle: float
    track_front: float
    track_rear: float
    roll_centre_height_front: float
    roll_centre_height_rear: float
    unsprung_cg_height: float
    roll_stiffness_front: float
    roll_stiffness_rear: float
    roll_damping_front: float
    roll_damping_rear: float
    tilt_inertia: float  # about the outer contact line

    @property
    def wheelbase(self) -> float:
        return self.cg_to_front_axle + self.cg_to_rear_axle

    def static_loads(self) -> tuple[float, float, float, float]:
        weight = self.mass * GRAVITY
        front = weight * self.cg_to_rear_axle / self.wheelbase / 2.0
        rear = weight * self.cg_to_front_axle / self.wheelbase / 2.0
        return front, front, rear, rear

    def axle_lateral_moments(
        self, roll: float, roll_rate: float, lat_accel: float
    ) -> tuple[float, float]:
        """Roll moments (N m) each axle's wheels react: elastic + geometric + unsprung."""
        share_front = self.cg_to_rear_axle / self.wheelbase
        sprung_force = self.sprung_mass * lat_accel
        front = (
            self.roll_stiffness_front * roll
            + self.roll_damping_front * roll_rate
            + sprung_force * share_front * self.roll_centre_height_front
            + self.unsprung_mass_front * lat_accel * self.unsprung_cg_height
        )
        rear = (
            self.roll_stiffness_rear * roll
            + self.roll_damping_rear * roll_rate
            + sprung_force * (1.0 - share_front) * self.roll_centre_height_rear
            + self.unsprung_mass_rear * lat_accel * self.unsprung_cg_height
        )
        return front, rear

    def wheel_loads(
        self,
        roll: float,
        roll_rate: float,
        lat_accel: float,
        ground_force_x: float,
        tilt: float,
    ) -> tuple[tuple[float, float, float, float], float]:
        """Corner loads FL, FR, RL, RR (N, never negative) and the excess overturning moment.

        ``ground_force_x`` is the sum of tyre forces along the body x axis (its moment about
        the CoG moves load between axles); ``tilt`` the current two-wheel-lift angle (signed
        like roll). The excess moment (N m, signed like roll) is what the inner wheels cannot
        react; it drives the tilt DOF, and is zero while all four wheels can carry it.
        """
        front_static, _, rear_static, _ = self.static_loads()
        long_transfer = ground_force_x * self.cg_height / self.wheelbase / 2.0  # per wheel
        base_front = max(front_static - long_transfer, 0.0)
        base_rear = max(rear_static + long_transfer, 0.0)
        m_front, m_rear = self.axle_lateral_moments(roll, roll_rate, lat_accel)
        # Capacity of each axle's inner wheel: its base load times the track.
        cap_front = base_front * self.track_front
        cap_rear = base_rear * self.track_rear
        total = m_front + m_rear
        # Tilted: the gravity lever about the outer contact line shrinks as the CoG rises.
        total += math.copysign(self.mass * GRAVITY * self.cg_height * math.sin(abs(tilt)), tilt)
        excess = 0.0
        if abs(total) >= cap_front + cap_rear or tilt != 0.0:
            side = tilt if tilt != 0.0 else total  # a tilted vehicle stands on its outer side
            excess = total - math.copysign(cap_front + cap_rear, side)
            m_front = math.copysign(cap_front, side)
            m_rear = math.copysign(cap_rear, side)
        elif abs(m_front) > cap_front:
            m_rear += m_front - math.copysign(cap_front, m_front)
            m_front = math.copysign(cap_front, m_front)
        elif abs(m_rear) > cap_rear:
            m_front += m_rear - math.copysign(cap_rear, m_rear)
            m_rear = math.copysign(cap_rear, m_rear)
        t_front = m_front / self.track_front
        t_rear = m_rear / self.track_rear
        loads = (
            max(base_front - t_front, 0.0),
            max(base_front + t_front, 0.0),
            max(base_rear - t_rear, 0.0),
            max(base_rear + t_rear, 0.0),
        )
        return loads, excess


def load_transfer_ratio(loads: tuple[float, float, float, float]) -> float:
    """LTR = (right - left)/(total): +1 when the left wheels carry nothing (sign of roll)."""
    total = loads[0] + loads[1] + loads[2] + loads[3]
    if total <= 0.0:
        return 0.0
    return (loads[1] + loads[3] - loads[0] - loads[2]) / total
