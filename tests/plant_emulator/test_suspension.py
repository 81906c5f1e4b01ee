"""Corner suspensions: static loads, how springs, bars and dampers make up Table 1's K and C,
the ride and roll modes against an independent linear model, longitudinal transfer with the
whole car's CoG, wheel lift, and mirror-image runs of the symmetric vehicle.

The modal reference is the suspension's linear model written here as matrices (M q'' + C q' +
K q = 0 over heave, pitch, roll and the four wheel heights, with the lateral motion free:
sum Fy = 0), from the vehicle data alone; the plant's modes come from a numerical Jacobian of
its one-step map (eigenvalues lambda -> ln(lambda)/h).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwid.config.vehicle import GRAVITY
from fwid.dbc.enums import CommandState
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.reference import load_scaled_manoeuvre
from fwid.plant_emulator.suspension import Suspension

STATES = ("heave", "pitch", "roll")  # then the four wheel heights; each with its rate


def _get(s: Suspension) -> np.ndarray:
    pos = [s.heave, s.pitch, s.roll, *s.wheel_z]
    vel = [s.heave_rate, s.pitch_rate, s.roll_rate, *s.wheel_vz]
    return np.array(pos + vel)


def _set(s: Suspension, x: np.ndarray) -> None:
    s.heave, s.pitch, s.roll = x[0], x[1], x[2]
    s.wheel_z = list(x[3:7])
    s.heave_rate, s.pitch_rate, s.roll_rate = x[7], x[8], x[9]
    s.wheel_vz = list(x[10:14])


def _plant_modes(vehicle, settings, h: float = 1e-3) -> np.ndarray:
    """Continuous-time eigenvalues of the plant's suspension step (free lateral motion)."""
    s = Suspension(vehicle, settings)
    jac = np.zeros((14, 14))
    eps = 1e-6
    for k in range(14):
        cols = []
        for sign in (1.0, -1.0):
            s.reset()
            x = np.zeros(14)
            x[k] = sign * eps
            _set(s, x)
            s.update_loads()
            s.step(h, [0.0] * 4, 0.0, 0.0)
            cols.append(_get(s))
        jac[:, k] = (cols[0] - cols[1]) / (2 * eps)
    return np.log(np.linalg.eigvals(jac).astype(complex)) / h


def _reference_modes(vehicle) -> np.ndarray:
    """Eigenvalues of the linear suspension model built from the vehicle data."""
    b, s, t = vehicle.body, vehicle.suspension, vehicle.tyre
    mu = np.array([s.unsprung_mass_front] * 2 + [s.unsprung_mass_rear] * 2)
    m = b.mass
    ms = m - mu.sum()
    lf, lr = b.cg_to_front_axle, b.cg_to_rear_axle
    x = np.array([lf, lf, -lr, -lr])
    y = np.array([b.track_front, -b.track_front, b.track_rear, -b.track_rear]) / 2
    xs = (lr * mu[2:].sum() - lf * mu[:2].sum()) / ms  # sprung CoG, whole car's at l_f
    arm = x - xs
    h = b.cg_above_roll_axis
    share = s.roll_stiffness_share_front
    axle_k = (share * s.roll_stiffness, (1 - share) * s.roll_stiffness)
    axle_c = (share * s.roll_damping, (1 - share) * s.roll_damping)
    tracks = (b.track_front, b.track_rear)
    springs = (s.spring_rate_front, s.spring_rate_rear)
    dampers = (s.heave_damping_front, s.heave_damping_rear)
    ks, cs = np.zeros((4, 4)), np.zeros((4, 4))
    for axle in (0, 1):
        i, j = 2 * axle, 2 * axle + 1
        # Corner rate k and bar rate from K_axle = (k + 2 k_bar) t^2 / 2, the same for C.
        for mat, total, corner in ((ks, axle_k, springs), (cs, axle_c, dampers)):
            bar = (2 * total[axle] / tracks[axle] ** 2 - corner[axle]) / 2
            mat[i, i] = mat[j, j] = corner[axle] + bar
            mat[i, j] = mat[j, i] = -bar
    # Travel s = T q, q = (z, theta, phi, z_1..z_4): s_i = z_i - z - y_i phi + arm_i theta.
    travel = np.zeros((4, 7))
    travel[:, 0], travel[:, 1], travel[:, 2] = -1.0, arm, -y
    travel[:, 3:] = np.eye(4)
    stiffness = travel.T @ ks @ travel
    damping = travel.T @ cs @ travel
    stiffness[2, 2] -= ms * GRAVITY * h
    stiffness[3:, 3:] += s.tyre_vertical_stiffness * np.eye(4)
    damping[3:, 3:] += s.tyre_vertical_damping * np.eye(4)
    mass = np.diag([ms, s.pitch_inertia, b.roll_inertia - (ms * h) ** 2 / m, *mu])
    # Free lateral motion: a_y = m_s h phi''/m, which loads each wheel by
    # m_u a_y (h_u - h_rc) / y_i (unsprung inertia less the links' share of it).
    rc = np.array([b.roll_centre_height_front] * 2 + [b.roll_centre_height_rear] * 2)
    mass[3:, 2] = -mu * (ms * h / m) * (t.effective_radius - rc) / y
    a = np.block([[np.zeros((7, 7)), np.eye(7)],
                  [-np.linalg.solve(mass, stiffness), -np.linalg.solve(mass, damping)]])
    return np.linalg.eigvals(a)


def _by_frequency(eigenvalues: np.ndarray) -> list[tuple[float, float]]:
    """(natural frequency Hz, damping ratio) of each oscillatory mode, ascending."""
    modes = sorted({(round(abs(e), 6), e) for e in eigenvalues if e.imag > 1e-6})
    return [(abs(e) / (2 * math.pi), -e.real / abs(e)) for _, e in modes]


def test_springs_bars_and_dampers_make_up_table_1_roll_stiffness_and_damping(vehicle, settings):
    s = Suspension(vehicle, settings)
    roll, rate = 0.02, 0.1
    # Pure suspension roll: body rolled, wheels on the road; gravity and inertia taken out.
    state = np.zeros(14)
    state[2], state[9] = roll, rate
    _set(s, state)
    s.step(1e-9, [0.0] * 4, 0.0, 0.0)
    m, ms, h = s.mass, s.sprung_mass, s.roll_lever
    inertia = s.params.roll_inertia - (ms * h * math.cos(roll)) ** 2 / m
    moment = s.roll_accel * inertia - ms * GRAVITY * h * math.sin(roll)
    k, c = vehicle.suspension.roll_stiffness, vehicle.suspension.roll_damping
    assert moment == pytest.approx(-(k * math.sin(roll) + c * rate * math.cos(roll)), rel=1e-6)
    # The corner dampers alone give 79 % of C; the bars' damping is the rest.
    b, sp = vehicle.body, vehicle.suspension
    dampers = (sp.heave_damping_front * b.track_front**2 + sp.heave_damping_rear
               * b.track_rear**2) / 2
    assert 0.7 < dampers / c < 0.9


def test_ride_and_roll_modes_match_the_linear_model(vehicle, settings):
    plant, reference = _by_frequency(_plant_modes(vehicle, settings)), \
        _by_frequency(_reference_modes(vehicle))
    assert len(plant) == len(reference) == 7
    print("\nmode  Hz (plant / reference)   damping ratio (plant / reference)")
    for (f, z), (fr, zr) in zip(plant, reference, strict=True):
        print(f"      {f:6.3f} / {fr:6.3f}          {z:.4f} / {zr:.4f}")
    for (f, z), (fr, zr) in zip(plant, reference, strict=True):
        # Symplectic Euler at h = 1 ms with damping taken at the step's start: errors in
        # frequency and damping ratio of order zeta w h (0.2 % for the body modes, 2-3 % for
        # wheel hop at 67 rad/s and zeta 0.4); 0.3 % for the body, 1.2 zeta w h for the wheels.
        bound = max(0.003, 1.2 * zr * 2 * math.pi * fr * 1e-3)
        assert f == pytest.approx(fr, rel=bound)
        assert z == pytest.approx(zr, rel=bound)
    # The three body modes: roll first (series tyres soften it), then the two ride modes.
    roll_f, roll_z = plant[0]
    assert 0.8 < roll_f < 1.0 and 0.15 < roll_z < 0.23  # rigid tyres: 0.95 Hz, 0.23
    # Ride, per corner by hand: sprung corner mass on spring and tyre in series; the damper
    # spans the spring only, so it sees the share e = k_t/(k + k_t) of the body's motion and
    # damps as c e^2. (Heave and pitch couple the corners; the pitch inertia is 1.14 x m_s a b,
    # so each ride mode sits within a few % of one axle's corner value.)
    s = Suspension(vehicle, settings)
    hand = []
    for axle, (k, c) in enumerate(((vehicle.suspension.spring_rate_front,
                                    vehicle.suspension.heave_damping_front),
                                   (vehicle.suspension.spring_rate_rear,
                                    vehicle.suspension.heave_damping_rear))):
        corner_mass = s.static_loads[2 * axle] / GRAVITY - s.params.unsprung[2 * axle]
        kt = vehicle.suspension.tyre_vertical_stiffness
        rate, share = k * kt / (k + kt), kt / (k + kt)
        hand.append((math.sqrt(rate / corner_mass) / (2 * math.pi),
                     c * share**2 / (2 * math.sqrt(rate * corner_mass))))
    print(f"ride by hand: front {hand[0][0]:.3f} Hz zeta {hand[0][1]:.3f}, "
          f"rear {hand[1][0]:.3f} Hz zeta {hand[1][1]:.3f}")
    ride = sorted(plant[1:3])
    for (f, z), (fh, zh) in zip(ride, sorted(hand), strict=True):
        assert f == pytest.approx(fh, rel=0.06)
        assert z == pytest.approx(zh, rel=0.1)
    # Wheel hop: ~11 Hz on tyre + spring + bar.
    assert all(9.0 < f < 13.0 for f, _ in plant[3:])


def test_static_loads_follow_the_lever_rule(vehicle, settings):
    plant = Plant(vehicle, settings)
    plant.step(3.0)  # at rest
    loads = plant.body.loads
    # Only the tyre data's S_Hx offset (PHX1: a force at zero slip, held by the relaxed slip
    # at standstill) moves anything: millinewtons and a fraction of a millimetre.
    assert sum(loads) == pytest.approx(vehicle.body.mass * GRAVITY, abs=0.05)
    assert loads == pytest.approx(vehicle.static_wheel_loads(), abs=0.05)
    assert max(abs(t) for t in plant.body.suspension.travel) < 1e-3


def test_longitudinal_transfer_uses_the_whole_cars_cog(vehicle, settings):
    plant = Plant(vehicle, settings)
    plant.body.reset(10.0)
    torque = 400.0
    for _ in range(300):  # 3 s of constant drive: pitch settles (1.3 Hz, damped)
        plant.apply_motor_commands((torque,) * 4, CommandState.ACTIVE)
        plant.step(0.01)
    body = plant.body
    ax = body.long_accel
    drag = body.drag_coefficient * body.vx**2
    b = vehicle.body
    # (m a_x h_cg + drag h_s) / L, h_cg the whole car's CoG, h_s the sprung mass's.
    transfer = (body.mass * ax * vehicle.cg_height + drag * b.cg_height) / b.wheelbase
    static = vehicle.static_wheel_loads()
    rear = body.loads[2] + body.loads[3] - static[2] - static[3]
    assert ax > 1.0
    assert rear == pytest.approx(transfer, rel=0.01)
    assert vehicle.cg_height == pytest.approx(0.642, abs=1e-3)


def _run(direction: str, speed: float, manoeuvre: str = "fishhook") -> list[tuple[float, ...]]:
    from fwid.config.vehicle import load_vehicle
    from fwid.plant_emulator.settings import load_plant_settings

    vehicle, settings = load_vehicle(), load_plant_settings()
    plant = Plant(vehicle, settings, load_scaled_manoeuvre(
        manoeuvre, vehicle, settings, entry_speed_kph=speed, direction=direction))
    out = []
    while not plant.finished() and plant.time < 30.0:
        plant.apply_motor_commands(plant.driver_request_torques(), CommandState.PASSIVE)
        plant.step(0.01)
        b = plant.body
        out.append((b.yaw_rate, b.roll, *b.loads, *b.suspension.lift_heights))
    return out


# The quasi-static plant with the tyre data on all four corners missed by 3-55 % of the peak
# (sideslip, 65 km/h fishhook); mirrored tyres meet to rounding (1e-15).
@pytest.mark.parametrize(("manoeuvre", "speed"), [("fishhook", 50.0), ("fishhook", 70.0),
                                                  ("sine_with_dwell", 80.0), ("iso3888_2", 45.0)])
def test_left_and_right_runs_mirror_each_other(manoeuvre, speed):
    left = np.array(_run("left", speed, manoeuvre))
    right = np.array(_run("right", speed, manoeuvre))
    assert left.shape == right.shape
    mirror = right.copy()
    mirror[:, 0:2] *= -1.0  # yaw rate, roll
    mirror[:, 2:6] = right[:, [3, 2, 5, 4]]  # loads FL<->FR, RL<->RR
    mirror[:, 6:10] = right[:, [7, 6, 9, 8]]
    for column, name in ((0, "yaw rate"), (1, "roll")):
        peak = np.max(np.abs(left[:, column]))
        assert np.max(np.abs(left[:, column] - mirror[:, column])) < 0.01 * peak, name
    peak = np.max(np.abs(left[:, 2:6]))
    assert np.max(np.abs(left[:, 2:6] - mirror[:, 2:6])) < 0.01 * peak, "loads"


def test_a_tipping_car_lifts_its_inner_wheels_off_the_road():
    run = np.array(_run("left", 70.0))
    loads, lift = run[:, 2:6], run[:, 6:10]
    # Left first, then the countersteer to the right: the right wheels lift.
    both = (loads[:, 1] <= 1.0) & (loads[:, 3] <= 1.0)
    assert both.any()
    assert np.all(lift[loads > 1.0] == 0.0)  # a loaded tyre touches the road
    assert np.max(np.minimum(lift[:, 1], lift[:, 3])) > 0.0
