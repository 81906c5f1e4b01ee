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

One step is :func:`step` over the parameters (:class:`BodyParams`) and the state arrays of the
body and its suspension, in place: plain Python, the reference, or the same source compiled by
Numba (``kernel:`` in config/plant.yaml, ``fwid.config.kernels``), bit for bit.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fwid.config.kernels import Kernel, entry_point, kernel_part, select
from fwid.config.vehicle import VehicleConfig
from fwid.plant_emulator import suspension
from fwid.plant_emulator.settings import PlantSettings
from fwid.plant_emulator.state import Param, Row, Scalar
from fwid.plant_emulator.suspension import Quad, Suspension, SuspensionParams, load_transfer_ratio
from fwid.plant_emulator.tyre import TyreParams, friction_limits, mirrored_forces, tyre_params
from fwid.plant_emulator.tyre import combined_forces as right_forces

# The planar motion (``motion``) ...
X, Y, YAW, VX, VY, YAW_RATE, FX_GROUND, LAT_ACCEL, LONG_ACCEL = range(9)
# ... and the wheels' rows (``wheels``), each FL FR RL RR (FL and RL are the mirrored tyres).
OMEGA, KAPPA, TAN_ALPHA, WHEEL_FX, WHEEL_FY = range(5)


class BodyParams(NamedTuple):
    tyre: TyreParams
    suspension: SuspensionParams
    mu: float
    radius: float              # R_e
    wheel_inertia: float
    rolling_resistance: float  # f_r
    drag_coefficient: float    # rho C_d A / 2
    yaw_inertia: float
    sigma_x: float             # relaxation lengths
    sigma_y: float
    fade_speed: float          # low-speed damping below this |Vcx|
    damping_x: float           # per newton of load
    damping_y: float
    wheel_x: Quad
    wheel_y: Quad


class Body:
    """The vehicle's mechanical state and its one-step integrator."""

    x = Scalar("motion", X)   # m, CoG in the ground frame
    y = Scalar("motion", Y)
    yaw = Scalar("motion", YAW)
    vx = Scalar("motion", VX)   # m/s, body axes
    vy = Scalar("motion", VY)
    yaw_rate = Scalar("motion", YAW_RATE)
    fx_ground = Scalar("motion", FX_GROUND)  # sum of tyre forces along body x, previous step
    lat_accel = Scalar("motion", LAT_ACCEL)  # a_ra, previous step
    long_accel = Scalar("motion", LONG_ACCEL)
    omega = Row("wheels", OMEGA)   # rad/s, wheel spin
    kappa = Row("wheels", KAPPA)   # relaxed slips
    tan_alpha = Row("wheels", TAN_ALPHA)
    wheel_fx = Row("wheels", WHEEL_FX)   # wheel-frame tyre forces, N
    wheel_fy = Row("wheels", WHEEL_FY)
    mu = Param[float]("params.mu")   # road friction: the vehicle's times the mismatch's scale
    radius = Param[float]("params.radius")
    drag_coefficient = Param[float]("params.drag_coefficient")
    mass = Param[float]("params.suspension.mass")
    sprung_mass = Param[float]("params.suspension.sprung_mass")
    roll_lever = Param[float]("params.suspension.roll_lever")   # h

    def __init__(self, vehicle: VehicleConfig, settings: PlantSettings) -> None:
        b, mm = vehicle.body, settings.mismatch
        self.suspension = Suspension(vehicle, settings)
        low = settings.low_speed_tyre
        tf, tr = 0.5 * b.track_front, 0.5 * b.track_rear
        lf, lr = b.cg_to_front_axle, b.cg_to_rear_axle
        self.params = BodyParams(
            tyre=tyre_params(vehicle.tyre, mm.tyre_cornering_stiffness_scale,
                             mm.tyre_longitudinal_stiffness_scale),
            suspension=self.suspension.params,
            mu=vehicle.road_friction * mm.friction_scale,
            radius=vehicle.tyre.effective_radius,
            wheel_inertia=vehicle.motor.wheel_spin_inertia,
            rolling_resistance=vehicle.tyre.rolling_resistance,
            drag_coefficient=0.5 * vehicle.driveline.air_density * vehicle.driveline.drag_area,
            yaw_inertia=b.yaw_inertia * mm.mass_scale,
            sigma_x=vehicle.tyre.relaxation_length_x,
            sigma_y=vehicle.tyre.relaxation_length_y,
            fade_speed=low.fade_speed,
            damping_x=low.longitudinal_damping / vehicle.tyre.fnomin,
            damping_y=low.lateral_damping / vehicle.tyre.fnomin,
            wheel_x=(lf, lf, -lr, -lr),
            wheel_y=(tf, -tf, tr, -tr),
        )
        self.rollover_tilt = settings.rollover_tilt
        self.motion = np.zeros(9)
        self.wheels = np.zeros((5, 4))
        self._torques = np.zeros(4)
        self._step, self.kernel_unavailable = select(
            settings.kernel, step, self.params, self.motion.copy(), self.wheels.copy(),
            self.suspension.sprung.copy(), self.suspension.corners.copy(), 0.001, 0.0,
            self._torques.copy())
        self.kernel = settings.kernel if self.kernel_unavailable is None else Kernel.PYTHON
        if self.kernel is Kernel.COMPILED:
            self._step = entry_point(self._step)
        self.reset(0.0)

    def reset(self, speed: float) -> None:
        """Straight, level, steady state at ``speed`` (m/s) at the origin, heading +x."""
        self.motion[:] = 0.0
        self.motion[VX] = speed
        self.wheels[:] = 0.0
        self.wheels[OMEGA] = speed / self.radius
        self.suspension.reset()

    @property
    def loads(self) -> np.ndarray:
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
        self._torques[:] = torques
        self._step(self.params, self.motion, self.wheels, self.suspension.sprung,
                   self.suspension.corners, h, steer, self._torques)


@kernel_part
def step(p: BodyParams, motion: np.ndarray, wheels: np.ndarray, sprung: np.ndarray,
         corners: np.ndarray, h: float, steer: float, torques: np.ndarray) -> None:
    """One integration step of the body, its wheels and its suspension, in place."""
    suspension.update_loads(p.suspension, corners)
    loads = corners[suspension.LOAD]
    vx, vy, r = motion[VX], motion[VY], motion[YAW_RATE]
    cos_d, sin_d = math.cos(steer), math.sin(steer)
    tyre, mu, radius = p.tyre, p.mu, p.radius
    fade = p.fade_speed
    sum_fx = yaw_moment = 0.0
    fy_body = np.zeros(4)
    omega, kappa, tan_alpha = wheels[OMEGA], wheels[KAPPA], wheels[TAN_ALPHA]
    wheel_x, wheel_y = p.wheel_x, p.wheel_y
    for i in range(4):
        fz = loads[i]
        vcx, vcy = _contact_velocity(p, i, vx, vy, r, cos_d, sin_d)
        if i % 2 == 0:   # FL, RL
            fx, fy = mirrored_forces(tyre, kappa[i], tan_alpha[i], fz, mu)
        else:
            fx, fy = right_forces(tyre, kappa[i], tan_alpha[i], fz, mu)
        speed = abs(vcx)
        if speed < fade and fz > 0.0:  # low-speed damping of the relaxed slips
            weight = 0.5 * (1.0 + math.cos(math.pi * speed / fade)) * fz
            cap_x, cap_y = friction_limits(tyre, fz, mu)
            fx, fy = _add_within_friction(
                fx, fy, p.damping_x * weight * (omega[i] * radius - vcx),
                -p.damping_y * weight * vcy, cap_x, cap_y,
            )
        wheels[WHEEL_FX, i], wheels[WHEEL_FY, i] = fx, fy
        # Rolling-resistance moment, smoothed through standstill over 5 cm/s of rim speed.
        rim = omega[i] * radius
        resist = p.rolling_resistance * fz * radius * max(-1.0, min(1.0, rim / 0.05))
        omega[i] += h * (torques[i] - fx * radius - resist) / p.wheel_inertia
        if i < 2:
            fx, fy = fx * cos_d - fy * sin_d, fx * sin_d + fy * cos_d
        sum_fx += fx
        fy_body[i] = fy
        yaw_moment += wheel_x[i] * fy - wheel_y[i] * fx
    drag = p.drag_coefficient * vx * abs(vx)
    lat_accel, long_accel = suspension.step(p.suspension, sprung, corners, h, fy_body[0],
                                            fy_body[1], fy_body[2], fy_body[3], sum_fx, drag)
    motion[FX_GROUND], motion[LAT_ACCEL], motion[LONG_ACCEL] = sum_fx, lat_accel, long_accel
    # Velocities first (symplectic Euler) ...
    motion[VX] = vx + h * (long_accel + vy * r)
    motion[VY] = vy + h * (lat_accel - vx * r)
    motion[YAW_RATE] = r + h * yaw_moment / p.yaw_inertia
    # ... then positions with the new velocities.
    motion[YAW] += h * motion[YAW_RATE]
    cos_y, sin_y = math.cos(motion[YAW]), math.sin(motion[YAW])
    motion[X] += h * (motion[VX] * cos_y - motion[VY] * sin_y)
    motion[Y] += h * (motion[VX] * sin_y + motion[VY] * cos_y)
    _relax_slips(p, motion, wheels, h, steer)


@kernel_part
def _relax_slips(p: BodyParams, motion: np.ndarray, wheels: np.ndarray, h: float,
                 steer: float) -> None:
    """Implicit-Euler update of the relaxed slips with the new velocities."""
    vx, vy, r = motion[VX], motion[VY], motion[YAW_RATE]
    cos_d, sin_d = math.cos(steer), math.sin(steer)
    gx, gy = h / p.sigma_x, h / p.sigma_y
    radius = p.radius
    omega, kappa, tan_alpha = wheels[OMEGA], wheels[KAPPA], wheels[TAN_ALPHA]
    for i in range(4):
        vcx, vcy = _contact_velocity(p, i, vx, vy, r, cos_d, sin_d)
        speed = abs(vcx)
        slip_speed = omega[i] * radius - vcx
        kappa[i] = (kappa[i] + gx * slip_speed) / (1.0 + gx * speed)
        tan_alpha[i] = (tan_alpha[i] + gy * vcy) / (1.0 + gy * speed)


@kernel_part
def _contact_velocity(p: BodyParams, i: int, vx: float, vy: float, r: float, cos_d: float,
                      sin_d: float) -> tuple[float, float]:
    """Wheel ``i``'s contact-point velocity in its own frame (the front wheels steered by the
    angle of ``cos_d``, ``sin_d``), m/s."""
    vxw = vx - r * p.wheel_y[i]
    vyw = vy + r * p.wheel_x[i]
    if i < 2:
        return vxw * cos_d + vyw * sin_d, -vxw * sin_d + vyw * cos_d
    return vxw, vyw


@kernel_part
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
