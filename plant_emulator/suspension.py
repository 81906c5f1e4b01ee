"""Corner suspensions: sprung-body heave, pitch and roll, four unsprung masses on compliant tyres.

Coordinates (SI, ISO 8855, deviations from static equilibrium on a flat road): body heave z
(up) at the sprung CoG, pitch theta (nose down +), roll phi about the roll axis (right side
down +; phi is the body's roll relative to the road), wheel-centre heights z_i, FL FR RL RR.
Corner i sits at (x_i, y_i) from the whole vehicle's CoG; the sprung CoG at x_s (the unsprung
masses sit at the axles, so the sprung CoG is not the whole car's). Spring travel (compression
+) ``s_i = z_i - (z + y_i sin(phi) - (x_i - x_s) theta)``.

Forces (up on the body, down on the wheel), per corner and per axle (corners i, j):

    F_i = k s_i + c s_i' + k_bar (s_i - s_j) + c_bar (s_i' - s_j')   (spring, damper, bar)

The bar's k_bar and c_bar make each axle's roll stiffness and damping up to its share of
Table 1's K and C (config/vehicle.yaml): in pure roll ``s_r = -s_l = t phi / 2`` and
``K_axle = (k + 2 k_bar) t^2/2``, ``C_axle = (c + 2 c_bar) t^2/2``. K and C are therefore the
body's roll stiffness and damping relative to its wheels; the tyres add their own in series.

Tyre: ``Fz_i = max(0, k_t d_i + c_t d_i')`` with deflection ``d_i = d0_i - z_i``; at d_i <= 0
the wheel is off the ground and ``-d_i`` is its lift height (a state: the NHTSA tip-up
measure, 2 in of simultaneous lift of one side's wheels, reads it directly).

Paths that bypass the springs, as in the quasi-static model before (Milliken 1995, ch. 18):

* geometric (roll centre at h_rc of the axle): each wheel's link line runs from its contact
  patch through the roll centre, so the lateral force the links carry, ``F_l = Fy_i - m_u a_y``
  (the tyre's body-frame lateral force less the wheel's own inertia), has the vertical part
  ``F_l h_rc / y_i`` on the wheel (up) and its reaction on the body. Summed over an axle it
  moves ``F_axle h_rc / t`` from the inner to the outer wheel; the difference of the two
  wheels' parts jacks the body (up when the outer wheel carries more, h_rc > 0), and with one
  wheel off the ground the other carries all of it. The link forces pass through the roll
  axis: no roll moment on the body.
* unsprung inertia at wheel-centre height h_u: ``m_u a_y h_u / y_i`` on each wheel (the axle
  couple ``m_u,axle a_y h_u / t``), and ``sum(m_u) a_x h_u / (2L)`` per wheel between the axles.
* longitudinal: the links carry the body's longitudinal force ``F_x = m_s a_x + drag`` (drag
  acting at the sprung CoG) at the pitch centre height ``anti * h_s``, so the springs take
  ``(1 - anti)`` of the sprung transfer through pitch, the links the rest as vertical forces
  ``anti h_s F_x / (2L)`` per wheel. Whole-vehicle transfer: ``(m a_x h_cg + drag h_s) / L``
  with h_cg the whole car's CoG (``VehicleConfig.cg_height``).

Equations of motion (Segel 1956 roll about the roll axis, now with the corner forces):

    I_x phi''   = m_s h a_ra cos(phi) + m_s g h sin(phi) + sum(y_i F_i)
    m a_ra - m_s h cos(phi) phi'' = sum Fy            (a_ra: roll-axis lateral acceleration)
    m_s z''     = sum F_i + sum(jacking)
    I_y theta'' = -sum((x_i - x_s) (F_i + jacking_i)) - (1 - anti) h_s F_x
    m_u z_i''   = Fz_i - Fz0_i - F_i + geometric_i + unsprung_i + longitudinal_i

Semi-implicit (symplectic) Euler, velocities first, one force evaluation per step. The
stiffest mode is wheel hop, sqrt((k_t + k + 2 k_bar)/m_u) ~ 67 rad/s (10.7 Hz): at h = 1 ms
omega h ~ 0.07 and the damping c h / m_u ~ 0.07, far inside the method's stability limit (2).

The state lives in two arrays (``sprung``: the body's eight, ``corners``: five rows of four)
that :func:`update_loads` and :func:`step` advance in place: module functions over the
parameters (:class:`SuspensionParams`), so that the body's compiled step calls the same source
(``body.py``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fwid.config.kernels import kernel_part
from fwid.config.vehicle import GRAVITY, VehicleConfig
from fwid.plant_emulator.settings import PlantSettings
from fwid.plant_emulator.state import Param, Row, Scalar

Quad = tuple[float, float, float, float]   # one value per corner, FL FR RL RR
Pair = tuple[float, float]                 # front, rear

# The body's states (``sprung``) ...
ROLL, ROLL_RATE, ROLL_ACCEL, HEAVE, HEAVE_RATE, HEAVE_ACCEL, PITCH, PITCH_RATE = range(8)
# ... and the corners' rows (``corners``), each FL FR RL RR.
WHEEL_Z, WHEEL_VZ, TRAVEL, LOAD, LIFT = range(5)


def load_transfer_ratio(loads: tuple[float, ...] | list[float] | np.ndarray) -> float:
    """LTR = (right - left)/(total): +1 when the left wheels carry nothing (sign of roll)."""
    total = loads[0] + loads[1] + loads[2] + loads[3]
    if total <= 0.0:
        return 0.0
    return float((loads[1] + loads[3] - loads[0] - loads[2]) / total)


def bar_rate(axle_rate: float, corner_rate: float, track: float) -> float:
    """k_bar (or c_bar) so that corners and bar give the axle's roll rate: (k + 2 k_bar) t^2/2."""
    return 0.5 * (2.0 * axle_rate / (track * track) - corner_rate)


class SuspensionParams(NamedTuple):
    mass: float              # m, the whole vehicle
    sprung_mass: float       # m_s
    roll_lever: float        # h, sprung CoG above the roll axis
    sprung_cg_height: float  # h_s
    roll_inertia: float
    pitch_inertia: float
    wheel_centre: float      # h_u
    corner_y: Quad
    arm_x: Quad              # x_i - x_s
    unsprung: Quad
    spring: Pair             # k
    damper: Pair             # c
    bar: Pair                # k_bar
    bar_damping: Pair        # c_bar
    tyre_stiffness: float    # k_t
    tyre_damping: float      # c_t
    link_lever: Quad         # h_rc / y_i
    unsprung_lever: Quad     # m_u h_u / y_i
    anti: float
    unsprung_total: float
    half_per_length: float   # 1 / (2 L)
    static_loads: Quad
    static_deflection: Quad


class Suspension:
    """Vertical and roll states of the body and the four wheels."""

    roll = Scalar("sprung", ROLL)   # rad, right side down +
    roll_rate = Scalar("sprung", ROLL_RATE)
    roll_accel = Scalar("sprung", ROLL_ACCEL)
    heave = Scalar("sprung", HEAVE)   # m, up
    heave_rate = Scalar("sprung", HEAVE_RATE)
    heave_accel = Scalar("sprung", HEAVE_ACCEL)
    pitch = Scalar("sprung", PITCH)   # rad, nose down +
    pitch_rate = Scalar("sprung", PITCH_RATE)
    wheel_z = Row("corners", WHEEL_Z)
    wheel_vz = Row("corners", WHEEL_VZ)
    travel = Row("corners", TRAVEL)   # spring compression, m
    loads = Row("corners", LOAD)   # tyre loads, N
    mass = Param[float]("params.mass")
    sprung_mass = Param[float]("params.sprung_mass")
    roll_lever = Param[float]("params.roll_lever")
    static_loads = Param[Quad]("params.static_loads")
    lift_heights = Row("corners", LIFT)   # m, each tyre's height above the road

    def __init__(self, vehicle: VehicleConfig, settings: PlantSettings) -> None:
        b, s, mm = vehicle.body, vehicle.suspension, settings.mismatch
        mass = b.mass * mm.mass_scale
        unsprung = (s.unsprung_mass_front, s.unsprung_mass_front, s.unsprung_mass_rear,
                    s.unsprung_mass_rear)
        sprung_mass = mass - sum(unsprung)
        wheel_centre = vehicle.tyre.effective_radius
        lf, lr, tf, tr = b.cg_to_front_axle, b.cg_to_rear_axle, b.track_front, b.track_rear
        wheelbase = lf + lr
        corner_x = (lf, lf, -lr, -lr)
        corner_y = (0.5 * tf, -0.5 * tf, 0.5 * tr, -0.5 * tr)
        # The sprung CoG where the whole car's stays at l_f behind the front axle.
        sprung_x = (lr * (unsprung[2] + unsprung[3]) - lf * (unsprung[0] + unsprung[1])) / (
            sprung_mass
        )
        share = s.roll_stiffness_share_front
        rc = (b.roll_centre_height_front, b.roll_centre_height_rear)
        weight = mass * GRAVITY
        front, rear = 0.5 * weight * lr / wheelbase, 0.5 * weight * lf / wheelbase
        static_loads = (front, front, rear, rear)
        self.params = SuspensionParams(
            mass=mass,
            sprung_mass=sprung_mass,
            roll_lever=b.cg_above_roll_axis + mm.cg_height_offset,
            sprung_cg_height=b.cg_height + mm.cg_height_offset,
            roll_inertia=b.roll_inertia * mm.mass_scale,
            pitch_inertia=s.pitch_inertia * mm.mass_scale,
            wheel_centre=wheel_centre,
            corner_y=corner_y,
            arm_x=_quad(x - sprung_x for x in corner_x),
            unsprung=unsprung,
            spring=(s.spring_rate_front, s.spring_rate_rear),
            damper=(s.heave_damping_front, s.heave_damping_rear),
            bar=(bar_rate(share * s.roll_stiffness, s.spring_rate_front, tf),
                 bar_rate((1.0 - share) * s.roll_stiffness, s.spring_rate_rear, tr)),
            # Chosen: the axles share C like K (Table 1 gives only the total).
            bar_damping=(bar_rate(share * s.roll_damping, s.heave_damping_front, tf),
                         bar_rate((1.0 - share) * s.roll_damping, s.heave_damping_rear, tr)),
            tyre_stiffness=s.tyre_vertical_stiffness,
            tyre_damping=s.tyre_vertical_damping,
            link_lever=_quad(rc[i // 2] / corner_y[i] for i in range(4)),
            unsprung_lever=_quad(unsprung[i] * wheel_centre / corner_y[i] for i in range(4)),
            anti=s.anti_squat_dive,
            unsprung_total=sum(unsprung),
            half_per_length=0.5 / wheelbase,
            static_loads=static_loads,
            static_deflection=_quad(f / s.tyre_vertical_stiffness for f in static_loads),
        )
        self.sprung = np.zeros(8)
        self.corners = np.zeros((5, 4))
        self.reset()

    def reset(self) -> None:
        """Static equilibrium on a flat road."""
        self.sprung[:] = 0.0
        self.corners[:] = 0.0
        self.corners[LOAD] = self.static_loads

    def update_loads(self) -> np.ndarray:
        """:func:`update_loads` on this suspension's state; the loads."""
        update_loads(self.params, self.corners)
        return self.loads

    def step(self, h: float, fy_body: list[float], sum_fx: float,
             drag: float) -> tuple[float, float]:
        """:func:`step` on this suspension's state (the body's kernel calls the function)."""
        return step(self.params, self.sprung, self.corners, h, *fy_body, sum_fx, drag)


def _quad(values: object) -> Quad:
    a, b, c, d = (float(v) for v in values)   # type: ignore[attr-defined]
    return a, b, c, d


@kernel_part
def update_loads(p: SuspensionParams, corners: np.ndarray) -> None:
    """Tyre loads from the wheels' heights and rates (never negative), and each tyre's height
    above the road (``corners[LIFT]``, m, 0 while it touches)."""
    kt, ct = p.tyre_stiffness, p.tyre_damping
    z, vz, loads, lift = corners[WHEEL_Z], corners[WHEEL_VZ], corners[LOAD], corners[LIFT]
    for i in range(4):
        deflection = p.static_deflection[i] - z[i]
        if deflection > 0.0:
            loads[i] = max(0.0, kt * deflection - ct * vz[i])
            lift[i] = 0.0
        else:
            loads[i] = 0.0
            lift[i] = -deflection


@kernel_part
def step(p: SuspensionParams, sprung: np.ndarray, corners: np.ndarray, h: float,
         fy0: float, fy1: float, fy2: float, fy3: float, sum_fx: float,
         drag: float) -> tuple[float, float]:
    """Advance ``h`` s; ``fy0..fy3``: the tyres' lateral forces in body axes (N), ``sum_fx``
    the tyres' longitudinal sum, ``drag`` the aerodynamic drag (N). Returns the roll-axis
    lateral and the longitudinal acceleration (m/s^2). Unrolled over the corners: this
    runs 1000 times per simulated second."""
    phi, dphi = sprung[ROLL], sprung[ROLL_RATE]
    sin_p, cos_p = math.sin(phi), math.cos(phi)
    z, vz, th, vth = sprung[HEAVE], sprung[HEAVE_RATE], sprung[PITCH], sprung[PITCH_RATE]
    wz, wv, travel = corners[WHEEL_Z], corners[WHEEL_VZ], corners[TRAVEL]
    y0, y1, y2, y3 = p.corner_y
    a0, a1, a2, a3 = p.arm_x
    droll = cos_p * dphi
    # Spring travel (compression +) and its rate, FL FR RL RR.
    s0 = wz[0] - z - y0 * sin_p + a0 * th
    s1 = wz[1] - z - y1 * sin_p + a1 * th
    s2 = wz[2] - z - y2 * sin_p + a2 * th
    s3 = wz[3] - z - y3 * sin_p + a3 * th
    v0 = wv[0] - vz - y0 * droll + a0 * vth
    v1 = wv[1] - vz - y1 * droll + a1 * vth
    v2 = wv[2] - vz - y2 * droll + a2 * vth
    v3 = wv[3] - vz - y3 * droll + a3 * vth
    travel[0], travel[1], travel[2], travel[3] = s0, s1, s2, s3
    kf, kr = p.spring
    cf, cr = p.damper
    bar_f = p.bar[0] * (s0 - s1) + p.bar_damping[0] * (v0 - v1)
    bar_r = p.bar[1] * (s2 - s3) + p.bar_damping[1] * (v2 - v3)
    f0 = kf * s0 + cf * v0 + bar_f
    f1 = kf * s1 + cf * v1 - bar_f
    f2 = kr * s2 + cr * v2 + bar_r
    f3 = kr * s3 + cr * v3 - bar_r
    m, ms, lever = p.mass, p.sprung_mass, p.roll_lever
    coupling = ms * lever * cos_p
    roll_accel = (coupling * (fy0 + fy1 + fy2 + fy3) / m + ms * GRAVITY * lever * sin_p
                  + y0 * f0 + y1 * f1 + y2 * f2 + y3 * f3) / (
        p.roll_inertia - coupling * coupling / m
    )
    lat = (fy0 + fy1 + fy2 + fy3 + coupling * roll_accel) / m
    long_accel = (sum_fx - drag) / m
    body_fx = ms * long_accel + drag  # the links' longitudinal force on the body
    long_wheel = (p.anti * p.sprung_cg_height * body_fx
                  + p.unsprung_total * long_accel * p.wheel_centre) * p.half_per_length
    # Link (roll-centre) forces, up on the wheel and down on the body; unsprung inertia.
    m0, m1, m2, m3 = p.unsprung
    l0, l1, l2, l3 = p.link_lever
    j0, j1, j2, j3 = (fy0 - m0 * lat) * l0, (fy1 - m1 * lat) * l1, (fy2 - m2 * lat) * l2, \
        (fy3 - m3 * lat) * l3
    u0, u1, u2, u3 = p.unsprung_lever
    loads = corners[LOAD]
    g0, g1, g2, g3 = p.static_loads
    wv[0] += h * (loads[0] - g0 - f0 + j0 + u0 * lat + long_wheel) / m0
    wv[1] += h * (loads[1] - g1 - f1 + j1 + u1 * lat + long_wheel) / m1
    wv[2] += h * (loads[2] - g2 - f2 + j2 + u2 * lat - long_wheel) / m2
    wv[3] += h * (loads[3] - g3 - f3 + j3 + u3 * lat - long_wheel) / m3
    wz[0] += h * wv[0]
    wz[1] += h * wv[1]
    wz[2] += h * wv[2]
    wz[3] += h * wv[3]
    pitch_moment = -(1.0 - p.anti) * p.sprung_cg_height * body_fx - (
        a0 * (f0 - j0) + a1 * (f1 - j1) + a2 * (f2 - j2) + a3 * (f3 - j3)
    )
    heave_accel = (f0 + f1 + f2 + f3 - j0 - j1 - j2 - j3) / ms
    sprung[ROLL_ACCEL] = roll_accel
    sprung[HEAVE_ACCEL] = heave_accel
    sprung[ROLL_RATE] = dphi + h * roll_accel
    sprung[HEAVE_RATE] = vz + h * heave_accel
    sprung[PITCH_RATE] = vth + h * pitch_moment / p.pitch_inertia
    sprung[ROLL] = phi + h * sprung[ROLL_RATE]
    sprung[HEAVE] = z + h * sprung[HEAVE_RATE]
    sprung[PITCH] = th + h * sprung[PITCH_RATE]
    return lat, long_accel
