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
    Supervisor,
    desired_speed_rate,
    desired_yaw_rate,
    permitted_lateral_accel,
    slip_weight,
    stable_yaw_rate,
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
    m, h, k = model.roll_mass, model.h, model.roll_stiffness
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
    assert stable_yaw_rate(-5.0, 20.0, -0.1, 0.85, 1.0) == pytest.approx(-0.85 * 5.0 / 20.0)
    assert stable_yaw_rate(12.0, 20.0, 0.1, 0.85, 1.0) == pytest.approx(
        0.85 * 0.85 * GRAVITY / 20.0)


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


def test_mode_enters_rollover_at_once_and_leaves_after_dwell_with_hysteresis(tuning):
    t = tuning.supervisor
    sel = ModeSelector(t)
    seq = [0.1] * 10 + [t.ltr_enter + 0.01] * 2 + [t.ltr_exit + 0.01] * 100 + [0.1] * 100
    modes = scripted(sel, seq)
    assert modes[9] is ControlMode.NORMAL
    assert modes[10] is ControlMode.ROLLOVER_PREVENTION          # immediate entry
    assert all(m is ControlMode.ROLLOVER_PREVENTION for m in modes[10:112])   # hysteresis band
    assert modes[112] is ControlMode.NORMAL   # below exit, dwell long over: leaves at once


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
