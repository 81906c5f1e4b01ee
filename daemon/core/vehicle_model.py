"""The controller's nonlinear 4-DOF two-track model, eq. (1)-(5), with analytic Jacobians.

State ``x = (vx, vy, yaw_rate, roll, roll_rate)``, input ``u = (Fx_FL, Fx_FR, Fx_RL, Fx_RR)``
(longitudinal tyre forces in the wheel frames, eq. 20). Parameters held fixed during one
evaluation: the front road-wheel angle, the four vertical loads and the friction estimate.
Aligning moments (the sum M_z of eq. 3) are neglected. The wheel loads follow from the state via
``wheel_loads`` (roll moment of eq. 15 per axle, the geometric roll-centre part, the unsprung
masses and the longitudinal transfer); the linearisation holds them at the operating point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from fwid.config.kernels import Kernel, kernel_part, select
from fwid.config.vehicle import GRAVITY, VehicleConfig
from fwid.daemon.core.measurements import Quad
from fwid.daemon.core.tyre_model import (
    MagicFormulaTyre,
    TyreParams,
    lateral_force,
    slip_from_force,
    slip_mu_derivative,
)

State = tuple[float, float, float, float, float]


class ModelParams(NamedTuple):
    """The constants eq. (1)-(5) and the load transfer read, as plain floats (a compiled
    kernel takes them as one tuple; ``fwid.config.kernels``)."""

    mass: float
    yaw_inertia: float
    roll_inertia: float
    h: float                  # CoG above the roll axis
    roll_stiffness: float
    roll_damping: float
    drag: float               # 0.5 rho C_d A
    pos_x: Quad               # wheel contact positions (x forward, y left) from the CoG
    pos_y: Quad
    side: Quad                # -1 for the mirrored (left) tyres
    static_loads: Quad
    track_front: float
    track_rear: float
    track: float
    share_front: float        # front share of the roll stiffness
    roll_mass: float          # sprung mass, eq. (4)
    geo_front: float          # lateral transfer per unit a_y bypassing the springs, N/(m/s^2)
    geo_rear: float
    pitch_transfer: float     # m h_cg / L
    geometric_height: float   # equivalent height of geo_front/geo_rear for the vehicle LTR


@dataclass(frozen=True)
class ModelOutput:
    """The state derivative and the quantities the caller needs alongside it."""

    xdot: State
    lateral_accel: float     # m/s^2, sum of lateral forces / mass (kinematic, no gravity part)
    lateral_forces: Quad     # N, wheel frame


@dataclass(frozen=True)
class Linearisation:
    """x_dot ~ xdot0 + A (x - x0) + B (u - u0), eq. (23) before discretisation."""

    xdot: State
    a: tuple[tuple[float, ...], ...]   # 5 x 5, row-major
    b: tuple[tuple[float, ...], ...]   # 5 x 4
    lateral_accel: float
    lateral_forces: Quad
    lateral_accel_d_mu: float   # d(sum of lateral forces / mass) / d mu, for the estimator
    yaw_accel_d_mu: float       # d(yaw moment / I_z) / d mu, for the estimator


def model_params(vehicle: VehicleConfig) -> ModelParams:
    """The model's constants from the vehicle description."""
    body, susp = vehicle.body, vehicle.suspension
    mass = float(body.mass)
    lf, lr = body.cg_to_front_axle, body.cg_to_rear_axle
    tf, tr = body.track_front, body.track_rear
    mu_f, mu_r = susp.unsprung_mass_front, susp.unsprung_mass_rear
    # Eq. (4) rolls the sprung mass only (Segel): m_s h is the roll moment arm mass. With the
    # whole mass the steady roll reads ~16 % high (5.0 vs 4.2 deg at 8.3 m/s^2, plant data).
    sprung = mass - 2 * (mu_f + mu_r)
    wheel_centre = vehicle.tyre.effective_radius
    # Lateral transfer per axle per unit lateral acceleration not seen by the springs:
    # sprung axle share through the roll centre plus the unsprung masses at wheel centre.
    geo_front = (sprung * lr / body.wheelbase * body.roll_centre_height_front
                 + 2 * mu_f * wheel_centre) / tf
    geo_rear = (sprung * lf / body.wheelbase * body.roll_centre_height_rear
                + 2 * mu_r * wheel_centre) / tr
    return ModelParams(
        mass=mass, yaw_inertia=float(body.yaw_inertia), roll_inertia=float(body.roll_inertia),
        h=float(body.cg_above_roll_axis), roll_stiffness=float(susp.roll_stiffness),
        roll_damping=float(susp.roll_damping),
        drag=float(0.5 * vehicle.driveline.air_density * vehicle.driveline.drag_area),
        # Wheel contact positions (x forward, y left) relative to the CoG, FL FR RL RR.
        pos_x=_floats((lf, lf, -lr, -lr)), pos_y=_floats((tf / 2, -tf / 2, tr / 2, -tr / 2)),
        # The left tyres are mounted as mirror images of the right ones (the coefficient set
        # is one right-hand tyre): Fy_left(alpha) = -Fy_right(-alpha), as the plant mounts them.
        side=(-1.0, 1.0, -1.0, 1.0),
        static_loads=_floats(vehicle.static_wheel_loads()),   # load transfer: wheel_loads
        track_front=float(tf), track_rear=float(tr), track=float(body.track),
        share_front=float(susp.roll_stiffness_share_front), roll_mass=float(sprung),
        geo_front=float(geo_front), geo_rear=float(geo_rear),
        pitch_transfer=float(mass * body.cg_height / body.wheelbase),
        # Equivalent height of that part for the vehicle-level LTR (eq. 15 extension, eq. 17).
        geometric_height=float((geo_front * tf + geo_rear * tr) / mass))


class VehicleModel:
    def __init__(self, vehicle: VehicleConfig, kernel: Kernel = Kernel.PYTHON) -> None:
        """``kernel``: how ``linearise`` runs (``fwid.config.kernels``); where a compiled
        one cannot be had the source runs and ``kernel_unavailable`` says why."""
        self.tyre = MagicFormulaTyre(vehicle.tyre)
        self.wheel_radius = vehicle.tyre.effective_radius
        self.params = model_params(vehicle)
        example = (self.params, self.tyre.params, (10.0, 0.0, 0.0, 0.0, 0.0),
                   (0.0, 0.0, 0.0, 0.0), 0.0, self.params.static_loads, 1.0)
        self._linearisation, self.kernel_unavailable = select(kernel, linearisation, *example)

    # -- loads and load transfer ratio ---------------------------------------------------------
    def wheel_loads(self, roll: float, roll_rate: float, ay: float, ax: float) -> Quad:
        """Vertical loads from the suspension roll moment, the geometric and unsprung lateral
        transfer at lateral acceleration ``ay`` and the longitudinal transfer at ``ax``."""
        return wheel_loads(self.params, roll, roll_rate, ay, ax)

    def load_transfer_ratio(self, roll: float, roll_rate: float, ay: float) -> float:
        """Eq. (15) plus the geometric/unsprung part: (Fz_right - Fz_left) / (m g)."""
        return load_transfer_ratio(self.params, roll, roll_rate, ay)

    def steady_roll(self, ay: float) -> float:
        """Roll angle the lateral acceleration ``ay`` gives in steady state (eq. 4, small angle)."""
        p = self.params
        mh = p.roll_mass * p.h
        return mh * ay / (p.roll_stiffness - mh * GRAVITY)

    # -- dynamics -----------------------------------------------------------------------------
    def derivatives(self, x: State, u: Quad, delta: float, fz: Quad, mu: float) -> ModelOutput:
        """Eq. (1)-(4): the state derivative (tyre forces only, no partials)."""
        xdot, ay, fys = derivatives(self.params, self.tyre.params, x, u, delta, fz, mu)
        return ModelOutput(xdot=xdot, lateral_accel=ay, lateral_forces=fys)

    def linearise(self, x: State, u: Quad, delta: float, fz: Quad, mu: float) -> Linearisation:
        """Analytic Jacobians A = df/dx, B = df/du at (x, u), loads and steering held."""
        xdot, a, b, ay, fys, ay_d_mu, yaw_d_mu = self._linearisation(
            self.params, self.tyre.params, x, u, delta, fz, mu)
        return Linearisation(xdot=xdot, a=a, b=b, lateral_accel=ay, lateral_forces=fys,
                             lateral_accel_d_mu=ay_d_mu, yaw_accel_d_mu=yaw_d_mu)


def _floats(q: tuple[float, ...]) -> Quad:
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


@kernel_part
def wheel_loads(p: ModelParams, roll: float, roll_rate: float, ay: float, ax: float) -> Quad:
    """``VehicleModel.wheel_loads``."""
    moment = p.roll_stiffness * roll + p.roll_damping * roll_rate
    d_front = p.share_front * moment / p.track_front + p.geo_front * ay
    d_rear = (1.0 - p.share_front) * moment / p.track_rear + p.geo_rear * ay
    d_long = 0.5 * p.pitch_transfer * ax
    s = p.static_loads
    # Positive roll / positive ay load the right-hand wheels.
    return (
        max(s[0] - d_front - d_long, 0.0),
        max(s[1] + d_front - d_long, 0.0),
        max(s[2] - d_rear + d_long, 0.0),
        max(s[3] + d_rear + d_long, 0.0),
    )


@kernel_part
def load_transfer_ratio(p: ModelParams, roll: float, roll_rate: float, ay: float) -> float:
    """``VehicleModel.load_transfer_ratio``: eq. (15) plus the geometric/unsprung part."""
    eq15 = 2.0 * (p.roll_stiffness * roll + p.roll_damping * roll_rate) / (
        p.mass * GRAVITY * p.track)
    return eq15 + 2.0 * ay * p.geometric_height / (GRAVITY * p.track)


@kernel_part
def slip_angle(p: ModelParams, i: int, vx: float, vy: float, r: float, cd: float,
               sd: float) -> tuple[float, float, float]:
    """(v_wheel_x, v_wheel_y, alpha) of wheel ``i`` in its wheel frame (fronts steered)."""
    vxi = vx - p.pos_y[i] * r
    vyi = vy + p.pos_x[i] * r
    if i < 2:
        vwx = vxi * cd + vyi * sd
        vwy = -vxi * sd + vyi * cd
    else:
        vwx, vwy = vxi, vyi
    return vwx, vwy, math.atan(vwy / vwx)


@kernel_part
def state_derivative(p: ModelParams, x: State, sum_fx: float, sum_fy: float,
                     mz: float) -> State:
    """Eq. (1)-(4) from the summed tyre forces and yaw moment."""
    vx, vy, r, roll, roll_rate = x
    m, ms = p.mass, p.roll_mass
    return (
        (sum_fx - p.drag * vx * abs(vx)) / m + vy * r,                          # eq. (1)
        sum_fy / m - vx * r,                                                     # eq. (2)
        mz / p.yaw_inertia,                                                      # eq. (3)
        roll_rate,
        (sum_fy * ms / m * math.cos(roll) * p.h + ms * GRAVITY * p.h * math.sin(roll)
         - p.roll_stiffness * roll - p.roll_damping * roll_rate)
        / p.roll_inertia,                                                        # eq. (4)
    )


@kernel_part
def derivatives(p: ModelParams, tyre: TyreParams, x: State, u: Quad, delta: float, fz: Quad,
                mu: float) -> tuple[State, float, Quad]:
    """``VehicleModel.derivatives`` as (xdot, lateral acceleration, wheel lateral forces)."""
    vx, vy, r = x[0], x[1], x[2]
    cd, sd = math.cos(delta), math.sin(delta)
    fys = [0.0, 0.0, 0.0, 0.0]
    sum_fx = sum_fy = mz = 0.0
    for i in range(4):
        alpha = slip_angle(p, i, vx, vy, r, cd, sd)[2]
        kappa = slip_from_force(tyre, u[i], fz[i], mu, False)[0]
        side = p.side[i]
        fy = side * lateral_force(tyre, side * alpha, kappa, fz[i], mu, False)[0]
        if i < 2:
            fxv, fyv = u[i] * cd - fy * sd, u[i] * sd + fy * cd
        else:
            fxv, fyv = u[i], fy
        sum_fx += fxv
        sum_fy += fyv
        mz += p.pos_x[i] * fyv - p.pos_y[i] * fxv
        fys[i] = fy
    return (state_derivative(p, x, sum_fx, sum_fy, mz), sum_fy / p.mass,
            (fys[0], fys[1], fys[2], fys[3]))


Matrix5x5 = tuple[State, State, State, State, State]
Matrix5x4 = tuple[Quad, Quad, Quad, Quad, Quad]


def linearisation(p: ModelParams, tyre: TyreParams, x: State, u: Quad, delta: float, fz: Quad,
                  mu: float) -> tuple[State, Matrix5x5, Matrix5x4, float, Quad, float, float]:
    """``VehicleModel.linearise`` as (xdot, A, B, lateral acceleration, wheel lateral forces,
    d a_y / d mu, d yaw acceleration / d mu)."""
    vx, vy, r, roll = x[0], x[1], x[2], x[3]
    cd, sd = math.cos(delta), math.sin(delta)
    m = p.mass
    fys = [0.0, 0.0, 0.0, 0.0]
    sum_fx = sum_fy = mz = 0.0
    d_fx = [0.0, 0.0, 0.0]   # d sum_fx / d (vx, vy, r)
    d_fy = [0.0, 0.0, 0.0]
    d_mz = [0.0, 0.0, 0.0]
    b_fx, b_fy, b_mz = [0.0] * 4, [0.0] * 4, [0.0] * 4
    d_fy_mu = d_mz_mu = 0.0
    for i in range(4):
        vwx, vwy, alpha = slip_angle(p, i, vx, vy, r, cd, sd)
        kappa, dkappa_dfx = slip_from_force(tyre, u[i], fz[i], mu, True)
        side = p.side[i]
        fy, dfy_dalpha, dfy_dkappa, dfy_dmu = lateral_force(tyre, side * alpha, kappa, fz[i],
                                                            mu, True)
        # Mirrored (left) tyre: Fy = -f(-alpha): d/d alpha keeps its sign, the rest flip.
        fy, dfy_dkappa, dfy_dmu = side * fy, side * dfy_dkappa, side * dfy_dmu
        fys[i] = fy
        px, py = p.pos_x[i], p.pos_y[i]
        c, s = (cd, sd) if i < 2 else (1.0, 0.0)
        # Partials of the wheel-frame velocities with respect to (vx, vy, r).
        dvwx = (c, s, -py * c + px * s)
        dvwy = (-s, c, py * s + px * c)
        inv = 1.0 / (vwx * vwx + vwy * vwy)
        fxv, fyv = u[i] * c - fy * s, u[i] * s + fy * c
        sum_fx += fxv
        sum_fy += fyv
        mz += px * fyv - py * fxv
        # mu moves Fy directly and through the slip that carries the given Fx.
        dkappa_dmu = slip_mu_derivative(tyre, kappa, u[i], dkappa_dfx, fz[i], mu)
        dfy_mu = dfy_dmu + dfy_dkappa * dkappa_dmu
        d_fy_mu += dfy_mu * c
        d_mz_mu += (px * c + py * s) * dfy_mu
        for j in range(3):
            dfy = dfy_dalpha * (vwx * dvwy[j] - vwy * dvwx[j]) * inv
            d_fx[j] -= dfy * s
            d_fy[j] += dfy * c
            d_mz[j] += px * dfy * c + py * dfy * s
        dfy_du = dfy_dkappa * dkappa_dfx
        b_fx[i] = c - dfy_du * s
        b_fy[i] = s + dfy_du * c
        b_mz[i] = px * b_fy[i] - py * b_fx[i]
    cos_roll, sin_roll = math.cos(roll), math.sin(roll)
    ms, iz = p.roll_mass, p.yaw_inertia
    h_ix = ms / m * p.h * cos_roll / p.roll_inertia
    a = (
        (d_fx[0] / m - 2.0 * p.drag * abs(vx) / m, d_fx[1] / m + r, d_fx[2] / m + vy, 0.0, 0.0),
        (d_fy[0] / m - r, d_fy[1] / m, d_fy[2] / m - vx, 0.0, 0.0),
        (d_mz[0] / iz, d_mz[1] / iz, d_mz[2] / iz, 0.0, 0.0),
        (0.0, 0.0, 0.0, 0.0, 1.0),
        (d_fy[0] * h_ix, d_fy[1] * h_ix, d_fy[2] * h_ix,
         (-sum_fy * ms / m * p.h * sin_roll + ms * GRAVITY * p.h * cos_roll
          - p.roll_stiffness) / p.roll_inertia,
         -p.roll_damping / p.roll_inertia),
    )
    b = (
        (b_fx[0] / m, b_fx[1] / m, b_fx[2] / m, b_fx[3] / m),
        (b_fy[0] / m, b_fy[1] / m, b_fy[2] / m, b_fy[3] / m),
        (b_mz[0] / iz, b_mz[1] / iz, b_mz[2] / iz, b_mz[3] / iz),
        (0.0, 0.0, 0.0, 0.0),
        (b_fy[0] * h_ix, b_fy[1] * h_ix, b_fy[2] * h_ix, b_fy[3] * h_ix),
    )
    return (state_derivative(p, x, sum_fx, sum_fy, mz), a, b, sum_fy / m,
            (fys[0], fys[1], fys[2], fys[3]), d_fy_mu / m, d_mz_mu / iz)
