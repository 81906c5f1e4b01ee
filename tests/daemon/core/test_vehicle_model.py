"""Analytic Jacobians of eq. (1)-(5) against central finite differences of the nonlinear model;
load-transfer bookkeeping against the roll moment balance."""

from __future__ import annotations

import math

import pytest

from fwid.config.vehicle import GRAVITY
from fwid.daemon.core.vehicle_model import VehicleModel

POINTS = [  # x, u, delta
    ((20.0, 0.3, 0.25, 0.03, 0.1), (500.0, -300.0, 800.0, -200.0), 0.05),
    ((15.0, -1.2, -0.5, -0.07, -0.3), (-1500.0, 1500.0, -1000.0, 1200.0), -0.1),
    ((30.0, 0.05, 0.02, 0.001, 0.0), (200.0, 200.0, 200.0, 200.0), 0.002),
    ((8.0, 1.5, 0.9, 0.08, 0.5), (2500.0, -2500.0, 0.0, 3000.0), 0.2),
]


@pytest.mark.parametrize(("x", "u", "delta"), POINTS)
def test_jacobians_match_central_differences(vehicle, x, u, delta):
    model = VehicleModel(vehicle)
    fz = (5200.0, 7400.0, 4300.0, 6100.0)
    mu = 0.95
    lin = model.linearise(x, u, delta, fz, mu)
    f0 = model.derivatives(x, u, delta, fz, mu).xdot
    assert lin.xdot == pytest.approx(f0, rel=1e-12, abs=1e-12)
    steps_x = (1e-4, 1e-5, 1e-6, 1e-6, 1e-6)
    for j in range(5):
        xp, xm = list(x), list(x)
        xp[j] += steps_x[j]
        xm[j] -= steps_x[j]
        fp = model.derivatives(tuple(xp), u, delta, fz, mu).xdot
        fm = model.derivatives(tuple(xm), u, delta, fz, mu).xdot
        for k in range(5):
            fd = (fp[k] - fm[k]) / (2 * steps_x[j])
            assert lin.a[k][j] == pytest.approx(fd, rel=1e-5, abs=1e-6), (k, j)
    for j in range(4):
        up, um = list(u), list(u)
        up[j] += 1e-2
        um[j] -= 1e-2
        fp = model.derivatives(x, tuple(up), delta, fz, mu).xdot
        fm = model.derivatives(x, tuple(um), delta, fz, mu).xdot
        for k in range(5):
            fd = (fp[k] - fm[k]) / 2e-2
            assert lin.b[k][j] == pytest.approx(fd, rel=1e-5, abs=1e-10), (k, j)


@pytest.mark.parametrize(("x", "u", "delta"), POINTS)
def test_lateral_accel_mu_sensitivity(vehicle, x, u, delta):
    """d a_y / d mu at the given wheel forces, the slip's own dependence on mu through the
    inverted Fx curve included, against the central difference of the model."""
    model = VehicleModel(vehicle)
    fz = (5200.0, 7400.0, 4300.0, 6100.0)
    lin = model.linearise(x, u, delta, fz, 0.8)
    h = 1e-6
    fd = (model.derivatives(x, u, delta, fz, 0.8 + h).lateral_accel
          - model.derivatives(x, u, delta, fz, 0.8 - h).lateral_accel) / (2 * h)
    assert lin.lateral_accel_d_mu == pytest.approx(fd, rel=1e-7, abs=1e-8)


@pytest.mark.parametrize(("x", "u", "delta"), POINTS)
def test_yaw_accel_mu_sensitivity(vehicle, x, u, delta):
    """d (M_z / I_z) / d mu (the estimator's second measurement) against the central
    difference of eq. (3) in the model."""
    model = VehicleModel(vehicle)
    fz = (5200.0, 7400.0, 4300.0, 6100.0)
    lin = model.linearise(x, u, delta, fz, 0.8)
    h = 1e-6
    fd = (model.derivatives(x, u, delta, fz, 0.8 + h).xdot[2]
          - model.derivatives(x, u, delta, fz, 0.8 - h).xdot[2]) / (2 * h)
    assert abs(fd) > 1e-3   # the points exercise it
    assert lin.yaw_accel_d_mu == pytest.approx(fd, rel=1e-7, abs=1e-8)


def test_wheel_loads_balance_weight_and_roll_moment(vehicle):
    """Loads sum to the weight; (right - left) t / 2 equals the roll moment K phi + C phi_dot
    plus the geometric and unsprung moment a_y (m_s h_rc + m_u r)."""
    model = VehicleModel(vehicle)
    roll, rate, ay = 0.05, 0.2, 6.0
    fz = model.wheel_loads(roll, rate, ay, 0.0)
    assert sum(fz) == pytest.approx(vehicle.body.mass * GRAVITY)
    t = vehicle.body.track
    moment = ((fz[1] - fz[0]) + (fz[3] - fz[2])) * t / 2
    s = vehicle.suspension
    body = vehicle.body
    sprung = body.mass - 2 * (s.unsprung_mass_front + s.unsprung_mass_rear)
    geometric = ay * (sprung * body.roll_axis_height_at_cg
                      + 2 * (s.unsprung_mass_front + s.unsprung_mass_rear)
                      * vehicle.tyre.effective_radius)
    assert moment == pytest.approx(s.roll_stiffness * roll + s.roll_damping * rate + geometric)
    ltr = model.load_transfer_ratio(roll, rate, ay)
    assert ltr == pytest.approx(((fz[1] + fz[3]) - (fz[0] + fz[2])) / sum(fz))


def test_steady_roll_balances_eq4(vehicle):
    model = VehicleModel(vehicle)
    ay = 5.0
    roll = model.steady_roll(ay)
    s = vehicle.suspension
    m = vehicle.body.mass - 2 * (s.unsprung_mass_front + s.unsprung_mass_rear)   # sprung mass
    h, k = vehicle.body.cg_above_roll_axis, s.roll_stiffness
    assert k * roll == pytest.approx(m * ay * h + m * GRAVITY * h * roll)   # small-angle eq. (4)
    assert math.degrees(roll) == pytest.approx(2.4, abs=0.2)


def test_a_right_minus_left_force_difference_yaws_the_car_left(vehicle):
    """Eq. (3) by hand on the straight (delta 0): M_z = sum x_i Fy_i - sum y_i Fx_i with y to the
    left, so driving the right wheels and braking the left ones gives a positive (leftward) yaw
    acceleration of (t_f + t_r) F / I_z plus the tyres' small lateral forces' moment."""
    model = VehicleModel(vehicle)
    body = vehicle.body
    force = 1500.0
    x, u = (20.0, 0.0, 0.0, 0.0, 0.0), (-force, force, -force, force)
    out = model.derivatives(x, u, 0.0, vehicle.static_wheel_loads(), 1.0)
    fy = out.lateral_forces
    lf, lr = body.cg_to_front_axle, body.cg_to_rear_axle
    mz = (lf * (fy[0] + fy[1]) - lr * (fy[2] + fy[3])
          + force * (body.track_front + body.track_rear))
    assert out.xdot[2] == pytest.approx(mz / body.yaw_inertia, rel=1e-9)
    assert out.xdot[2] > 0.5   # rad/s^2: the lever dominates (~1.2 rad/s^2)
    lin = model.linearise(x, u, 0.0, vehicle.static_wheel_loads(), 1.0)
    # One more newton at wheel i: lever -y_i, plus x_i times its own Fy change through the
    # slip (central difference of the tyre at alpha 0, the straight's slip angle; the left
    # tyres are mirror images, Fy = -f(-alpha), so their share flips sign).
    tyre, fz = model.tyre, vehicle.static_wheel_loads()
    pos = ((lf, body.track_front / 2), (lf, -body.track_front / 2),
           (-lr, body.track_rear / 2), (-lr, -body.track_rear / 2))
    for i, (px, py) in enumerate(pos):
        side = -1.0 if py > 0 else 1.0
        dfy = side * (
            tyre.lateral_force(0.0, tyre.slip_from_force(u[i] + 1.0, fz[i], 1.0), fz[i], 1.0)
            - tyre.lateral_force(0.0, tyre.slip_from_force(u[i] - 1.0, fz[i], 1.0), fz[i], 1.0)
        ) / 2.0
        assert lin.b[2][i] == pytest.approx((px * dfy - py) / body.yaw_inertia, rel=1e-4), i


@pytest.mark.parametrize(("roll", "rate"), [(0.08, 0.0), (-0.06, 0.3)])
def test_roll_acceleration_is_eq4_hand_computed(vehicle, roll, rate):
    """Eq. (4) of the sprung mass: I_x phi_dd = m_s a_y h cos phi + m_s g h sin phi - K phi
    - C phi_dot; gravity pushes the roll further (destabilising), and its partial is in A."""
    model = VehicleModel(vehicle)
    s, body = vehicle.suspension, vehicle.body
    ms = body.mass - 2 * (s.unsprung_mass_front + s.unsprung_mass_rear)
    h = body.cg_above_roll_axis
    x, u = (20.0, 0.4, 0.2, roll, rate), (0.0, 0.0, 0.0, 0.0)
    fz = (6000.0, 6800.0, 5000.0, 5600.0)
    out = model.derivatives(x, u, 0.03, fz, 1.0)
    ay = out.lateral_accel
    expected = (ms * ay * h * math.cos(roll) + ms * GRAVITY * h * math.sin(roll)
                - s.roll_stiffness * roll - s.roll_damping * rate) / body.roll_inertia
    assert out.xdot[4] == pytest.approx(expected, rel=1e-9)
    lin = model.linearise(x, u, 0.03, fz, 1.0)
    d_roll = (-ms * ay * h * math.sin(roll) + ms * GRAVITY * h * math.cos(roll)
              - s.roll_stiffness) / body.roll_inertia
    assert lin.a[4][3] == pytest.approx(d_roll, rel=1e-9)


def test_left_tyres_are_mirror_images_so_the_model_is_symmetric(vehicle):
    """The plant mounts the left tyres as mirror images of the right ones; with them the model
    of a car yawing right is the mirror of the one yawing left (vy, r, roll, roll rate, delta
    and the left/right loads and forces swapped): every lateral derivative flips sign, the
    longitudinal one is the same. One tyre type on both sides would not be symmetric (its
    SHy, SVy offsets and E asymmetry have a sign)."""
    model = VehicleModel(vehicle)
    x, u, delta = (18.0, 0.4, 0.35, 0.05, 0.15), (400.0, -900.0, 600.0, -300.0), 0.06
    fz = (5200.0, 7400.0, 4300.0, 6100.0)
    left = model.derivatives(x, u, delta, fz, 0.9)
    mirrored_x = (x[0], -x[1], -x[2], -x[3], -x[4])
    swap = (1, 0, 3, 2)
    right = model.derivatives(mirrored_x, tuple(u[k] for k in swap), -delta,
                              tuple(fz[k] for k in swap), 0.9)
    assert right.xdot[0] == pytest.approx(left.xdot[0], rel=1e-12)
    for k in (1, 2, 3, 4):
        assert right.xdot[k] == pytest.approx(-left.xdot[k], rel=1e-12), k
    assert right.lateral_forces == pytest.approx(
        tuple(-left.lateral_forces[k] for k in swap), rel=1e-12)


def test_longitudinal_acceleration_is_eq1_with_air_drag(vehicle):
    """Straight ahead, no slip: vx_dot = (sum Fx - 1/2 rho C_d A vx^2) / m (eq. 1)."""
    model = VehicleModel(vehicle)
    d, m = vehicle.driveline, vehicle.body.mass
    u = (500.0, 400.0, 300.0, 200.0)
    fz = model.wheel_loads(0.0, 0.0, 0.0, 0.0)
    for vx in (10.0, 25.0):
        out = model.derivatives((vx, 0.0, 0.0, 0.0, 0.0), u, 0.0, fz, 1.0)
        drag = 0.5 * d.air_density * d.drag_area * vx * vx
        assert out.xdot[0] == pytest.approx((sum(u) - drag) / m, rel=1e-12)


def test_braking_moves_load_to_the_front_axle(vehicle):
    """Longitudinal transfer m h a_x / L, half per wheel: braking (a_x < 0) loads the front."""
    model = VehicleModel(vehicle)
    b = vehicle.body
    still = model.wheel_loads(0.0, 0.0, 0.0, 0.0)
    braking = model.wheel_loads(0.0, 0.0, 0.0, -6.0)
    per_wheel = 0.5 * b.mass * b.cg_height * 6.0 / b.wheelbase
    expected = (still[0] + per_wheel, still[1] + per_wheel, still[2] - per_wheel,
                still[3] - per_wheel)
    assert braking == pytest.approx(expected, rel=1e-12)


def test_a_lifted_wheel_carries_no_load_never_a_negative_one(vehicle):
    model = VehicleModel(vehicle)
    fz = model.wheel_loads(0.3, 0.0, 30.0, 0.0)          # far past two-wheel lift, to the right
    assert fz[0] == 0.0 and fz[2] == 0.0 and fz[1] > 0.0 and fz[3] > 0.0
    fz = model.wheel_loads(0.0, 0.0, 0.0, 40.0)          # wheelie
    assert fz[0] == fz[1] == 0.0
