"""Vehicle dynamics: planar motion, the corner suspensions (``suspension.py``), four wheel spins.

Equations (SI, ISO 8855 axes, roll positive = right side down), for total mass m:

    m (vx' - vy r)              = sum Fx_body - F_drag
    m a_ra - m_s h cos(phi) phi'' = sum Fy_body   (a_ra = vy' + vx r, roll-axis lateral acc.)
    I_z r'     = sum (x_i Fy_i - y_i Fx_i)                 (two-track yaw, PAPER-NOTES eq. 3)
    I_w w_i'   = T_i - Fx_i R_e - f_r Fz_i R_e             (wheel spin, eq. 20 read forward)

with roll, heave, pitch and the four unsprung masses on compliant tyres in ``suspension.py``;
the tyre loads Fz_i are the tyres' vertical forces (a wheel off the ground has none).
Tyres: MF 5.2 (``tyre.py``), the left ones mounted as mirror images of the right ones.

Tyre slips follow first-order relaxation (Pacejka 2006 sec. 7.2.1), which keeps them defined at
standstill: ``sigma_x kappa' + |Vcx| kappa = w R_e - Vcx``, ``sigma_y t' + |Vcx| t = Vcy``
(t = tan alpha); below ``low_speed_tyre.fade_speed`` a slip-velocity damping force is added,
limited to what friction leaves (ellipse of the MF peaks D_x, D_y at that load and mu).
Method: semi-implicit (symplectic) Euler — forces from the state at the start of the step,
velocities updated first, positions with the new velocities — with the two slip equations
solved by implicit Euler (unconditionally stable as |Vcx| h / sigma grows). One
force evaluation per step keeps the plant fast; at h = 1 ms the stiffest explicit modes (wheel
spin against the relaxed tyre spring, 30-45 Hz; wheel hop, 11 Hz) have omega*h <= 0.3, well
inside stability. Aligning moments and camber are neglected; both front wheels steer by the
same angle.
"""

from __future__ import annotations

import math

from fwid.config.vehicle import VehicleConfig
from fwid.plant_emulator.settings import PlantSettings
from fwid.plant_emulator.suspension import Suspension, load_transfer_ratio
from fwid.plant_emulator.tyre import MagicFormulaTyre


class Body:
    """The vehicle's mechanical state and its one-step integrator."""

    def __init__(self, vehicle: VehicleConfig, settings: PlantSettings) -> None:
        b, mm = vehicle.body, settings.mismatch
        self.suspension = Suspension(vehicle, settings)
        self.mass = self.suspension.mass
        self.sprung_mass = self.suspension.sprung_mass
        self.roll_lever = self.suspension.roll_lever  # h
        self.yaw_inertia = b.yaw_inertia * mm.mass_scale
        self.wheel_inertia = vehicle.motor.wheel_spin_inertia
        self.radius = vehicle.tyre.effective_radius
        self.rolling_resistance = vehicle.tyre.rolling_resistance
        self.drag_coefficient = 0.5 * vehicle.driveline.air_density * vehicle.driveline.drag_area
        self.sigma_x = vehicle.tyre.relaxation_length_x
        self.sigma_y = vehicle.tyre.relaxation_length_y
        self.mu = vehicle.road_friction * mm.friction_scale
        self.tyre = MagicFormulaTyre(
            vehicle.tyre, mm.tyre_cornering_stiffness_scale, mm.tyre_longitudinal_stiffness_scale
        )
        low = settings.low_speed_tyre
        self.fade_speed = low.fade_speed
        self.damping_x = low.longitudinal_damping / vehicle.tyre.fnomin  # per newton of load
        self.damping_y = low.lateral_damping / vehicle.tyre.fnomin
        tf, tr = 0.5 * b.track_front, 0.5 * b.track_rear
        lf, lr = b.cg_to_front_axle, b.cg_to_rear_axle
        self.wheel_x = (lf, lf, -lr, -lr)
        self.wheel_y = (tf, -tf, tr, -tr)
        self.left = (True, False, True, False)  # mirror-image tyres (tyre.py)
        self.rollover_tilt = settings.rollover_tilt
        self.reset(0.0)

    def reset(self, speed: float) -> None:
        """Straight, level, steady state at ``speed`` (m/s) at the origin, heading +x."""
        self.x = self.y = self.yaw = 0.0
        self.vx, self.vy, self.yaw_rate = speed, 0.0, 0.0
        self.omega = [speed / self.radius] * 4
        self.kappa = [0.0] * 4
        self.tan_alpha = [0.0] * 4
        self.fx_ground = 0.0  # sum of tyre forces along body x, previous step
        self.lat_accel = 0.0  # a_ra, previous step
        self.long_accel = 0.0
        self.wheel_fx = [0.0] * 4  # wheel-frame tyre forces
        self.wheel_fy = [0.0] * 4
        self.suspension.reset()

    @property
    def loads(self) -> list[float]:
        """Tyre vertical loads FL FR RL RR (N), as used in the last step."""
        return self.suspension.loads

    @property
    def roll(self) -> float:
        """Roll of the body relative to the road (rad): suspension plus tyre compliance."""
        return self.suspension.roll

    @property
    def roll_rate(self) -> float:
        return self.suspension.roll_rate

    @property
    def body_roll(self) -> float:
        """Roll of the body relative to the road (the truth frame's TRUE_ROLL)."""
        return self.suspension.roll

    @property
    def load_transfer_ratio(self) -> float:
        return load_transfer_ratio(self.suspension.loads)

    @property
    def rolled_over(self) -> bool:
        return abs(self.suspension.roll) >= self.rollover_tilt

    def step(self, h: float, steer: float, torques: list[float]) -> None:
        """Advance ``h`` seconds with road-wheel angle ``steer`` (rad) and motor torques (N m)."""
        loads = self.suspension.update_loads()
        vx, vy, r = self.vx, self.vy, self.yaw_rate
        cos_d, sin_d = math.cos(steer), math.sin(steer)
        tyre, mu, radius = self.tyre, self.mu, self.radius
        fade = self.fade_speed
        sum_fx = yaw_moment = 0.0
        fy_body = [0.0] * 4
        omega = self.omega
        wheel_x, wheel_y, left = self.wheel_x, self.wheel_y, self.left
        for i in range(4):
            fz = loads[i]
            vxw = vx - r * wheel_y[i]
            vyw = vy + r * wheel_x[i]
            if i < 2:
                vcx = vxw * cos_d + vyw * sin_d
                vcy = -vxw * sin_d + vyw * cos_d
            else:
                vcx, vcy = vxw, vyw
            if left[i]:
                fx, fy = tyre.mirrored_forces(self.kappa[i], self.tan_alpha[i], fz, mu)
            else:
                fx, fy = tyre.forces(self.kappa[i], self.tan_alpha[i], fz, mu)
            speed = abs(vcx)
            if speed < fade and fz > 0.0:  # low-speed damping of the relaxed slips
                weight = 0.5 * (1.0 + math.cos(math.pi * speed / fade)) * fz
                fx, fy = _add_within_friction(
                    fx, fy, self.damping_x * weight * (omega[i] * radius - vcx),
                    -self.damping_y * weight * vcy, *tyre.friction_limits(fz, mu),
                )
            self.wheel_fx[i], self.wheel_fy[i] = fx, fy
            # Rolling-resistance moment, smoothed through standstill over 5 cm/s of rim speed.
            rim = omega[i] * radius
            resist = self.rolling_resistance * fz * radius * max(-1.0, min(1.0, rim / 0.05))
            omega[i] += h * (torques[i] - fx * radius - resist) / self.wheel_inertia
            if i < 2:
                fx, fy = fx * cos_d - fy * sin_d, fx * sin_d + fy * cos_d
            sum_fx += fx
            fy_body[i] = fy
            yaw_moment += wheel_x[i] * fy - wheel_y[i] * fx
        drag = self.drag_coefficient * vx * abs(vx)
        lat_accel, long_accel = self.suspension.step(h, fy_body, sum_fx, drag)
        self.fx_ground, self.lat_accel, self.long_accel = sum_fx, lat_accel, long_accel
        # Velocities first (symplectic Euler) ...
        self.vx = vx + h * (long_accel + vy * r)
        self.vy = vy + h * (lat_accel - vx * r)
        self.yaw_rate = r + h * yaw_moment / self.yaw_inertia
        # ... then positions with the new velocities.
        self.yaw += h * self.yaw_rate
        cos_y, sin_y = math.cos(self.yaw), math.sin(self.yaw)
        self.x += h * (self.vx * cos_y - self.vy * sin_y)
        self.y += h * (self.vx * sin_y + self.vy * cos_y)
        self._relax_slips(h, steer)

    def _relax_slips(self, h: float, steer: float) -> None:
        """Implicit-Euler update of the relaxed slips with the new velocities."""
        vx, vy, r = self.vx, self.vy, self.yaw_rate
        cos_d, sin_d = math.cos(steer), math.sin(steer)
        gx, gy = h / self.sigma_x, h / self.sigma_y
        radius = self.radius
        for i in range(4):
            vxw = vx - r * self.wheel_y[i]
            vyw = vy + r * self.wheel_x[i]
            if i < 2:
                vcx = vxw * cos_d + vyw * sin_d
                vcy = -vxw * sin_d + vyw * cos_d
            else:
                vcx, vcy = vxw, vyw
            speed = abs(vcx)
            slip_speed = self.omega[i] * radius - vcx
            self.kappa[i] = (self.kappa[i] + gx * slip_speed) / (1.0 + gx * speed)
            self.tan_alpha[i] = (self.tan_alpha[i] + gy * vcy) / (1.0 + gy * speed)


def _add_within_friction(
    fx: float, fy: float, dx: float, dy: float, cap_x: float, cap_y: float
) -> tuple[float, float]:
    """``(fx, fy) + s (dx, dy)`` with the largest ``s`` in [0, 1] that keeps the sum inside the
    friction ellipse ``(Fx/cap_x)^2 + (Fy/cap_y)^2 <= 1``.

    The low-speed damping (settings.LowSpeedTyre) is a force of the contact patch, so friction
    limits it like any other: proportional to the slip velocity, it would otherwise reach
    several times mu Fz when a spun-out car slides sideways with its forward speed gone. A tyre
    whose Magic Formula force is already at the ellipse is sliding and gets no damping.
    """
    if cap_x <= 0.0 or cap_y <= 0.0:
        return fx, fy
    ux, uy, vx, vy = fx / cap_x, fy / cap_y, dx / cap_x, dy / cap_y
    c = ux * ux + uy * uy - 1.0
    if c >= 0.0:
        return fx, fy
    a = vx * vx + vy * vy
    b = 2.0 * (ux * vx + uy * vy)
    if a + b + c <= 0.0:  # the whole damping force fits
        return fx + dx, fy + dy
    s = (-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)
    return fx + s * dx, fy + s * dy
