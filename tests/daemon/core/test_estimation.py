"""Estimators on plant-emulator data with ground truth (the plant is an independent model:
its own MF tyres, load transfer with lift, motors, sensor noise and quantisation).

Accuracy reached on the rigid-tyre plant before issue 12 (seed 3, passive vehicle, samples
with true vx > 5 m/s), the limits asserted with margin (the compliant-tyre plant's figures are
at the fishhook tests below):
- 65 km/h fishhook (up to 17 deg sideslip, two-wheel lift): vx RMS 0.03 m/s, vy RMS 0.23 m/s
  (max 0.5), roll RMS 0.02 deg, wheel load RMS 130 N, LTR RMS 0.017, mu RMS 0.02;
- same, suspension sensors invalid (IMU + model): roll RMS 0.44 deg, loads RMS 350 N, LTR RMS
  0.055;
- full throttle from rest at mu 0.3 (all four wheels spinning): vx RMS 0.19 m/s, max 0.30.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fwid.config.vehicle import GRAVITY, load_vehicle
from fwid.daemon.core.controller import StabilityController
from fwid.daemon.core.estimation.estimator import StateEstimator
from fwid.daemon.core.estimation.roll import (
    RollEstimator,
    RollResponse,
    TyreCompliance,
    roll_from_displacements,
)
from fwid.daemon.core.estimation.velocity import LongitudinalVelocityEstimator
from fwid.daemon.core.estimation.vertical_loads import LIFT_LOAD_SHARE
from fwid.daemon.core.estimation.wheel_forces import rolling_resistance_moment
from fwid.daemon.core.measurements import InputValidity, Measurements
from fwid.daemon.core.tuning import load_tuning
from fwid.daemon.core.vehicle_model import VehicleModel


def run_estimator(to_measurements, manoeuvre: str, friction_scale: float = 1.0,
                  suspension: bool = True, entry_speed_kph: float | None = None):
    """Errors against the plant's truth; a manoeuvre scaled by the 0.3 g angle takes it from
    the dry road (as the grid does: on mu 0.3 the car never reaches 0.3 g). ``mu_steered`` counts
    from 0.3 s after the handwheel first passes 10 deg (before it mu is unobservable)."""
    from fwid.plant_emulator.plant import Plant
    from fwid.plant_emulator.reference import load_scaled_manoeuvre
    from fwid.plant_emulator.settings import load_plant_settings

    vehicle = load_vehicle()
    dry = load_plant_settings()
    settings = dataclasses.replace(dry, mismatch=dataclasses.replace(
        dry.mismatch, friction_scale=friction_scale))
    controller = StabilityController(vehicle, load_tuning())
    plant = Plant(vehicle, settings, load_scaled_manoeuvre(
        manoeuvre, vehicle, dry, entry_speed_kph=entry_speed_kph), seed=3)
    validity = InputValidity(suspension=suspension)
    errors: dict[str, list[float]] = {k: [] for k in ("vx", "vy", "roll", "fz", "ltr", "mu",
                                                      "mu_steered")}
    spin = 0.0
    steered_from = np.inf
    while not plant.finished():
        plant.step(0.01)   # the plant is the passive vehicle (commands not applied)
        m = to_measurements(plant.time, plant.sensor_signals(), validity)
        _, s = controller.step(m)
        truth = plant.truth_signals()
        motion, events = truth["RIG_TRUTH_MOTION"], truth["RIG_TRUTH_EVENTS"]
        if motion["TRUE_VX"] <= 5.0:
            continue
        errors["vx"].append(s.vx - motion["TRUE_VX"])
        errors["vy"].append(s.vy - motion["TRUE_VY"])
        errors["roll"].append(s.roll - motion["TRUE_ROLL"])
        errors["fz"].extend(np.subtract(s.fz, plant.body.loads))
        errors["ltr"].append(s.ltr_now - events["TRUE_LTR"])
        errors["mu"].append(s.mu - events["TRUE_MU"])
        if abs(m.steering_wheel_angle) > np.radians(10.0):
            steered_from = min(steered_from, plant.time + 0.3)
        if plant.time >= steered_from:
            errors["mu_steered"].append(s.mu - events["TRUE_MU"])
        wheel_min = min(m.wheel_speeds) * vehicle.tyre.effective_radius
        spin = max(spin, wheel_min - motion["TRUE_VX"])
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in errors.items() if v}
    peak = {k: float(np.max(np.abs(v))) for k, v in errors.items() if v}
    return rms, peak, spin


@pytest.fixture(scope="module")
def fishhook(to_measurements):
    return run_estimator(to_measurements, "fishhook")


# Issue 12's plant rolls on compliant tyres (the truth is the body's roll over the road; the
# displacement sensors see the springs' share), its links jack the body and the loads follow
# corner dynamics. Measured there (seed 3) with the tyres' share and the links' jacking in the
# estimator and the EKF's tyres at the steer they see: road roll RMS 0.063 deg (before 1.18),
# loads RMS 115 N (before 444), vx RMS 0.023 m/s (peak 0.074), vy RMS 0.22 m/s, LTR RMS
# 0.015, mu RMS 0.027 (before 0.085). The limits are those of the rigid-tyre plant.
def test_fishhook_estimates(fishhook):
    rms, peak, _ = fishhook
    assert rms["vx"] < 0.08 and peak["vx"] < 0.4
    assert rms["vy"] < 0.35
    assert rms["roll"] < np.radians(0.1)
    assert rms["fz"] < 250.0
    assert rms["ltr"] < 0.035
    assert rms["mu"] < 0.05


# Left at the rigid-tyre plant's limits (seed 3): the LTR peak error 0.142 comes at the
# touchdown of a lifted wheel (its tyre load rises with the unsprung mass's impact before the
# spring moves), vy peaks at 0.82 m/s just after it.
@pytest.mark.xfail(strict=True, reason="issue 13: LTR peak error 0.142 at a wheel's touchdown, "
                   "vy peak 0.82 m/s on the issue-12 plant")
def test_fishhook_sideslip_and_ltr_peaks(fishhook):
    _, peak, _ = fishhook
    assert peak["vy"] < 0.8
    assert peak["ltr"] < 0.12


# Without the displacements the roll is the gyro leaking toward the road roll of eq. (4)'s
# response to the measured a_y: road roll RMS 0.56 deg (1.19 before the tyres' share, 0.74 with
# the steady roll as the target), loads RMS 559 N (844, 658), LTR RMS 0.074 (0.113, 0.100).
@pytest.fixture(scope="module")
def fishhook_without_suspension(to_measurements):
    return run_estimator(to_measurements, "fishhook", suspension=False)


def test_fishhook_without_suspension_sensors_degrades_gracefully(fishhook_without_suspension):
    rms, _, _ = fishhook_without_suspension
    assert rms["roll"] < np.radians(0.8)
    assert rms["fz"] < 600.0
    assert rms["ltr"] < 0.09


# vx RMS 0.020 m/s (0.023 with the displacements). Before the single wheel's gate 0.102: 0.029
# outside the two-wheel lift, 0.235 in it, where the model's loads read the lifted wheels at
# 0.5-3.3 kN (its roll lags the lifting body) and their free-spinning speeds were trusted.
def test_fishhook_without_suspension_sensors_keeps_the_speed(fishhook_without_suspension):
    rms, _, _ = fishhook_without_suspension
    assert rms["vx"] < 0.08


def test_low_friction_fishhook_finds_the_road_friction_and_the_sign_of_vy(to_measurements):
    """mu 0.3 road, the fishhook at 35 km/h (its steer saturates the tyres at once; the grid's
    regressions were there). With the lateral acceleration as its only measurement the EKF kept
    mu near 0.8 and explained the small a_y by a vy of the wrong sign (-0.9 against +0.7 m/s in
    the controlled run); the yaw acceleration fixes the front/rear split. Measured (seed 3,
    passive): mu RMS 0.013 from 0.3 s after the steer starts, vy RMS 0.075 m/s, max 0.35; with
    a_y alone 0.58 and 0.24 m/s, max 0.50."""
    rms, peak, _ = run_estimator(to_measurements, "fishhook", friction_scale=0.3,
                                 entry_speed_kph=35.0)
    assert rms["mu_steered"] < 0.1
    assert rms["vy"] < 0.2 and peak["vy"] < 0.5


def test_vx_robust_to_all_wheels_spinning_on_low_mu(to_measurements):
    rms, peak, spin = run_estimator(to_measurements, "straight_acceleration",
                                    friction_scale=0.3)
    assert spin > 0.5   # even the slowest wheel ran > 0.5 m/s faster than the car (slip > 5 %)
    assert rms["vx"] < 0.35 and peak["vx"] < 0.6


def test_eq20_takes_the_wheels_spin_up_torque_out_of_the_motor_torque(vehicle):
    """Eq. (20) by hand: a wheel accelerating at a constant rate with a constant motor torque
    passes Fx = (T - f_rr Fz r - I_w omega_dot) / r to the road once the derivative filter has
    settled (a ramp's filtered backward difference converges to its slope)."""
    from fwid.daemon.core.estimation.wheel_forces import LongitudinalForceEstimator

    estimator = LongitudinalForceEstimator(vehicle, accel_filter_time=0.02)
    dt, alpha, torque, fz = 0.01, 40.0, 600.0, 6000.0
    for k in range(100):   # 1 s, 50 filter time constants
        omega = 30.0 + alpha * k * dt
        fx, accel = estimator.update((omega,) * 4, (torque,) * 4, (fz,) * 4, k * dt)
    r, inertia = vehicle.tyre.effective_radius, vehicle.motor.wheel_spin_inertia
    assert accel == pytest.approx((alpha,) * 4, rel=1e-6)
    expected = (torque - vehicle.tyre.rolling_resistance * fz * r - inertia * alpha) / r
    assert fx == pytest.approx((expected,) * 4, rel=1e-6)
    assert inertia * alpha / r > 100.0   # N: the term is not lost in the tolerance


def yaw_rate_errors(friction_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fused - true, gyro - true, true yaw rate) through the passive 65 km/h fishhook (seed 3),
    samples with true vx > 5 m/s."""
    from fwid.plant_emulator.plant import Plant
    from fwid.plant_emulator.reference import load_scaled_manoeuvre
    from fwid.plant_emulator.settings import load_plant_settings

    from .conftest import measurements_from_signals

    vehicle = load_vehicle()
    dry = load_plant_settings()
    settings = dataclasses.replace(dry, mismatch=dataclasses.replace(
        dry.mismatch, friction_scale=friction_scale))
    controller = StabilityController(vehicle, load_tuning())
    plant = Plant(vehicle, settings, load_scaled_manoeuvre("fishhook", vehicle, dry), seed=3)
    fused, gyro, true = [], [], []
    while not plant.finished():
        plant.step(0.01)
        m = measurements_from_signals(plant.time, plant.sensor_signals())
        controller.step(m)
        if plant.truth_signals()["RIG_TRUTH_MOTION"]["TRUE_VX"] > 5.0:
            fused.append(controller.estimator.yaw_rate.value)
            gyro.append(m.yaw_rate)
            true.append(plant.body.yaw_rate)
    true_rate = np.array(true)
    return np.array(fused) - true_rate, np.array(gyro) - true_rate, true_rate


def test_fused_yaw_rate_is_quieter_than_the_gyro_and_does_not_lag_it():
    """The gyro fused with eq. (3)'s yaw acceleration against the plant's true yaw rate, through
    the fishhook (yaw rate up to 0.6 rad/s, tyres saturated, two wheels lifted): its tick-to-tick
    noise is below the gyro's, and its error stays small where the yaw rate moves fastest.
    Measured (seed 3): tick-to-tick change of the error 0.0012 rad/s RMS (gyro 0.0028); error
    RMS 0.0025 rad/s (gyro 0.0020: the model's yaw-moment error x tau), at most 0.0094 where
    |yaw acceleration| > 1 rad/s^2. Without the model's yaw acceleration (a 0.02 s low pass)
    0.009 and 0.034; with its sign flipped 0.017 and 0.065."""
    fused, gyro, true = yaw_rate_errors()
    assert np.max(np.abs(true)) > 0.5
    assert np.sqrt(np.mean(np.diff(fused) ** 2)) < 0.6 * np.sqrt(np.mean(np.diff(gyro) ** 2))
    assert np.sqrt(np.mean(fused ** 2)) < 0.005
    fast = np.abs(np.gradient(true, 0.01)) > 1.0
    assert fast.sum() > 20
    assert np.max(np.abs(fused[fast])) < 0.02


def test_each_wheel_speed_is_moved_to_the_cog_by_rigid_body_kinematics(vehicle):
    """Wheel speeds made from a known rigid-body motion (vx, vy, yaw rate, front steer) with no
    tyre force (the slip of zero force): every wheel's reference speed is the body's vx. A
    wheel's contact point moves at (vx - r y_i, vy + r x_i); a front wheel rolls along its
    plane, turned by delta; y_i is + to the left (FL, RL), x_i + to the front."""
    from fwid.daemon.core.vehicle_model import VehicleModel

    tuning = load_tuning().estimation
    estimator = LongitudinalVelocityEstimator(vehicle, VehicleModel(vehicle).tyre, tuning)
    body, radius = vehicle.body, vehicle.tyre.effective_radius
    vx, vy, r, delta = 20.0, 0.6, 0.5, 0.08
    slip = estimator.tyre.slip_from_force(0.0, 4000.0, 1.0)   # MF's horizontal shift, ~0.3 %
    positions = ((body.cg_to_front_axle, body.track_front / 2),
                 (body.cg_to_front_axle, -body.track_front / 2),
                 (-body.cg_to_rear_axle, body.track_rear / 2),
                 (-body.cg_to_rear_axle, -body.track_rear / 2))
    speeds = []
    for i, (x_i, y_i) in enumerate(positions):
        u, w = vx - r * y_i, vy + r * x_i
        steer = delta if i < 2 else 0.0
        speeds.append((u * math.cos(steer) + w * math.sin(steer)) * (1.0 + slip) / radius)
    assert max(speeds) - min(speeds) > 0.5 / radius     # the corners really differ
    refs = estimator.wheel_reference_speeds(tuple(speeds), (0.0,) * 4, (4000.0,) * 4, 1.0,
                                            delta, vy, r)
    assert refs == pytest.approx([vx] * 4, abs=1e-9)


FUSION_TIME, LEAK_TIME, STEP = 0.05, 0.8, 0.01


def roll_estimator(vehicle):
    return RollEstimator(vehicle, VehicleModel(vehicle), FUSION_TIME, LEAK_TIME)


def test_the_tyres_lean_each_axle_by_its_load_difference_over_k_t_t(vehicle):
    """Right tyres compressed by dF / k_t more than the left ones lean the axle by
    dF / (k_t t), right side down (roll +); the tyre roll is the mean of the axles."""
    tyres = TyreCompliance(vehicle, VehicleModel(vehicle))
    k_t, body = vehicle.suspension.tyre_vertical_stiffness, vehicle.body
    front, rear = 3000.0, 1000.0   # N, right minus left
    loads = (4000.0, 4000.0 + front, 5000.0, 5000.0 + rear)
    assert tyres.roll(loads) == pytest.approx(
        0.5 * (front / (k_t * body.track_front) + rear / (k_t * body.track_rear)), rel=1e-12)


def test_the_road_roll_of_the_model_is_its_suspension_roll_plus_the_tyres(vehicle):
    """``road_roll`` against the tyre roll of the model's own loads (``wheel_loads``, all
    four wheels on the road), and ``suspension_roll`` its inverse."""
    model = VehicleModel(vehicle)
    tyres = TyreCompliance(vehicle, model)
    for roll, ay in ((0.02, 3.0), (-0.01, -2.0), (0.0, 4.0), (0.03, 0.0)):
        expected = roll + tyres.roll(model.wheel_loads(roll, 0.0, ay, 0.0))
        assert tyres.road_roll(roll, ay) == pytest.approx(expected, rel=1e-12)
        assert tyres.suspension_roll(expected, ay) == pytest.approx(roll, abs=1e-15)
    assert tyres.road_roll(0.02, 0.0) > 0.02 * 1.1   # the tyres add ~20 % (plant: ~18 %)


def test_roll_is_pulled_toward_the_springs_and_tyres(vehicle):
    """With zero gyro rate the complementary filter closes the gap to the displacements' roll
    plus the tyres' by dt / tau per step; the suspension roll is the road roll less the
    tyres'."""
    before = (0.0, 0.004, -0.002, 0.006)         # m, right side down: roll > 0
    after = (0.003, -0.001, 0.002, 0.0)          # m, left side down
    loads = (5000.0, 6000.0, 4000.0, 4600.0)     # N, all well on the road
    estimator = roll_estimator(vehicle)
    tyres = estimator.tyres.roll(loads)
    start = roll_from_displacements(before, vehicle) + tyres
    road, suspension = estimator.update(0.0, before, loads, STEP)
    assert (road, suspension) == pytest.approx((start, start - tyres), rel=1e-12)
    target = roll_from_displacements(after, vehicle) + tyres
    for k in range(1, 6):
        road, suspension = estimator.update(0.0, after, loads, STEP)
        assert road == pytest.approx(target + (start - target) * (1.0 - STEP / FUSION_TIME) ** k,
                                     rel=1e-12)
        assert suspension == pytest.approx(road - tyres, rel=1e-12)
    assert estimator.road_roll == road
    estimator.reset()
    assert estimator.road_roll is None


def test_with_a_wheel_off_the_road_the_gyro_alone_carries_the_roll(vehicle):
    """A wheel whose load reads below LIFT_LOAD_SHARE of its static load may hang in the air:
    the road roll follows the gyro only, the suspension roll is the displacements'."""
    estimator = roll_estimator(vehicle)
    displacement = (-0.03, 0.03, -0.03, 0.03)
    static = VehicleModel(vehicle).params.static_loads
    lifted = (0.5 * LIFT_LOAD_SHARE * static[0], 9000.0, 3000.0, 8000.0)
    start, _ = estimator.update(0.0, displacement, lifted, STEP)
    rate = 0.2   # rad/s
    road, suspension = estimator.update(rate, displacement, lifted, STEP)
    assert road == pytest.approx(start + rate * STEP, rel=1e-12)
    assert suspension == pytest.approx(roll_from_displacements(displacement, vehicle),
                                       rel=1e-12)
    touching = (1.5 * LIFT_LOAD_SHARE * static[0], *lifted[1:])
    road, _ = estimator.update(0.0, displacement, touching, STEP)   # pulled again
    measured = roll_from_displacements(displacement, vehicle) + estimator.tyres.roll(touching)
    assert road == pytest.approx(start + rate * STEP + (measured - start - rate * STEP)
                                 * STEP / FUSION_TIME, rel=1e-12)


def test_without_suspension_the_roll_leaks_toward_the_models_response(vehicle):
    """The target is the road roll of eq. (4)'s response to a_y: it starts at the steady roll
    and then follows the model's own roll dynamics."""
    estimator = roll_estimator(vehicle)
    model = VehicleModel(vehicle)
    ay = -4.0
    steady = model.steady_roll(ay)
    road, suspension = estimator.update_without_suspension(0.0, ay, STEP)
    target = estimator.tyres.road_roll(steady, ay)
    assert (road, suspension) == pytest.approx((target, steady), rel=1e-12)
    response = RollResponse(model)
    response.step(ay, STEP)
    rate = 0.2                                   # rad/s
    road, _ = estimator.update_without_suspension(rate, 1.5 * ay, STEP)
    target = estimator.tyres.road_roll(response.step(1.5 * ay, STEP), 1.5 * ay)
    integrated = estimator.tyres.road_roll(steady, ay) + rate * STEP
    assert road == pytest.approx(integrated + STEP / LEAK_TIME * (target - integrated),
                                 rel=1e-12)


def test_eq4_response_settles_at_the_steady_roll_with_the_models_damped_frequency(vehicle):
    """A step of a_y from a level body: the roll overshoots and settles at the small-angle
    steady roll m_s h a_y / (K - m_s h g); its first peak comes at pi / omega_d, omega_d the
    damped frequency of I phi'' + C phi' + (K - m_s h g) phi = m_s h a_y."""
    model = VehicleModel(vehicle)
    p = model.params
    response = RollResponse(model)
    response.follow(0.0, 0.0)
    ay, dt = 3.0, 0.001
    trace = [response.step(ay, dt) for _ in range(8000)]   # 8 s
    steady = model.steady_roll(ay)
    assert trace[-1] == pytest.approx(steady, rel=2e-3)
    stiffness = p.roll_stiffness - p.roll_mass * p.h * GRAVITY
    omega_n = math.sqrt(stiffness / p.roll_inertia)
    zeta = p.roll_damping / (2.0 * math.sqrt(stiffness * p.roll_inertia))
    omega_d = omega_n * math.sqrt(1.0 - zeta * zeta)
    peak = int(np.argmax(trace[:4000]))
    assert peak * dt == pytest.approx(math.pi / omega_d, rel=0.03)
    assert trace[peak] == pytest.approx(steady * (1.0 + math.exp(-zeta * math.pi
                                                                  / math.sqrt(1 - zeta**2))),
                                        rel=0.03)


def test_a_wheel_that_may_be_off_the_road_gives_no_speed(vehicle, tuning):
    """A lifted wheel spins free of the road: with its load below LIFT_LOAD_SHARE of static
    its (wrong) speed is left out, the others correct vx."""
    estimator = LongitudinalVelocityEstimator(vehicle, VehicleModel(vehicle).tyre,
                                              tuning.estimation)
    radius, vx = vehicle.tyre.effective_radius, 20.0
    static = vehicle.static_wheel_loads()
    loads = (LIFT_LOAD_SHARE * static[0] * 0.9, 6000.0, 5000.0, 5000.0)
    slip = [1.0 + estimator.tyre.slip_from_force(0.0, f, 1.0) for f in loads]
    speeds = tuple((vx + (3.0 if i == 0 else 0.0)) * slip[i] / radius for i in range(4))
    estimator.update(speeds, (0.0,) * 4, (0.0,) * 4, loads, 1.0, 0.0, 0.0, 0.0, 0.0, STEP)
    estimator.vx = vx - 0.2   # a start that the three others correct
    updated = estimator.update(speeds, (0.0,) * 4, (0.0,) * 4, loads, 1.0, 0.0, 0.0, 0.0,
                               0.0, STEP)
    assert estimator.wheels_used == 3
    assert vx - 0.2 < updated <= vx + 1e-9


def test_rolling_resistance_opposes_the_rotation_and_fades_linearly_through_standstill(vehicle):
    fz = 4000.0
    full = vehicle.tyre.rolling_resistance * fz * vehicle.tyre.effective_radius   # f_rr Fz r
    assert rolling_resistance_moment(fz, 40.0, vehicle) == pytest.approx(full)
    assert rolling_resistance_moment(fz, -40.0, vehicle) == pytest.approx(-full)   # reversing
    assert rolling_resistance_moment(fz, 0.5, vehicle) == pytest.approx(0.5 * full)
    assert rolling_resistance_moment(fz, -0.25, vehicle) == pytest.approx(-0.25 * full)
    assert rolling_resistance_moment(fz, 0.0, vehicle) == 0.0


ALL_VALID = InputValidity()


def _steady_turn(time: float, validity: InputValidity = ALL_VALID) -> Measurements:
    """A left turn at about 20 m/s, 0.3 rad/s, 5 m/s^2, rolled right side down by the springs."""
    return Measurements(time=time, wheel_speeds=(54.5, 56.5, 54.5, 56.5),
                        motor_torques=(80.0, 120.0, 80.0, 120.0),
                        suspension_displacements=(-0.006, 0.009, -0.005, 0.008), yaw_rate=0.3,
                        lateral_accel=5.0, longitudinal_accel=0.2, roll_rate=0.01,
                        steering_wheel_angle=0.9, steering_wheel_rate=0.0, accel_pedal=0.2,
                        brake_pedal=0.0, enable_request=True, validity=validity)


def _estimator(vehicle) -> StateEstimator:
    return StateEstimator(vehicle, VehicleModel(vehicle), load_tuning().estimation)


def _estimate_after(vehicle, ticks: int, validity: InputValidity = ALL_VALID, **changes):
    """The estimator and its last estimate after ``ticks`` of the steady turn (its fields
    ``changes`` replaced)."""
    estimator = _estimator(vehicle)
    for k in range(ticks):
        measured = dataclasses.replace(_steady_turn(k * STEP, validity), **changes)
        estimate = estimator.update(measured, STEP)
    return estimator, estimate


def test_the_estimate_is_assembled_from_its_parts_as_defined(vehicle):
    """The derived outputs against their definitions, from the estimate's own states: a_y,kin
    = a_y - g sin(roll over the road), LTR = (right - left) / total load, the rear slip angle of
    eq. (12) (vy - l_r r) / vx, the sideslip atan2(vy, vx); in a left turn vy, roll, LTR are
    signed."""
    _, est = _estimate_after(vehicle, 60)
    vx, vy, r, roll = est.state[0], est.state[1], est.state[2], est.state[3]
    assert vx > 15.0 and abs(vy) > 0.05 and r > 0.2 and roll > 0.005
    assert est.road_roll > roll   # the tyres lean too
    assert est.ay_kin == pytest.approx(5.0 - GRAVITY * math.sin(est.road_roll), rel=1e-12)
    fz = est.fz
    assert est.ltr_now == pytest.approx((fz[1] + fz[3] - fz[0] - fz[2]) / sum(fz), rel=1e-12)
    assert est.ltr_now > 0.1                   # a left turn loads the right wheels
    lr = vehicle.body.cg_to_rear_axle
    assert est.rear_slip_angle == pytest.approx(math.atan((vy - lr * r) / vx), rel=1e-12)
    assert est.sideslip == pytest.approx(math.atan2(vy, vx), rel=1e-12)
    assert est.delta == pytest.approx(0.9 / vehicle.driveline.steering_ratio, rel=1e-12)
    assert est.loads_from_suspension


def test_without_suspension_the_loads_come_from_the_model_at_the_estimated_roll(vehicle):
    no_suspension = InputValidity(suspension=False)
    estimator, est = _estimate_after(vehicle, 60, no_suspension)
    assert not est.loads_from_suspension
    expected = estimator.model.wheel_loads(est.state[3], 0.01, est.ay_kin, 0.2)
    assert est.fz == pytest.approx(expected, rel=1e-12)
    _, with_springs = _estimate_after(vehicle, 60)
    assert est.state[3] != pytest.approx(with_springs.state[3], rel=1e-3)   # steady roll, not S


def test_the_sideslip_filter_models_the_steer_the_relaxed_tyres_see(vehicle):
    """While the handwheel turns, the EKF's tyre model takes the steer of sigma_y / vx ago
    (the tyres' lateral slip lags through their relaxation length): at a reversal the model
    without it led the measured yaw acceleration by ~40 ms at 40 km/h and the filter read the
    difference as a friction drop (mu 0.90 -> 0.61 on a dry road, the controlled fishhook)."""
    rate = 6.0   # rad/s at the handwheel
    estimator, _ = _estimate_after(vehicle, 5, steering_wheel_rate=rate)
    seen = []
    linearise = estimator.model.linearise

    def spy(x, u, delta, fz, mu):
        seen.append((x[0], delta))
        return linearise(x, u, delta, fz, mu)

    estimator.model.linearise = spy
    estimator.update(dataclasses.replace(_steady_turn(5 * STEP), steering_wheel_rate=rate), STEP)
    (vx, delta), = seen
    ratio = vehicle.driveline.steering_ratio
    lag = vehicle.tyre.relaxation_length_y / vx
    assert delta == pytest.approx(0.9 / ratio - lag * rate / ratio, rel=1e-12)
    assert delta < 0.9 / ratio   # turning further: the tyres see less of it yet


def test_invalid_torque_feedback_counts_as_zero_torque(vehicle):
    """Eq. (20) without the inverters' feedback: the forces of zero motor torque, not the
    stale values in the frame."""
    _, stale = _estimate_after(vehicle, 3, InputValidity(motor_torques=False))
    _, reference = _estimate_after(vehicle, 3, motor_torques=(0.0,) * 4)
    assert stale.fx == pytest.approx(reference.fx, rel=1e-12)
    assert all(f < 0.0 for f in stale.fx)     # rolling resistance only: a retarding force


def test_without_suspension_the_roll_follows_eq4s_response_to_the_kinematic_a_y(vehicle):
    """Tick 1 starts at the road roll of the steady roll of a_y (no roll yet to take gravity's
    part out); tick 2 integrates the roll rate and leaks toward the road roll of eq. (4)'s
    response to a_y - g sin(roll_1). The model's roll state is the suspension's share."""
    leak_time = load_tuning().estimation.roll_leak_time
    estimator = _estimator(vehicle)
    tyres = estimator.roll.tyres
    response = RollResponse(estimator.model)
    no_suspension = InputValidity(suspension=False)
    first = estimator.update(_steady_turn(0.0, no_suspension), STEP)
    roll_1 = tyres.road_roll(response.step(5.0, STEP), 5.0)
    assert first.road_roll == pytest.approx(roll_1, rel=1e-12)
    assert first.state[3] == pytest.approx(estimator.model.steady_roll(5.0), rel=1e-12)
    second = estimator.update(_steady_turn(STEP, no_suspension), STEP)
    ay = 5.0 - GRAVITY * math.sin(roll_1)
    target = tyres.road_roll(response.step(ay, STEP), ay)
    integrated = roll_1 + STEP * 0.01
    expected = integrated + STEP / leak_time * (target - integrated)
    assert second.road_roll == pytest.approx(expected, rel=1e-12)
    assert second.state[3] == pytest.approx(tyres.suspension_roll(expected, ay), rel=1e-12)


def test_at_standstill_there_is_no_slip_and_the_yaw_rate_is_the_gyros(vehicle):
    _, est = _estimate_after(vehicle, 5, wheel_speeds=(0.0,) * 4, lateral_accel=0.0)
    assert est.state[0] < 1.0
    assert est.fy == (0.0, 0.0, 0.0, 0.0) and est.state[1] == 0.0
    assert est.state[2] == pytest.approx(0.3, rel=1e-12)   # no model yaw acceleration fused
