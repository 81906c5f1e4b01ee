"""Supervisor formulas against hand computations and independent numerics; the mode decision
(Fig. 3) with hysteresis and minimum dwell on scripted sequences."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from fwid.config.vehicle import GRAVITY
from fwid.daemon.core.supervisor import (
    ControlMode,
    ModeSelector,
    References,
    Supervisor,
    desired_speed_rate,
    desired_yaw_rate,
    intervention_share,
    permitted_lateral_accel,
    ramp,
    slip_weight,
    stable_yaw_rate,
    usable_lateral_accel,
)
from fwid.daemon.core.vehicle_model import VehicleModel


@pytest.mark.parametrize("vx", [5.0, 12.0, 18.0, 30.0])
@pytest.mark.parametrize("delta", [0.002, 0.02, -0.05, 0.12])
def test_eq9_is_the_root_of_the_quadratic_understeer_relation(vehicle, vx, delta):
    """delta = L a_y / vx^2 + C a_y^2 (eq. 8), solved here with numpy.roots."""
    wheelbase, c_q = vehicle.body.wheelbase, 0.0008
    roots = np.roots([c_q, wheelbase / vx**2, -abs(delta)])
    ay = max(r.real for r in roots if abs(r.imag) < 1e-12)
    expected = math.copysign(min(ay, 1.0 * GRAVITY) / vx, delta)
    assert desired_yaw_rate(vx, delta, wheelbase, c_q, 1.0) == pytest.approx(expected, rel=1e-9)


def test_eq9_small_angle_limit_is_kinematic_yaw_rate(vehicle):
    wheelbase = vehicle.body.wheelbase
    assert desired_yaw_rate(10.0, 1e-4, wheelbase, 0.0008, 1.0) == pytest.approx(
        10.0 * 1e-4 / wheelbase, rel=1e-3)


def test_eq17_inverts_the_roll_moment_balance(vehicle):
    """Steady roll from the exact balance K phi = m_s a_y h cos phi + m_s g h sin phi (the
    sprung mass rolls; root found by bisection), LTR from eq. (15) plus the geometric part;
    eq. (17) must return a_y."""
    model = VehicleModel(vehicle)
    m, h, k = model.params.roll_mass, model.params.h, model.params.roll_stiffness
    for ay in (2.0, 5.0, 7.5):
        lo_, hi_ = 0.0, 0.5
        for _ in range(200):
            mid = 0.5 * (lo_ + hi_)
            if k * mid - m * ay * h * math.cos(mid) - m * GRAVITY * h * math.sin(mid) > 0:
                hi_ = mid
            else:
                lo_ = mid
        roll = 0.5 * (lo_ + hi_)
        ltr = model.load_transfer_ratio(roll, 0.0, ay)
        assert permitted_lateral_accel(ltr, roll, 20.0, 2.0, model) == pytest.approx(ay,
                                                                                   rel=1e-9)
    # ... and it never exceeds the measured a_y or 0.85 mu g.
    assert permitted_lateral_accel(0.9, 0.05, 3.0, 1.0, model) == 3.0
    assert permitted_lateral_accel(0.9, 0.05, 20.0, 0.5, model) == pytest.approx(
        0.85 * 0.5 * GRAVITY)


def test_eq12_and_eq13(vehicle):
    b_act, b_lim = math.radians(3), math.radians(6)
    assert slip_weight(math.radians(2), b_act, b_lim) == 0.0
    assert slip_weight(math.radians(-4.5), b_act, b_lim) == pytest.approx(0.5)
    assert slip_weight(math.radians(7), b_act, b_lim) == 1.0
    assert stable_yaw_rate(-5.0, 20.0, -0.5, 0.85, 1.0) == pytest.approx(-0.85 * 5.0 / 20.0)
    assert stable_yaw_rate(12.0, 20.0, 0.5, 0.85, 1.0) == pytest.approx(
        0.85 * 0.85 * GRAVITY / 20.0)


def test_eq13_never_asks_for_more_yaw_than_the_driver():
    """Handwheel back at zero with the car still turning (FMVSS 126 after COS): the driver's
    eq. (9) yaw rate is ~0, so is the stable one, whatever a_y and the sign of delta's noise."""
    assert stable_yaw_rate(6.0, 20.0, 0.05, 0.85, 1.0) == 0.05
    assert stable_yaw_rate(6.0, 20.0, -1e-4, 0.85, 1.0) == -1e-4
    assert stable_yaw_rate(6.0, 20.0, 0.0, 0.85, 1.0) == 0.0


def test_eq10_speed_rate_hand_computed(vehicle):
    d = vehicle.driveline
    vx = 20.0
    expected = (0.5 * d.max_drive_force - 0.5 * d.air_density * d.drag_area * vx**2
                - vehicle.tyre.rolling_resistance * vehicle.body.mass * GRAVITY) / (
        vehicle.body.mass)
    assert desired_speed_rate(0.5, 0.0, vx, vehicle) == pytest.approx(expected)


def scripted(selector: ModeSelector, sequence, dt=0.01, beta=0.0):
    modes = []
    for i, ltr in enumerate(sequence):
        modes.append(selector.update(i * dt, ltr, beta, 0.0))
    return modes


@pytest.mark.parametrize("release_delay", [0.0, 0.05])
def test_mode_enters_rollover_at_once_and_leaves_after_dwell_with_hysteresis(tuning,
                                                                            release_delay):
    t = dataclasses.replace(tuning.supervisor, release_delay=release_delay)
    sel = ModeSelector(t)
    seq = [0.1] * 10 + [t.ltr_enter + 0.01] * 2 + [t.ltr_exit + 0.01] * 100 + [0.1] * 100
    modes = scripted(sel, seq)
    assert modes[9] is ControlMode.NORMAL
    assert modes[10] is ControlMode.ROLLOVER_PREVENTION          # immediate entry
    assert all(m is ControlMode.ROLLOVER_PREVENTION for m in modes[10:112])   # hysteresis band
    # below exit, dwell long over: leaves once NORMAL has been wanted for release_delay
    release = 112 + round(t.release_delay / 0.01)
    assert modes[release - 1] is ControlMode.ROLLOVER_PREVENTION
    assert modes[release] is ControlMode.NORMAL


def test_a_dip_shorter_than_the_release_delay_does_not_leave_the_mode(tuning):
    """The predicted LTR passing through zero at a steering reversal (one or two ticks below
    the exit threshold, long after min_dwell) keeps ROLLOVER_PREVENTION; a dip of the release
    delay leaves it, counted from the dip's start, not from the entry."""
    t = dataclasses.replace(tuning.supervisor, release_delay=0.05)   # (config.yaml: off)
    ticks = round(t.release_delay / 0.01)
    high, low = t.ltr_enter + 0.05, 0.0
    dwell = round(t.min_dwell / 0.01)
    seq = [high] * (dwell + 10) + [low] * (ticks - 1) + [high] * 10 + [low] * (ticks + 1)
    modes = scripted(ModeSelector(t), seq)
    first_dip = dwell + 10
    assert all(m is ControlMode.ROLLOVER_PREVENTION for m in modes[:first_dip + ticks + 9])
    second_dip = first_dip + ticks - 1 + 10
    assert modes[second_dip + ticks - 1] is ControlMode.ROLLOVER_PREVENTION
    assert modes[second_dip + ticks] is ControlMode.NORMAL


def test_mode_dwell_blocks_chatter(tuning):
    t = tuning.supervisor
    sel = ModeSelector(t)
    # LTR toggles across both thresholds every tick: the mode must not follow.
    seq = [t.ltr_enter + 0.05 if i % 2 else 0.0 for i in range(60)]
    modes = scripted(sel, seq)
    changes = sum(1 for a, b in itertools.pairwise(modes) if a is not b)
    dwell_ticks = round(t.min_dwell / 0.01)
    assert changes <= 2 * (60 // dwell_ticks) + 1
    # Entered at tick 1, held at least min_dwell although LTR fell below exit at tick 2.
    assert all(m is ControlMode.ROLLOVER_PREVENTION for m in modes[1:1 + dwell_ticks])


def test_lateral_stability_mode_hysteresis(tuning):
    t = tuning.supervisor
    sel = ModeSelector(t)
    betas = [0.0] * 5 + [t.beta_act * 1.05] * 5 + [0.5 * (t.beta_exit + t.beta_act)] * 50 + [
        0.5 * t.beta_exit] * 50
    modes = [sel.update(i * 0.01, 0.0, b, 0.0) for i, b in enumerate(betas)]
    assert modes[4] is ControlMode.NORMAL
    assert modes[5] is ControlMode.LATERAL_STABILITY
    assert modes[59] is ControlMode.LATERAL_STABILITY    # between exit and entry: stays
    assert modes[-1] is ControlMode.NORMAL


def test_suspension_margin_lowers_the_entry_threshold(tuning):
    t = tuning.supervisor
    sel = ModeSelector(t)
    ltr = t.ltr_enter - 0.5 * t.ltr_margin_no_suspension
    assert sel.update(0.0, ltr, 0.0, 0.0) is ControlMode.NORMAL
    assert sel.update(0.01, ltr, 0.0, t.ltr_margin_no_suspension) is (
        ControlMode.ROLLOVER_PREVENTION)


def test_rollover_references_cut_speed_and_yaw_rate(vehicle, tuning):
    model = VehicleModel(vehicle)
    sup = Supervisor(vehicle, model, dataclasses.replace(tuning.supervisor, min_dwell=0.0))
    ay, vx, yaw = 8.0, 18.0, 8.0 / 18.0
    roll = model.steady_roll(ay) + 0.02
    refs = None
    for i in range(50):
        refs = sup.update(i * 0.01, 0.01, vx, roll, 0.2, yaw, ay, 0.08, 0.0, 1.0, 0.0, 0.0,
                          0.9, True)
    assert refs.mode is ControlMode.ROLLOVER_PREVENTION
    assert refs.ltr_desired <= tuning.supervisor.ltr_max
    assert abs(refs.yaw_rate_ref) < yaw          # eq. (19) with a_yd < a_y
    assert refs.speed_cap < vx                   # eq. (18) lags toward a_yd / |yaw rate| < vx


def test_rollover_yaw_reference_is_rate_limited_through_a_steering_reversal(vehicle, tuning):
    model = VehicleModel(vehicle)
    t = dataclasses.replace(tuning.supervisor, min_dwell=0.0)
    sup = Supervisor(vehicle, model, t)
    ay, vx, yaw, dt = 7.0, 17.0, 7.0 / 17.0, 0.01
    refs = [sup.update(i * dt, dt, vx, model.steady_roll(ay), 0.0, yaw, ay, 0.08, 0.0, 1.0,
                       0.0, 0.0, 0.9, True) for i in range(30)]
    held = refs[-1].yaw_rate_ref
    assert refs[-1].mode is ControlMode.ROLLOVER_PREVENTION and held > 0.0
    # Steering flips: eq. (19) alone jumps to the opposite sign within one tick.
    after = [sup.update((30 + i) * dt, dt, vx, model.steady_roll(ay), 0.0, yaw, ay, -0.08, 0.0,
                        1.0, 0.0, 0.0, 0.9, True) for i in range(10)]
    previous = held
    for r in after:
        assert abs(r.yaw_rate_ref - previous) <= t.rollover_yaw_ref_rate * dt + 1e-12
        previous = r.yaw_rate_ref
    assert after[-1].yaw_rate_ref == pytest.approx(held - 10 * t.rollover_yaw_ref_rate * dt)
    # After a gap (supervisor not updated: passive), the limit restarts from eq. (19).
    late = sup.update(10.0, dt, vx, model.steady_roll(ay), 0.0, yaw, ay, -0.08, 0.0, 1.0, 0.0,
                      0.0, 0.9, True)
    assert late.yaw_rate_ref < 0.0


def test_eq10_brake_pedal_and_reverse(vehicle):
    """Braking subtracts b F_brake,max; rolling resistance opposes the motion (vx >= 0 counts
    as forward)."""
    d, m = vehicle.driveline, vehicle.body.mass
    rolling = vehicle.tyre.rolling_resistance * m * GRAVITY

    def drag(v):
        return 0.5 * d.air_density * d.drag_area * v * abs(v)

    force = 0.2 * d.max_drive_force - 0.3 * d.max_brake_force
    assert desired_speed_rate(0.2, 0.3, 10.0, vehicle) == pytest.approx(
        (force - drag(10.0) - rolling) / m, rel=1e-12)
    assert desired_speed_rate(0.0, 0.0, 0.0, vehicle) == pytest.approx(-rolling / m, rel=1e-12)
    assert desired_speed_rate(0.0, 0.0, 0.5, vehicle) == pytest.approx(
        (-drag(0.5) - rolling) / m, rel=1e-12)
    assert desired_speed_rate(0.0, 0.0, -5.0, vehicle) == pytest.approx(
        (-drag(-5.0) + rolling) / m, rel=1e-12)


def test_speed_reference_ramps_at_the_rate_up_to_the_cap():
    refs = dataclasses.replace(_REFS, speed_rate=2.0, speed_cap=math.inf)
    assert refs.speed_ref(10.0, 0.5) == 11.0
    assert dataclasses.replace(refs, speed_cap=10.4).speed_ref(10.0, 0.5) == 10.4
    assert dataclasses.replace(refs, speed_rate=-2.0).speed_ref(10.0, 0.5) == 9.0


def test_the_cap_is_reached_at_no_more_than_the_bounded_deceleration():
    """Eq. (18)'s cap 4 m/s below vx, bounded to 3 m/s^2: the reference falls 3 m/s^2 x t until
    it meets the cap; the driver's own ramp (eq. 10) stays the lower bound when it is steeper."""
    refs = dataclasses.replace(_REFS, speed_cap=6.0, speed_decel=3.0)
    assert [refs.speed_ref(10.0, t) for t in (0.02, 0.5, 1.0, 2.0)] == pytest.approx(
        [9.94, 8.5, 7.0, 6.0], rel=1e-12)
    braking = dataclasses.replace(refs, speed_rate=-8.0)
    assert braking.speed_ref(10.0, 0.25) == pytest.approx(8.0, rel=1e-12)   # 8 m/s^2, not 3
    assert dataclasses.replace(refs, speed_cap=math.inf).speed_ref(10.0, 1.0) == 10.0


_REFS = References(mode=ControlMode.NORMAL, yaw_rate_ref=0.0, speed_rate=0.0,
                   speed_cap=math.inf, ltr_desired=math.nan, ltr_max=0.75, slip_weight=0.0,
                   mode_since=0.0)


def test_mode_thresholds_are_inclusive_where_fig3_says_reaching_them(tuning):
    """Entry at exactly ltr_enter and beta_act; exit at exactly ltr_exit and beta_exit; leaving
    at exactly min_dwell (all >=: reaching a threshold acts; no release delay here)."""
    t = dataclasses.replace(tuning.supervisor, min_dwell=0.25, release_delay=0.0)
    sel = ModeSelector(t)
    assert sel.update(0.0, t.ltr_enter, 0.0, 0.0) is ControlMode.ROLLOVER_PREVENTION
    assert sel.update(0.125, t.ltr_exit, 0.0, 0.0) is ControlMode.ROLLOVER_PREVENTION  # dwell
    assert sel.update(0.25, t.ltr_exit, 0.0, 0.0) is ControlMode.NORMAL   # at exit, at dwell
    sel = ModeSelector(t)
    assert sel.update(0.0, 0.0, -t.beta_act, 0.0) is ControlMode.LATERAL_STABILITY
    assert sel.update(0.25, 0.0, t.beta_exit, 0.0) is ControlMode.NORMAL


def test_mode_hysteresis_bands_and_the_margin_move_both_thresholds(tuning):
    t = dataclasses.replace(tuning.supervisor, release_delay=0.0)   # one tick below exit leaves
    margin = t.ltr_margin_no_suspension
    sel = ModeSelector(t)
    between = 0.5 * (t.beta_exit + t.beta_act)
    assert sel.update(0.0, 0.0, between, 0.0) is ControlMode.NORMAL   # not entered from below
    assert sel.update(0.0, t.ltr_enter - margin, 0.0, margin) is ControlMode.ROLLOVER_PREVENTION
    # Held while above exit - margin, left below it (after the dwell).
    late = 10.0
    assert sel.update(late, t.ltr_exit - 0.5 * margin, 0.0, margin) is (
        ControlMode.ROLLOVER_PREVENTION)
    assert sel.update(late + 0.01, t.ltr_exit - 1.5 * margin, 0.0, margin) is ControlMode.NORMAL


def _rollover_supervisor(vehicle, tuning) -> tuple[Supervisor, VehicleModel]:
    model = VehicleModel(vehicle)
    return Supervisor(vehicle, model, dataclasses.replace(tuning.supervisor, min_dwell=0.0)), model


def test_eq16_to_eq19_hand_computed_on_entering_rollover_prevention(vehicle, tuning):
    """First rollover tick: eq. (16) LTR_d, eq. (17) a_yd, eq. (18) one lag step from zero,
    eq. (19) with no previous reference to rate-limit from."""
    sup, model = _rollover_supervisor(vehicle, tuning)
    t = sup.tuning
    vx, dt, delta, mu, ay, yaw_rate = 17.0, 0.01, 0.03, 1.0, 6.0, 0.4
    roll, roll_rate = model.steady_roll(ay) + 0.01, 0.05
    refs = sup.update(0.0, dt, vx, roll, roll_rate, yaw_rate, ay, delta, 0.0, mu, 0.0, 0.0, 0.9,
                      True)
    yaw_d = desired_yaw_rate(vx, delta, vehicle.body.wheelbase, t.understeer_quad, mu)
    roll_s = model.steady_roll(ay)
    ltr_driver = abs(model.load_transfer_ratio(model.steady_roll(vx * yaw_d), 0.0, vx * yaw_d))
    ltr_d = ltr_driver - t.k1 * abs(roll - roll_s) - t.k2 * abs(roll_rate)
    assert 0.0 < ltr_d < t.ltr_max                       # neither bound of eq. (16) active
    assert refs.mode is ControlMode.ROLLOVER_PREVENTION
    assert refs.ltr_desired == pytest.approx(ltr_d, rel=1e-12)
    ay_d = permitted_lateral_accel(ltr_d, roll_s, ay, mu, model)
    assert refs.yaw_rate_ref == pytest.approx(ay_d / vx, rel=1e-12)
    # Eq. (18) lags toward the speed at which the yaw rate gives the a_y that LTR_max less the
    # same roll cost permits (not the driver's LTR_d).
    ltr_allowed = t.ltr_max - t.k1 * abs(roll - roll_s) - t.k2 * abs(roll_rate)
    ay_allowed = permitted_lateral_accel(ltr_allowed, roll_s, ay, mu, model)
    target = ay_allowed / yaw_rate - vx
    assert target < 0.0 and ay_allowed > ay_d
    lag = dt / (t.tau + dt) * target
    assert refs.speed_cap == pytest.approx(vx + lag, rel=1e-12)
    # The second tick continues the lag from the first (eq. 18 is a filter, not a reset).
    refs = sup.update(dt, dt, vx, roll, roll_rate, yaw_rate, ay, delta, 0.0, mu, 0.0, 0.0, 0.9,
                      True)
    lag += dt / (t.tau + dt) * (target - lag)
    assert refs.speed_cap == pytest.approx(vx + lag, rel=1e-12)


def test_eq16_lowers_ltr_max_without_suspension_data(vehicle, tuning):
    sup, _ = _rollover_supervisor(vehicle, tuning)
    t = sup.tuning
    with_data = sup.update(0.0, 0.01, 17.0, 0.0, 0.0, 0.4, 6.0, 0.03, 0.0, 1.0, 0.0, 0.0, 0.9,
                           True)
    without = sup.update(0.01, 0.01, 17.0, 0.0, 0.0, 0.4, 6.0, 0.03, 0.0, 1.0, 0.0, 0.0, 0.9,
                         False)
    assert with_data.ltr_max == t.ltr_max
    assert without.ltr_max == pytest.approx(t.ltr_max - t.ltr_margin_no_suspension)


def test_eq11_and_eq14_in_lateral_stability_hand_computed(vehicle, tuning):
    model = VehicleModel(vehicle)
    t = dataclasses.replace(tuning.supervisor, min_dwell=0.0)
    sup = Supervisor(vehicle, model, t)
    vx, delta, mu, ay = 15.0, 0.08, 1.0, 5.0   # eq. (9) 0.39 rad/s, above eq. (13)'s 0.28
    for rear_slip, capped in ((0.5 * (t.beta_act + t.beta_lim), False), (1.5 * t.beta_lim, True)):
        refs = sup.update(0.0, 0.01, vx, 0.0, 0.0, 0.3, ay, delta, -rear_slip, mu, 0.0, 0.0, 0.0,
                          True)
        assert refs.mode is ControlMode.LATERAL_STABILITY
        k = slip_weight(rear_slip, t.beta_act, t.beta_lim)
        yaw_d = desired_yaw_rate(vx, delta, vehicle.body.wheelbase, t.understeer_quad, mu)
        yaw_s = stable_yaw_rate(ay, vx, yaw_d, t.k_gamma_s, mu)
        expected = (1.0 - k) * yaw_d + k * yaw_s
        assert refs.yaw_rate_ref == pytest.approx(expected, rel=1e-12)
        assert refs.slip_weight == k
        assert refs.speed_cap == (pytest.approx(abs(ay / expected), rel=1e-12) if capped
                                  else math.inf)


def test_normal_mode_follows_eq9_uncapped(vehicle, tuning):
    sup, _ = _rollover_supervisor(vehicle, tuning)
    t = sup.tuning
    refs = sup.update(0.0, 0.01, 15.0, 0.0, 0.0, 0.1, 1.0, 0.02, 0.0, 1.0, 0.5, 0.0, 0.1, True)
    assert refs.mode is ControlMode.NORMAL and refs.speed_cap == math.inf
    assert math.isnan(refs.ltr_desired)
    assert refs.yaw_rate_ref == desired_yaw_rate(15.0, 0.02, vehicle.body.wheelbase,
                                                 t.understeer_quad, 1.0)
    assert refs.speed_rate == desired_speed_rate(0.5, 0.0, 15.0, vehicle)


def test_usable_lateral_accel_is_the_papers_share_of_mu_g():
    assert usable_lateral_accel(0.5) == pytest.approx(0.85 * 0.5 * GRAVITY, rel=1e-12)
    assert usable_lateral_accel(1.0) == pytest.approx(0.85 * GRAVITY, rel=1e-12)


def test_after_reset_the_rollover_reference_is_eq19_again(vehicle, tuning):
    """reset() forgets the last reference: the next rollover tick is not rate-limited from it
    even within the gap that would otherwise continue the limit."""
    sup, model = _rollover_supervisor(vehicle, tuning)
    args = (0.01, 17.0, model.steady_roll(6.0), 0.0, 0.4, 6.0)
    for i in range(20):
        sup.update(i * 0.01, *args, 0.03, 0.0, 1.0, 0.0, 0.0, 0.9, True)
    fresh, _ = _rollover_supervisor(vehicle, tuning)
    expected = fresh.update(0.2, *args, -0.03, 0.0, 1.0, 0.0, 0.0, 0.9, True)
    sup.reset()
    got = sup.update(0.2, *args, -0.03, 0.0, 1.0, 0.0, 0.0, 0.9, True)
    assert got.yaw_rate_ref == expected.yaw_rate_ref < 0.0
    assert got.speed_cap == expected.speed_cap and got.mode is expected.mode


def test_the_references_read_the_measured_lateral_accel_through_a_first_order_lag(
        vehicle, tuning):
    """A step of the measured a_y moves eq. (13)'s stable yaw rate (slip beyond beta_lim: the
    reference is eq. 13 alone) as a first-order lag with accel_filter_time would, by hand:
    a_k = a_{k-1} + dt / (T + dt) (a - a_{k-1}), starting at the first sample; reset() forgets
    it."""
    model = VehicleModel(vehicle)
    t = dataclasses.replace(tuning.supervisor, min_dwell=0.0)
    assert t.accel_filter_time > 0.0
    sup = Supervisor(vehicle, model, t)
    vx, delta, mu, dt, slip = 15.0, 0.1, 1.0, 0.01, -1.5 * t.beta_lim  # eq. (9) above (13)

    def ref(time: float, ay: float) -> float:
        refs = sup.update(time, dt, vx, 0.0, 0.0, 0.3, ay, delta, slip, mu, 0.0, 0.0, 0.0, True)
        assert refs.mode is ControlMode.LATERAL_STABILITY and refs.slip_weight == 1.0
        return refs.yaw_rate_ref

    assert ref(0.0, 2.0) == pytest.approx(t.k_gamma_s * 2.0 / vx, rel=1e-12)
    filtered = 2.0
    for k in range(1, 6):
        filtered += dt / (t.accel_filter_time + dt) * (6.0 - filtered)
        assert ref(k * dt, 6.0) == pytest.approx(t.k_gamma_s * filtered / vx, rel=1e-12)
    assert filtered < 5.0   # still lagging after 50 ms
    sup.reset()
    assert ref(1.0, 6.0) == pytest.approx(t.k_gamma_s * 6.0 / vx, rel=1e-12)


def _hold_rollover(sup: Supervisor, model: VehicleModel, ticks: int, delta: float,
                   yaw_rate: float, ltr_predicted: float = 0.9, start: int = 0,
                   ay: float = 7.0, vx: float = 17.0):
    return [sup.update((start + i) * 0.01, 0.01, vx, model.steady_roll(ay), 0.0, yaw_rate, ay,
                       delta, 0.0, 1.0, 0.0, 0.0, ltr_predicted, True) for i in range(ticks)]


def test_speed_reference_does_not_brake_for_the_drivers_zero_wish_at_a_reversal(vehicle,
                                                                                 tuning):
    """Handwheel at zero (eq. 9's wish and LTR_d are zero) with the car still turning at its
    steady roll: eq. (18) with LTR_d targets -vx (a cap falling toward standstill); with the
    allowed LTR (LTR_max, no roll cost) it targets the speed whose a_y LTR_max permits, here
    above the car's speed, so the cap stays at vx."""
    sup, model = _rollover_supervisor(vehicle, tuning)
    vx, ay = 17.0, 7.0
    refs = _hold_rollover(sup, model, 30, 0.0, ay / vx, ay=ay, vx=vx)
    assert refs[-1].mode is ControlMode.ROLLOVER_PREVENTION
    assert refs[-1].ltr_desired == 0.0
    steady = permitted_lateral_accel(tuning.supervisor.ltr_max, model.steady_roll(ay), 1e9, 1.0,
                                     model)
    assert steady > ay            # LTR_max permits more than the car's a_y: no speed too high
    assert refs[-1].speed_cap == vx


def test_speed_cap_lags_back_to_vx_when_the_yaw_rate_passes_zero(vehicle, tuning):
    """A cap built up in the turn does not vanish when the yaw rate crosses zero (eq. 18's
    a_y / |yaw rate| is undefined there): the lag relaxes toward vx with tau."""
    sup, model = _rollover_supervisor(vehicle, tuning)
    t = sup.tuning
    vx, ay = 17.0, 7.0
    turning = _hold_rollover(sup, model, 30, 0.08, 0.6, ay=ay, vx=vx)   # a_y / r < vx
    lag = turning[-1].speed_cap - vx
    assert lag < -1.0
    crossing = _hold_rollover(sup, model, 1, 0.08, 0.0, start=30, ay=ay, vx=vx)[0]
    assert crossing.speed_cap == pytest.approx(vx + lag * t.tau / (t.tau + 0.01), rel=1e-12)


def test_leaving_rollover_the_yaw_reference_returns_at_the_exit_rate(vehicle, tuning):
    """Eq. (19) holds the reference below the driver's eq. (9) wish; when the mode is left,
    the reference walks back at exit_yaw_ref_rate and then follows eq. (9) exactly."""
    sup, model = _rollover_supervisor(vehicle, tuning)
    t = sup.tuning
    assert t.exit_yaw_ref_rate != t.rollover_yaw_ref_rate   # else a swap would not show
    dt, vx, delta = 0.01, 17.0, 0.15
    held = _hold_rollover(sup, model, 30, delta, 0.4, vx=vx)[-1]
    assert held.mode is ControlMode.ROLLOVER_PREVENTION
    wish = desired_yaw_rate(vx, delta, vehicle.body.wheelbase, t.understeer_quad, 1.0)
    gap = wish - held.yaw_rate_ref
    steps = math.ceil(gap / (t.exit_yaw_ref_rate * dt))
    assert steps >= 4
    after = _hold_rollover(sup, model, steps + 5, delta, 0.4, ltr_predicted=0.0, start=30,
                           vx=vx)
    left = next(i for i, r in enumerate(after) if r.mode is ControlMode.NORMAL)
    previous = (after[left - 1] if left else held).yaw_rate_ref
    for r in after[left:left + steps - 1]:
        assert r.yaw_rate_ref - previous == pytest.approx(t.exit_yaw_ref_rate * dt)
        previous = r.yaw_rate_ref
    assert after[-1].mode is ControlMode.NORMAL
    assert after[-1].yaw_rate_ref == wish


def test_speed_cap_never_rises_above_vx_in_rollover_prevention(vehicle, tuning):
    """A car yawing less than its a_y implies (a_y / yaw rate above vx: sliding) gives eq. (18)
    a target above vx; the cap stays at vx (no acceleration asked in rollover prevention)."""
    sup, model = _rollover_supervisor(vehicle, tuning)
    vx, ay = 17.0, 7.0
    refs = _hold_rollover(sup, model, 30, 0.08, 0.3, ay=ay, vx=vx)
    assert ay / 0.3 > vx
    assert all(r.speed_cap == vx for r in refs)


def test_the_yaw_rate_limit_restarts_after_a_gap_longer_than_a_tenth_of_a_second(vehicle,
                                                                                tuning):
    """0.5 s without an update (passive in between): the reference is eq. (19)'s again, not
    a step from the stale one."""
    sup, model = _rollover_supervisor(vehicle, tuning)
    t = sup.tuning
    held = _hold_rollover(sup, model, 30, 0.08, 0.4)[-1].yaw_rate_ref
    assert held > 0.0
    after_gap = _hold_rollover(sup, model, 1, -0.08, 0.4, start=80)[0]
    assert after_gap.yaw_rate_ref < held - 10 * t.rollover_yaw_ref_rate * 0.01


def test_the_intervention_share_rises_linearly_from_the_entry_to_the_full_threshold():
    assert intervention_share(0.70, 0.70, 0.80) == 0.0
    assert intervention_share(0.725, 0.70, 0.80) == pytest.approx(0.25)
    assert intervention_share(0.80, 0.70, 0.80) == 1.0
    assert intervention_share(1.3, 0.70, 0.80) == 1.0
    assert intervention_share(0.5, 0.70, 0.80) == 0.0


def test_a_threat_just_over_the_entry_blends_eq19_with_eq9_and_scales_eq18(vehicle, tuning):
    """First rollover tick on a prediction a quarter of the way from ltr_enter to
    ltr_full_intervention: the yaw-rate reference is 1/4 eq. (19) + 3/4 eq. (9), and eq. (18)'s
    lag steps toward 1/4 of its target."""
    sup, model = _rollover_supervisor(vehicle, tuning)
    t = sup.tuning
    vx, dt, delta, mu, ay, yaw_rate = 17.0, 0.01, 0.08, 1.0, 3.5, 0.3
    roll, roll_rate = model.steady_roll(ay) + 0.01, 0.05
    predicted = t.ltr_enter + 0.25 * (t.ltr_full_intervention - t.ltr_enter)
    refs = sup.update(0.0, dt, vx, roll, roll_rate, yaw_rate, ay, delta, 0.0, mu, 0.0, 0.0,
                      predicted, True)
    assert refs.mode is ControlMode.ROLLOVER_PREVENTION
    yaw_d = desired_yaw_rate(vx, delta, vehicle.body.wheelbase, t.understeer_quad, mu)
    roll_s = model.steady_roll(ay)
    ltr_driver = abs(model.load_transfer_ratio(model.steady_roll(vx * yaw_d), 0.0, vx * yaw_d))
    cost = t.k1 * abs(roll - roll_s) + t.k2 * abs(roll_rate)
    ay_now = max(ay, vx * yaw_rate)                # eq. (17)'s measured bound
    ay_d = permitted_lateral_accel(ltr_driver - cost, roll_s, ay_now, mu, model)
    assert yaw_d - ay_d / vx > 0.1                 # the blend is far from either end
    assert refs.yaw_rate_ref == pytest.approx(0.25 * ay_d / vx + 0.75 * yaw_d, rel=1e-12)
    ay_allowed = permitted_lateral_accel(t.ltr_max - cost, roll_s, ay, mu, model)
    target = 0.25 * (ay_allowed / yaw_rate - vx)
    assert refs.speed_cap == pytest.approx(vx + dt / (t.tau + dt) * target, rel=1e-12)
    assert refs.speed_decel == pytest.approx(
        t.rollover_speed_decel * min(1.0, 0.25 / t.rollover_speed_decel_share), rel=1e-12)
    assert t.rollover_speed_decel_share > 0.25 / 2       # the proportional part is tested


def test_eq17_is_bounded_by_the_larger_of_the_measured_ay_and_the_yaw_rates(vehicle, tuning):
    """While the yaw builds up (vx r above the measured a_y) eq. (19) may keep the car's yaw
    rate; while the a_y is the larger it bounds the reference as in the paper. LTR_d is made
    large (a big handwheel angle) so that only the measured bound can bind."""
    def first_tick(ay, yaw_rate):
        sup, model = _rollover_supervisor(vehicle, tuning)
        refs = sup.update(0.0, 0.01, vx, model.steady_roll(ay), 0.0, yaw_rate, ay, 0.3, 0.0,
                          1.0, 0.0, 0.0, 0.95, True)
        assert refs.mode is ControlMode.ROLLOVER_PREVENTION
        return refs.yaw_rate_ref, model

    vx = 17.0
    building, model = first_tick(2.0, 0.25)           # vx r = 4.25 m/s^2 > a_y
    assert building == pytest.approx(0.25, rel=1e-12)
    value = permitted_lateral_accel(tuning.supervisor.ltr_max, model.steady_roll(2.0), 1e9, 1.0,
                                    model)
    assert value > vx * 0.25                          # the LTR_d part does not bind
    settled, _ = first_tick(4.0, 0.2)                 # vx r = 3.4 m/s^2 < a_y
    assert settled == pytest.approx(4.0 / vx, rel=1e-12)
    against, _ = first_tick(2.0, -0.25)               # yawing against the handwheel
    assert against == pytest.approx(2.0 / vx, rel=1e-12)


def test_the_cap_is_approached_at_the_share_of_the_rollover_deceleration(vehicle, tuning):
    """Full share: the horizon's speed reference falls at rollover_speed_decel toward eq. (18)'s
    cap; outside the mode nothing bounds it (eq. 14's cap, the driver's ramp)."""
    sup, model = _rollover_supervisor(vehicle, tuning)
    t = sup.tuning
    vx, ay, dt = 17.0, 4.0, 0.01
    refs = [sup.update(i * dt, dt, vx, model.steady_roll(ay) + 0.05, 0.4, 0.4, ay, 0.08, 0.0,
                       1.0, 0.0, 0.0, 0.95, True) for i in range(30)][-1]
    assert refs.mode is ControlMode.ROLLOVER_PREVENTION
    assert refs.speed_decel == t.rollover_speed_decel
    step = 0.02
    assert refs.speed_cap < vx - t.rollover_speed_decel * step   # the bound binds at step 1
    assert refs.speed_ref(vx, step) == pytest.approx(vx - t.rollover_speed_decel * step,
                                                     rel=1e-12)
    normal = Supervisor(vehicle, model, t).update(0.0, dt, vx, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                                  1.0, 0.0, 0.0, 0.1, True)
    assert normal.mode is ControlMode.NORMAL and normal.speed_decel == math.inf


def test_the_share_follows_the_peak_threat_since_entry_and_restarts_with_the_mode(vehicle,
                                                                                 tuning):
    """A prediction that falls after the entry (it starts from the car the mode holds back)
    does not release the references; a new entry judges its own threat."""
    def run(predictions):
        sup, model = _rollover_supervisor(vehicle, tuning)
        vx, ay, yaw_rate, dt = 17.0, 4.0, 0.3, 0.01
        return [sup.update(i * dt, dt, vx, model.steady_roll(ay), 0.0, yaw_rate, ay, 0.08, 0.0,
                           1.0, 0.0, 0.0, p, True) for i, p in enumerate(predictions)]

    t = tuning.supervisor
    high, low = 0.95, t.ltr_enter + 0.01
    held = run([high] * 40)
    fallen = run([high] * 5 + [low] * 35)
    assert all(r.mode is ControlMode.ROLLOVER_PREVENTION for r in fallen)
    assert [r.yaw_rate_ref for r in fallen] == [r.yaw_rate_ref for r in held]
    assert [r.speed_cap for r in fallen] == [r.speed_cap for r in held]
    # Left (prediction 0.3 for 0.5 s: the yaw reference walks back to eq. 9), then entered
    # again just over the threshold: nearly eq. (9), not the full eq. (19) of the first entry.
    again = run([high] * 5 + [0.3] * 50 + [low] * 3)
    yaw_d = again[54].yaw_rate_ref
    assert again[54].mode is ControlMode.NORMAL and again[55].mode is (
        ControlMode.ROLLOVER_PREVENTION)
    share = intervention_share(low, t.ltr_enter, t.ltr_full_intervention)
    assert abs(again[57].yaw_rate_ref - yaw_d) < 1.5 * share * yaw_d
    assert abs(held[2].yaw_rate_ref - yaw_d) > 0.2 * yaw_d


def test_the_ramp_rises_linearly_from_its_start_and_is_a_step_of_width_zero():
    """The speed pull's release: 0 at ltr_exit (0.50), 1 from ltr_exit + the band (0.1)."""
    assert ramp(0.50, 0.50, 0.1) == 0.0
    assert ramp(0.525, 0.50, 0.1) == pytest.approx(0.25)
    assert ramp(0.60, 0.50, 0.1) == pytest.approx(1.0)
    assert ramp(0.9, 0.50, 0.1) == 1.0
    assert ramp(0.3, 0.50, 0.1) == 0.0
    assert ramp(0.51, 0.50, 0.0) == 1.0 and ramp(0.49, 0.50, 0.0) == 0.0


def test_the_speed_pull_fades_out_as_the_prediction_falls_to_the_exit_threshold(vehicle,
                                                                                tuning):
    """Entered on a full threat (share 1), the mode is held while the prediction falls: a
    quarter of the way into the release band eq. (18)'s target and the bounded deceleration
    are a quarter of the full ones; at ltr_exit (held by the dwell) no speed is asked for and
    the cap lags back toward vx. The yaw-rate reference keeps the share of the peak threat."""
    t = dataclasses.replace(tuning.supervisor, min_dwell=1.0)
    assert t.rollover_speed_release > 0.0
    model = VehicleModel(vehicle)
    vx, ay, yaw_rate, dt = 17.0, 7.0, 0.45, 0.01
    roll = model.steady_roll(ay)

    def run(predictions):
        sup = Supervisor(vehicle, model, t)
        return [sup.update(i * dt, dt, vx, roll, 0.0, yaw_rate, ay, 0.08, 0.0, 1.0, 0.0, 0.0, p,
                           True) for i, p in enumerate(predictions)]

    quarter = t.ltr_exit + 0.25 * t.rollover_speed_release
    held = run([0.95] * 11)
    fading = run([0.95] * 10 + [quarter])
    assert all(r.mode is ControlMode.ROLLOVER_PREVENTION for r in held + fading)
    ay_allowed = permitted_lateral_accel(t.ltr_max, roll, ay, 1.0, model)
    target = ay_allowed / yaw_rate - vx
    assert target < -1.0                                  # the full target brakes
    lag = held[9].speed_cap - vx
    assert fading[10].speed_cap - vx == pytest.approx(
        lag + dt / (t.tau + dt) * (0.25 * target - lag), rel=1e-12)
    assert held[10].speed_cap - vx == pytest.approx(
        lag + dt / (t.tau + dt) * (target - lag), rel=1e-12)
    assert fading[10].speed_decel == pytest.approx(
        t.rollover_speed_decel * min(1.0, 0.25 / t.rollover_speed_decel_share), rel=1e-12)
    assert fading[10].yaw_rate_ref == held[10].yaw_rate_ref
    released = run([0.95] * 10 + [t.ltr_exit] * 20)
    assert all(r.mode is ControlMode.ROLLOVER_PREVENTION for r in released)
    assert released[-1].speed_decel == 0.0
    last = released[-1]                                   # no braking beyond the driver's
    assert last.speed_ref(vx, 0.3) == pytest.approx(min(vx, vx + last.speed_rate * 0.3))
    gaps = [vx - r.speed_cap for r in released[10:]]
    assert gaps[0] > 0.0 and all(b < a for a, b in itertools.pairwise(gaps))   # lags back to vx
