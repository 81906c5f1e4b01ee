"""A step steer at 20 m/s against the linear single-track + roll model (Segel 1956).

Reference: lateral, yaw and roll of the rigid body with linear axle side forces (2 x K_ya of
MF 5.2 at the static loads, 4.E25) through first-order tyre lags (relaxation length sigma_y,
Pacejka 2006 sec. 7.2.1), and the roll stiffness and damping of the suspension in series with
the tyres: per axle K_axle k_tr / (K_axle + k_tr) with the tyre roll stiffness
k_tr = k_t t^2 / 2, and the damping C e^2, e = K_eq / K the share of the body's roll the
dampers see. Integrated by RK4 at 1 ms, apart from the plant's code.

The reference is linear on purpose, so the comparison has two parts. Shape: each response
divided by its own final value follows the linear one (rise, overshoot, settling) within
0.04. Final values: yaw-rate gain and roll per handwheel angle within 5 %: what the linear
model leaves out moves them by a few % (the rolling-resistance yaw moment under load
transfer and the drag's axle-load shift raise the understeer gradient: -3.5 % of the yaw
rate, see test_steady_state; the load paths past the springs roll the tyres too: +2.5 % of
the roll; MF load sensitivity).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwid.config.vehicle import GRAVITY
from fwid.dbc.enums import CommandState
from fwid.plant_emulator.driver import DriverInputs, SpeedHolder
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.tyre import MagicFormulaTyre

SPEED = 20.0  # m/s
HANDWHEEL = math.radians(20.0)  # ~1.5 m/s^2: the linear range
STEP_AT = 1.0  # s
DURATION = 4.0  # s


def _plant(vehicle, settings, sign: float) -> np.ndarray:
    plant = Plant(vehicle, settings)
    plant.body.reset(SPEED)
    holder = SpeedHolder(vehicle)
    out = []
    for k in range(round(DURATION / 0.01)):
        steer = sign * HANDWHEEL if k * 0.01 >= STEP_AT - 1e-9 else 0.0
        accel, brake = holder.pedals(SPEED, plant.body.vx, 0.01)
        plant.set_driver_inputs(DriverInputs(steer, 0.0, accel, brake))
        plant.apply_motor_commands(plant.driver_request_torques(), CommandState.PASSIVE)
        plant.step(0.01)
        out.append((plant.body.yaw_rate, plant.body.roll))
    return np.array(out)[round(STEP_AT / 0.01):]


def _linear(vehicle) -> np.ndarray:
    b, s = vehicle.body, vehicle.suspension
    tyre = MagicFormulaTyre(vehicle.tyre)
    front, _, rear, _ = vehicle.static_wheel_loads()
    c_f, c_r = -2 * tyre.cornering_stiffness(front), -2 * tyre.cornering_stiffness(rear)
    m = b.mass
    ms = m - 2 * (s.unsprung_mass_front + s.unsprung_mass_rear)
    h, lf, lr = b.cg_above_roll_axis, b.cg_to_front_axle, b.cg_to_rear_axle
    share = s.roll_stiffness_share_front
    k_eq = 0.0
    for axle, track in ((share * s.roll_stiffness, b.track_front),
                        ((1 - share) * s.roll_stiffness, b.track_rear)):
        k_tyre = s.tyre_vertical_stiffness * track * track / 2
        k_eq += axle * k_tyre / (axle + k_tyre)
    c_eq = s.roll_damping * (k_eq / s.roll_stiffness) ** 2
    lag = vehicle.tyre.relaxation_length_y / SPEED
    delta = HANDWHEEL / vehicle.driveline.steering_ratio
    inertia = np.array([[m, -ms * h], [-ms * h, b.roll_inertia]])

    def f(x: np.ndarray) -> np.ndarray:
        vy, r, phi, dphi, ff, fr = x
        alpha_f, alpha_r = delta - (vy + lf * r) / SPEED, -(vy - lr * r) / SPEED
        ay, ddphi = np.linalg.solve(
            inertia, [ff + fr, -(k_eq - ms * GRAVITY * h) * phi - c_eq * dphi])
        return np.array([ay - SPEED * r, (lf * ff - lr * fr) / b.yaw_inertia, dphi, ddphi,
                         (c_f * alpha_f - ff) / lag, (c_r * alpha_r - fr) / lag])

    x, step, out = np.zeros(6), 1e-3, []
    for k in range(round((DURATION - STEP_AT) / step)):
        k1 = f(x)
        k2 = f(x + step / 2 * k1)
        k3 = f(x + step / 2 * k2)
        k4 = f(x + step * k3)
        x = x + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if k % 10 == 9:
            out.append((x[1], x[2]))
    return np.array(out)


def test_step_steer_yaw_rate_and_roll_follow_the_linear_model(vehicle, settings):
    left, right = _plant(vehicle, settings, 1.0), _plant(vehicle, settings, -1.0)
    plant = 0.5 * (left - right)  # mirror images (tyre.py): the mean is either run
    linear = _linear(vehicle)
    n = min(len(plant), len(linear))
    plant, linear = plant[:n], linear[:n]
    for column, name in ((0, "yaw rate"), (1, "roll")):
        p, r = plant[:, column], linear[:, column]
        shape = np.max(np.abs(p / p[-1] - r / r[-1]))
        print(f"\n{name}: final plant {p[-1]:.5f} linear {r[-1]:.5f} "
              f"({100 * (p[-1] / r[-1] - 1):+.1f} %), peak/final plant {p.max() / p[-1]:.3f} "
              f"linear {r.max() / r[-1]:.3f}, shape error {shape:.3f}")
        assert p[-1] == pytest.approx(r[-1], rel=0.05), name
        assert shape < 0.04, name
    assert plant[:, 1].max() / plant[-1, 1] > 1.1  # the roll overshoots (zeta ~ 0.2)
