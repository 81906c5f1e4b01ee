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

from fwid.config.vehicle import GRAVITY, VehicleConfig
from fwid.daemon.core.measurements import Quad
from fwid.daemon.core.tyre_model import MagicFormulaTyre

State = tuple[float, float, float, float, float]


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


class VehicleModel:
    def __init__(self, vehicle: VehicleConfig) -> None:
        body, susp = vehicle.body, vehicle.suspension
        self.tyre = MagicFormulaTyre(vehicle.tyre)
        self.mass = body.mass
        self.yaw_inertia = body.yaw_inertia
        self.roll_inertia = body.roll_inertia
        self.h = body.cg_above_roll_axis
        self.roll_stiffness = susp.roll_stiffness
        self.roll_damping = susp.roll_damping
        self.drag = 0.5 * vehicle.driveline.air_density * vehicle.driveline.drag_area
        lf, lr = body.cg_to_front_axle, body.cg_to_rear_axle
        tf, tr = body.track_front, body.track_rear
        # Wheel contact positions (x forward, y left) relative to the CoG, FL FR RL RR.
        self.pos_x = (lf, lf, -lr, -lr)
        self.pos_y = (tf / 2, -tf / 2, tr / 2, -tr / 2)
        # The left tyres are mounted as mirror images of the right ones (the coefficient set is
        # one right-hand tyre): Fy_left(alpha) = -Fy_right(-alpha), as the plant mounts them.
        self.side = (-1.0, 1.0, -1.0, 1.0)
        # Load transfer (see wheel_loads).
        self.static_loads = vehicle.static_wheel_loads()
        self.track_front, self.track_rear = tf, tr
        self.track = body.track
        share_f = susp.roll_stiffness_share_front
        self.share_front = share_f
        mu_f, mu_r = susp.unsprung_mass_front, susp.unsprung_mass_rear
        sprung = self.mass - 2 * (mu_f + mu_r)
        # Eq. (4) rolls the sprung mass only (Segel): m_s h is the roll moment arm mass. With the
        # whole mass the steady roll reads ~16 % high (5.0 vs 4.2 deg at 8.3 m/s^2, plant data).
        self.roll_mass = sprung
        wheel_centre = vehicle.tyre.effective_radius
        self.wheel_radius = wheel_centre
        # Lateral transfer per axle per unit lateral acceleration not seen by the springs:
        # sprung axle share through the roll centre plus the unsprung masses at wheel centre.
        self.geo_front = (sprung * lr / body.wheelbase * body.roll_centre_height_front
                          + 2 * mu_f * wheel_centre) / tf
        self.geo_rear = (sprung * lf / body.wheelbase * body.roll_centre_height_rear
                         + 2 * mu_r * wheel_centre) / tr
        self.pitch_transfer = self.mass * body.cg_height / body.wheelbase
        # Equivalent height of that part for the vehicle-level LTR (eq. 15 extension, eq. 17).
        self.geometric_height = (self.geo_front * tf + self.geo_rear * tr) / self.mass

    # -- loads and load transfer ratio ---------------------------------------------------------
    def wheel_loads(self, roll: float, roll_rate: float, ay: float, ax: float) -> Quad:
        """Vertical loads from the suspension roll moment, the geometric and unsprung lateral
        transfer at lateral acceleration ``ay`` and the longitudinal transfer at ``ax``."""
        moment = self.roll_stiffness * roll + self.roll_damping * roll_rate
        d_front = self.share_front * moment / self.track_front + self.geo_front * ay
        d_rear = (1.0 - self.share_front) * moment / self.track_rear + self.geo_rear * ay
        d_long = 0.5 * self.pitch_transfer * ax
        s = self.static_loads
        # Positive roll / positive ay load the right-hand wheels.
        return (
            max(s[0] - d_front - d_long, 0.0),
            max(s[1] + d_front - d_long, 0.0),
            max(s[2] - d_rear + d_long, 0.0),
            max(s[3] + d_rear + d_long, 0.0),
        )

    def load_transfer_ratio(self, roll: float, roll_rate: float, ay: float) -> float:
        """Eq. (15) plus the geometric/unsprung part: (Fz_right - Fz_left) / (m g)."""
        eq15 = 2.0 * (self.roll_stiffness * roll + self.roll_damping * roll_rate) / (
            self.mass * GRAVITY * self.track)
        return eq15 + 2.0 * ay * self.geometric_height / (GRAVITY * self.track)

    def steady_roll(self, ay: float) -> float:
        """Roll angle the lateral acceleration ``ay`` gives in steady state (eq. 4, small angle)."""
        mh = self.roll_mass * self.h
        return mh * ay / (self.roll_stiffness - mh * GRAVITY)

    # -- dynamics -----------------------------------------------------------------------------
    def _slip_angles(self, vx: float, vy: float, r: float, cd: float,
                     sd: float) -> list[tuple[float, float, float]]:
        """(v_wheel_x, v_wheel_y, alpha) per wheel in the wheel frames (fronts steered)."""
        alphas = []
        for i in range(4):
            vxi = vx - self.pos_y[i] * r
            vyi = vy + self.pos_x[i] * r
            if i < 2:
                vwx = vxi * cd + vyi * sd
                vwy = -vxi * sd + vyi * cd
            else:
                vwx, vwy = vxi, vyi
            alphas.append((vwx, vwy, math.atan(vwy / vwx)))
        return alphas

    def derivatives(self, x: State, u: Quad, delta: float, fz: Quad, mu: float) -> ModelOutput:
        """Eq. (1)-(4): the state derivative (tyre forces only, no partials)."""
        vx, vy, r = x[0], x[1], x[2]
        cd, sd = math.cos(delta), math.sin(delta)
        tyre = self.tyre
        fys = []
        sum_fx = sum_fy = mz = 0.0
        for i, (_vwx, _vwy, alpha) in enumerate(self._slip_angles(vx, vy, r, cd, sd)):
            kappa = tyre.slip_from_force(u[i], fz[i], mu)
            side = self.side[i]
            fy = side * tyre.lateral_force(side * alpha, kappa, fz[i], mu)
            fys.append(fy)
            if i < 2:
                fxv, fyv = u[i] * cd - fy * sd, u[i] * sd + fy * cd
            else:
                fxv, fyv = u[i], fy
            sum_fx += fxv
            sum_fy += fyv
            mz += self.pos_x[i] * fyv - self.pos_y[i] * fxv
        return ModelOutput(
            xdot=self._xdot(x, sum_fx, sum_fy, mz),
            lateral_accel=sum_fy / self.mass,
            lateral_forces=(fys[0], fys[1], fys[2], fys[3]),
        )

    def _xdot(self, x: State, sum_fx: float, sum_fy: float, mz: float) -> State:
        vx, vy, r, roll, roll_rate = x
        m, ms = self.mass, self.roll_mass
        return (
            (sum_fx - self.drag * vx * abs(vx)) / m + vy * r,                       # eq. (1)
            sum_fy / m - vx * r,                                                     # eq. (2)
            mz / self.yaw_inertia,                                                   # eq. (3)
            roll_rate,
            (sum_fy * ms / m * math.cos(roll) * self.h + ms * GRAVITY * self.h * math.sin(roll)
             - self.roll_stiffness * roll - self.roll_damping * roll_rate)
            / self.roll_inertia,                                                     # eq. (4)
        )

    def linearise(self, x: State, u: Quad, delta: float, fz: Quad, mu: float) -> Linearisation:
        """Analytic Jacobians A = df/dx, B = df/du at (x, u), loads and steering held."""
        vx, vy, r, roll = x[0], x[1], x[2], x[3]
        cd, sd = math.cos(delta), math.sin(delta)
        tyre = self.tyre
        m = self.mass
        fys = []
        sum_fx = sum_fy = mz = 0.0
        d_fx = [0.0, 0.0, 0.0]   # d sum_fx / d (vx, vy, r)
        d_fy = [0.0, 0.0, 0.0]
        d_mz = [0.0, 0.0, 0.0]
        b_fx, b_fy, b_mz = [0.0] * 4, [0.0] * 4, [0.0] * 4
        d_fy_mu = d_mz_mu = 0.0
        for i, (vwx, vwy, alpha) in enumerate(self._slip_angles(vx, vy, r, cd, sd)):
            kappa, dkappa_dfx = tyre.slip_from_force(u[i], fz[i], mu, derivative=True)
            side = self.side[i]
            fy, dfy_dalpha, dfy_dkappa, dfy_dmu = tyre.lateral_force(side * alpha, kappa, fz[i],
                                                                     mu, partials=True)
            # Mirrored (left) tyre: Fy = -f(-alpha): d/d alpha keeps its sign, the rest flip.
            fy, dfy_dkappa, dfy_dmu = side * fy, side * dfy_dkappa, side * dfy_dmu
            fys.append(fy)
            px, py = self.pos_x[i], self.pos_y[i]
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
            dkappa_dmu = tyre.slip_mu_derivative(kappa, u[i], dkappa_dfx, fz[i], mu)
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
        ms = self.roll_mass
        h_ix = ms / m * self.h * cos_roll / self.roll_inertia
        a = (
            (d_fx[0] / m - 2.0 * self.drag * abs(vx) / m, d_fx[1] / m + r, d_fx[2] / m + vy,
             0.0, 0.0),
            (d_fy[0] / m - r, d_fy[1] / m, d_fy[2] / m - vx, 0.0, 0.0),
            (d_mz[0] / self.yaw_inertia, d_mz[1] / self.yaw_inertia, d_mz[2] / self.yaw_inertia,
             0.0, 0.0),
            (0.0, 0.0, 0.0, 0.0, 1.0),
            (d_fy[0] * h_ix, d_fy[1] * h_ix, d_fy[2] * h_ix,
             (-sum_fy * ms / m * self.h * sin_roll + ms * GRAVITY * self.h * cos_roll
              - self.roll_stiffness) / self.roll_inertia,
             -self.roll_damping / self.roll_inertia),
        )
        b = (
            tuple(v / m for v in b_fx),
            tuple(v / m for v in b_fy),
            tuple(v / self.yaw_inertia for v in b_mz),
            (0.0, 0.0, 0.0, 0.0),
            tuple(v * h_ix for v in b_fy),
        )
        return Linearisation(
            xdot=self._xdot(x, sum_fx, sum_fy, mz),
            a=a,
            b=b,
            lateral_accel=sum_fy / m,
            lateral_forces=(fys[0], fys[1], fys[2], fys[3]),
            lateral_accel_d_mu=d_fy_mu / m,
            yaw_accel_d_mu=d_mz_mu / self.yaw_inertia,
        )
