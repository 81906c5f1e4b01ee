"""The run figures against independent references: the bus's own truth signals (the metrics
read the plant's full-resolution summary), the manoeuvre's definition, physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwid.config.vehicle import load_vehicle
from fwid.daemon.core.measurements import WHEELS
from fwid.dbc.enums import ControlMode
from fwid.offline.fmvss126 import RULE, Fmvss126Score
from fwid.offline.lockstep import RunSpec
from fwid.offline.metrics import (
    MODE_NAMES,
    STABLE_SIDESLIP_DEG,
    false_alarm,
    hold_mask,
    judge,
    ltr_prediction_errors,
    outcome,
    torque_smoothness,
)
from fwid.offline.path import course_path
from fwid.plant_emulator.courses import COURSES
from fwid.plant_emulator.settings import Mismatch

FISHHOOK = RunSpec("fishhook", "active", 65.0, "left")
FISHHOOK_PASSIVE = RunSpec("fishhook", "passive", 65.0, "left")
BRAKING = RunSpec("straight_braking", "active")
LANE_CHANGE = RunSpec("iso3888_2", "active", 45.0, "left")
SINE_5A = RunSpec("sine_with_dwell", "passive", 80.0, "left", amplitude_factor=5.0)


def _run_window(trace):
    t = trace.time("RIG_TRUTH_EVENTS")
    running = t[trace.signal("RIG_TRUTH_EVENTS", "MANOEUVRE_PHASE") == 2]
    return float(running[0]), float(running[-1])


@pytest.mark.parametrize("spec", [FISHHOOK, FISHHOOK_PASSIVE, BRAKING])
def test_mode_times_sum_to_the_manoeuvre_duration(lockstep, spec):
    _, trace, m = lockstep(spec)
    start, end = _run_window(trace)
    assert set(m.mode_time) == set(MODE_NAMES)
    assert sum(m.mode_time.values()) == pytest.approx(end - start, abs=0.02)
    if spec.mode == "passive":
        assert m.mode_time["PASSIVE"] == pytest.approx(end - start, abs=0.02)


def test_braking_speed_loss_is_the_entry_speed(lockstep):
    # straight_braking.yaml: 100 km/h, full brake to standstill.
    _, trace, m = lockstep(BRAKING)
    assert m.entry_speed_kph == pytest.approx(100.0, abs=1.0)
    assert m.speed_loss_kph == pytest.approx(m.entry_speed_kph, abs=0.5)
    # Independent path: the wheel-speed sensors at the end of the run are (nearly) zero.
    wheels = [trace.signal("WHEEL_SPEEDS", f"WHEEL_SPEED_{w}")[-1] for w in ("FL", "FR", "RL",
                                                                             "RR")]
    assert max(abs(w) for w in wheels) < 0.5   # rad/s


def test_fishhook_entry_speed_and_speed_loss_agree_with_wheel_speeds(lockstep):
    # The metric reads RIG truth vx; the four wheel-speed sensors x the effective rolling
    # radius are an independent estimate (throttle released, small slip: 2 km/h).
    _, trace, m = lockstep(FISHHOOK)
    assert m.entry_speed_kph == pytest.approx(65.0, abs=0.5)   # fishhook: held to the gate
    radius = load_vehicle().tyre.effective_radius
    start, end = _run_window(trace)
    t = trace.time("WHEEL_SPEEDS")
    mean = np.mean([trace.signal("WHEEL_SPEEDS", f"WHEEL_SPEED_{w}")
                    for w in ("FL", "FR", "RL", "RR")], axis=0) * radius * 3.6
    wheel_loss = float(np.interp(start, t, mean) - np.interp(end, t, mean))
    assert m.speed_loss_kph == pytest.approx(wheel_loss, abs=2.0)


@pytest.mark.parametrize("spec", [FISHHOOK, FISHHOOK_PASSIVE])
def test_ltr_and_lift_time_agree_with_the_bus_truth(lockstep, spec):
    _, trace, m = lockstep(spec)
    bus_ltr = float(np.max(np.abs(trace.signal("RIG_TRUTH_EVENTS", "TRUE_LTR"))))
    assert m.max_true_ltr == pytest.approx(bus_ltr, abs=0.002)
    t = trace.time("RIG_TRUTH_EVENTS")
    lift = trace.signal("RIG_TRUTH_EVENTS", "TWO_WHEEL_LIFT")
    bus_lift_time = float(np.count_nonzero(lift)) * float(np.median(np.diff(t)))
    assert m.two_wheel_lift_time == pytest.approx(bus_lift_time, abs=0.03)


def test_passive_lifts_and_controlled_commands_torque(lockstep):
    passive, active = lockstep(FISHHOOK_PASSIVE)[2], lockstep(FISHHOOK)[2]
    assert passive.two_wheel_lift_time > 0.0 and passive.verdict == "fail"
    assert passive.peak_torque == 0.0   # throttle released, passive split of zero request
    assert 0.0 < active.rms_torque <= active.peak_torque
    assert active.mode_time["ROLLOVER_PREVENTION"] > 0.0


def test_lane_change_cones_and_path_deviation_agree_with_the_bus_and_the_derived_path(lockstep):
    _, trace, m = lockstep(LANE_CHANGE)
    assert m.cones_struck == int(trace.signal("RIG_TRUTH_EVENTS", "CONES_STRUCK")[-1])
    # The plant's path deviation on the bus, over the course (x from 0 to its end).
    x, y = course_path(trace)
    course = COURSES["iso3888_2"](load_vehicle().body.width, 1.0)
    on_course = (x >= 0.0) & (x <= course.end)
    bus_dev = np.abs(trace.at("RIG_TRUTH_EVENTS", "PATH_DEVIATION",
                              trace.time("RIG_TRUTH_MOTION")))[on_course]
    assert m.max_path_deviation == pytest.approx(float(np.max(bus_dev)), abs=0.01)
    # The path integrated from the trace (the path plot's) follows the plant's own deviation.
    derived = y - np.array([course.reference_y(v) for v in x])
    assert float(np.max(np.abs(derived[on_course]))) == pytest.approx(m.max_path_deviation,
                                                                      abs=0.1)


SPIN = RunSpec("fishhook", "passive", 100.0, "left", mismatch=Mismatch(friction_scale=0.3),
               amplitude_deg=133.854)


def test_a_spin_out_is_its_own_outcome_and_its_sideslip_is_whole(lockstep):
    # Passive fishhook at 100 km/h on mu 0.3 (6.5 x the dry road's 0.3 g angle): the car spins.
    # Independent reference: atan2 of the rig's TRUE_VY/TRUE_VX on the bus (10 ms samples).
    _, trace, m = lockstep(SPIN)
    vx = trace.signal("RIG_TRUTH_MOTION", "TRUE_VX")
    vy = trace.signal("RIG_TRUTH_MOTION", "TRUE_VY")
    moving = np.hypot(vx, vy) > 0.5
    bus = float(np.degrees(np.max(np.abs(np.arctan2(vy, vx)[moving]))))
    assert bus > 90.0
    assert m.max_sideslip_deg == pytest.approx(bus, abs=2.0)
    assert m.outcome.startswith("spin-out") and m.verdict == "fail"


def test_nhtsa_tip_up_and_lift_height_beside_the_stricter_verdict(lockstep):
    run, _, m = lockstep(FISHHOOK_PASSIVE)
    summary = run.plant_summary
    assert m.verdict == "fail" and m.two_wheel_lift_time > 0.0     # the project's rule
    assert m.max_lift_height_mm == pytest.approx(1000.0 * summary["max_lift_height"])
    assert m.max_lift_height_mm > 0.0
    assert m.tip_up == (m.max_lift_height_mm >= 50.8)
    assert ("tip-up" if m.tip_up else "two-wheel lift") in m.outcome


def test_fmvss126_from_truth_agrees_with_the_bus_yaw_rate_where_it_does_not_clip(lockstep):
    # 5A passive: yaw rate well inside the bus's +/-100 deg/s. Scoring the bus's IMU yaw rate
    # (noise 0.1 deg/s, 10 ms) through the same rule must give the truth's ratios.
    from fwid.offline import fmvss126
    from fwid.offline.truth import TruthTrace

    run, trace, m = lockstep(SINE_5A)
    score = m.fmvss126
    assert score is not None and score.factor == pytest.approx(5.0)
    assert m.verdict == score.verdict
    t = trace.time("IMU")
    truth = run.truth
    bus = TruthTrace(t, np.interp(t, truth.time, truth.handwheel),
                     trace.signal("IMU", "YAW_RATE"), np.interp(t, truth.time, truth.x),
                     np.interp(t, truth.time, truth.y), truth.amplitude, truth.reference_angle)
    from_bus = fmvss126.score(bus)
    assert math.degrees(float(np.max(np.abs(trace.signal("IMU", "YAW_RATE"))))) < 90.0
    assert from_bus.peak_yaw_rate_dps == pytest.approx(score.peak_yaw_rate_dps, rel=0.02)
    assert from_bus.ratio_1s == pytest.approx(score.ratio_1s, abs=0.02)
    assert from_bus.ratio_175s == pytest.approx(score.ratio_175s, abs=0.02)


class _Trace:
    """Just the two time series ltr_prediction_errors reads (a unit test of one function)."""

    def __init__(self, t, predicted, true_ltr):
        self.series = {"CTRL_STATUS": (t, predicted), "RIG_TRUTH_EVENTS": (t, true_ltr)}

    def time(self, message):
        return self.series[message][0]

    def signal(self, message, _name):
        return self.series[message][1]


def test_ltr_prediction_error_compares_with_the_ltr_that_happened_later():
    t = np.arange(0.0, 10.0, 0.01)
    true_ltr = 0.8 * np.sin(2.0 * t)
    perfect = _Trace(t, 0.8 * np.sin(2.0 * (t + 0.5)), true_ltr)
    errors = ltr_prediction_errors(perfect, (1.0, 9.0), 0.5)
    assert np.max(np.abs(errors)) < 1e-3
    # Only status times whose t + look-ahead is still recorded: 1.0 .. 9.0 s, every 10 ms.
    assert len(errors) == pytest.approx(801, abs=1)
    # A prediction that only repeats the present misses by 0.8 |sin(2 t) - sin(2 t + 1)|,
    # at most 1.6 sin(0.5).
    now = ltr_prediction_errors(_Trace(t, true_ltr, true_ltr), (1.0, 9.0), 0.5)
    assert np.max(np.abs(now)) == pytest.approx(1.6 * math.sin(0.5), rel=1e-3)


def test_a_false_alarm_is_rollover_mode_with_the_true_ltr_never_above_0_6():
    rollover = np.array([ControlMode.NORMAL, ControlMode.ROLLOVER_PREVENTION])
    normal = np.array([ControlMode.NORMAL, ControlMode.LATERAL_STABILITY])
    assert false_alarm(rollover, 0.6)
    assert not false_alarm(rollover, 0.601)
    assert not false_alarm(normal, 0.1)


def test_torque_smoothness_against_the_analytic_sine():
    """A 5 Hz, 100 N m oscillation on a 300 N m/s ramp, 2 s at 100 Hz: tick-to-tick RMS
    sqrt(3^2 + (200 sin(pi 5 0.01))^2 / 2), content above 2 Hz 100 / sqrt(2) (the ramp is
    removed); a 1 Hz swing has (almost) none above 2 Hz. Pairs across a gap in the hold and
    holds shorter than 0.5 s are left out."""
    def signal(n: int) -> tuple[np.ndarray, np.ndarray]:
        t = np.arange(n) * 0.01
        # a cosine over whole periods is orthogonal to the removed linear trend (a sine is not)
        return t, np.tile(300.0 * t + 100.0 * np.cos(2 * np.pi * 5.0 * t), (4, 1))

    t, torques = signal(201)   # 200 steps: whole periods
    step = torque_smoothness(t, torques, np.ones(201, dtype=bool))[0]
    assert step == pytest.approx(math.sqrt(9.0 + (200 * math.sin(math.pi * 0.05)) ** 2 / 2),
                                 rel=1e-9)
    t, torques = signal(200)   # 200 samples: whole periods
    hold = np.ones(200, dtype=bool)
    step, high, _ = torque_smoothness(t, torques, hold)
    assert high == pytest.approx(100.0 / math.sqrt(2.0), rel=1e-3)
    slow = np.tile(100.0 * np.cos(2 * np.pi * 1.0 * t), (4, 1))
    assert torque_smoothness(t, slow, hold)[1] < 5.0
    gap = hold.copy()
    gap[100] = False               # two holds of 1.0 and 0.99 s
    short = hold & (t < 0.3)       # one hold of 0.3 s: steps, no spectrum
    jump = torques.copy()
    jump[:, 100:] += 1000.0        # a step exactly where the hold is interrupted
    assert torque_smoothness(t, jump, gap)[0] == pytest.approx(step, rel=0.05)
    late = hold.copy()
    late[0] = False                # the hold starts at the second sample, after a jump
    early_jump = torques.copy()
    early_jump[:, 0] -= 1000.0
    assert torque_smoothness(t, early_jump, late)[0] == pytest.approx(step, rel=0.05)
    assert math.isnan(torque_smoothness(t, torques, short)[1])
    assert all(math.isnan(x) for x in torque_smoothness(t, torques, np.zeros(200, bool)))


def test_the_busiest_single_hold_is_reported_beside_the_pooled_figure():
    """Two holds, torques moving 10 and 40 N m per tick (alternating sign, so the RMS step is
    the step itself): pooled over their 99 + 49 steps sqrt((99 x 100 + 49 x 1600) / 148), the
    busiest hold 40. A hold of 5 ticks (4 pairs, under MIN_HOLD_STEPS) with 500 N m steps
    counts in the pooled figure only."""
    n = 200
    t = np.arange(n) * 0.01
    swing = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    torques = np.tile(np.where(np.arange(n) < 100, 5.0, 20.0) * swing, (4, 1))
    hold = np.zeros(n, dtype=bool)
    hold[:100] = True              # 99 steps of 10 N m
    hold[150:] = True              # 49 steps of 40 N m
    pooled, _, worst = torque_smoothness(t, torques, hold)
    assert pooled == pytest.approx(math.sqrt((99 * 100.0 + 49 * 1600.0) / 148), rel=1e-12)
    assert worst == pytest.approx(40.0, rel=1e-12)
    blip = torques.copy()
    blip[:, 120:125] = 250.0 * swing[120:125]
    short = hold.copy()
    short[120:125] = True          # 4 steps of 500 N m
    pooled_blip, _, worst_blip = torque_smoothness(t, blip, short)
    assert pooled_blip == pytest.approx(
        math.sqrt((99 * 100.0 + 49 * 1600.0 + 4 * 500.0 ** 2) / 152), rel=1e-12)
    assert worst_blip == pytest.approx(40.0, rel=1e-12)
    early = hold.copy()
    early[150:] = False
    assert torque_smoothness(t, torques, early)[2] == pytest.approx(10.0, rel=1e-12)


def _summary(**events) -> dict:
    quiet = {"rolled_over": False, "spun_out": False, "tip_up": False, "two_wheel_lift": False,
             "max_abs_sideslip_deg": 3.0}
    return {**quiet, **events}


@pytest.mark.parametrize(("events", "expected"), [
    ({}, "stable"),
    ({"max_abs_sideslip_deg": 10.0}, "stable"),                    # 10 deg is not beyond
    ({"max_abs_sideslip_deg": 10.5}, "|beta| > 10 deg"),
    ({"two_wheel_lift": True}, "two-wheel lift"),
    ({"two_wheel_lift": True, "tip_up": True}, "tip-up"),           # the worse name alone
    ({"spun_out": True, "max_abs_sideslip_deg": 170.0}, "spin-out"),  # no |beta| beside it
    ({"rolled_over": True, "two_wheel_lift": True, "max_abs_sideslip_deg": 12.0},
     "rollover+two-wheel lift+|beta| > 10 deg"),
])
def test_the_outcome_names_what_happened_worst_first(events, expected):
    assert outcome(_summary(**events)) == expected


class _Steering:
    """A handwheel angle series, as hold_mask reads it (a unit test of one function)."""

    def __init__(self, t, angle):
        self.t, self.angle = t, angle

    def at(self, _message, _name, times):
        return np.interp(times, self.t, self.angle)


def test_a_hold_is_an_angle_off_centre_and_within_a_degree_of_its_value_100_ms_before():
    t = np.arange(0.0, 3.0, 0.01)
    deg = np.radians
    # 0-1 s at 4 deg (centred), 1-2 s at 5.5 deg (held after 0.1 s), 2-3 s a 9 deg/s creep:
    # 0.9 deg per 0.1 s is held, 12 deg/s (1.2 deg per 0.1 s) is not.
    creep = np.where(t < 2.0, 0.0, t - 2.0)
    angle = np.where(t < 1.0, deg(4.0), deg(5.5)) + deg(9.0) * creep
    hold = hold_mask(_Steering(t, angle), t)
    assert not hold[(t > 0.2) & (t < 1.0)].any()
    assert hold[(t > 1.11) & (t < 3.0)].all() and not hold[(t > 1.0) & (t < 1.09)].any()
    faster = np.where(t < 1.0, deg(4.0), deg(5.5)) + deg(12.0) * creep
    assert not hold_mask(_Steering(t, faster), t)[t > 2.11].any()


def _rules_summary(**events) -> dict:
    return {**_summary(), "cones_struck": 0, "aborted": False, **events}


@pytest.mark.parametrize(("kind", "events", "verdict"), [
    ("fishhook", {}, "pass"),
    ("fishhook", {"two_wheel_lift": True}, "fail"),
    ("fishhook", {"max_abs_sideslip_deg": STABLE_SIDESLIP_DEG}, "pass"),   # not beyond
    ("fishhook", {"max_abs_sideslip_deg": STABLE_SIDESLIP_DEG + 0.1}, "fail"),
    ("lane_change", {}, "pass"),
    ("lane_change", {"cones_struck": 1}, "fail"),
    ("lane_change", {"aborted": True}, "fail"),
    ("lane_change", {"two_wheel_lift": True}, "fail"),
    ("lane_change", {"max_abs_sideslip_deg": STABLE_SIDESLIP_DEG + 0.1}, "fail"),
    ("sine_with_dwell", {}, "n/a"),          # no 1 ms truth: not scored
    ("step_steer", {"two_wheel_lift": True}, "n/a"),
])
def test_each_kind_is_judged_by_its_own_rule(kind, events, verdict):
    assert judge(kind, _rules_summary(**events))[0] == verdict


def test_a_sine_with_dwell_takes_the_fmvss126_verdict():
    score = Fmvss126Score(amplitude_deg=100.0, factor=5.0, direction="left", bos=2.0,
                          cos=3.1, peak_time=3.4, peak_yaw_rate_dps=30.0, ratio_1s=0.5,
                          ratio_175s=0.1, displacement=2.0, displacement_required=True,
                          verdict="fail", failures="yaw ratio")
    assert judge("sine_with_dwell", _rules_summary(), score) == ("fail", RULE)


def test_the_run_figures_are_their_definitions_on_the_bus(lockstep):
    """Yaw-rate tracking error, rear slip (eq. 12 sign), torque RMS, fail-safe time and the LTR
    prediction's RMS error recomputed from the raw bus signals of the run window."""
    _, trace, m = lockstep(FISHHOOK)
    start, end = _run_window(trace)
    status_t = trace.time("CTRL_STATUS")
    run = (status_t >= start) & (status_t <= end)
    error = (np.interp(status_t, trace.time("IMU"), trace.signal("IMU", "YAW_RATE"))
             - trace.signal("CTRL_STATUS", "YAW_RATE_REF"))[run]
    assert m.yaw_rate_rms_error_dps == pytest.approx(
        math.degrees(math.sqrt(np.mean(error ** 2))), rel=1e-9)
    motion_t = trace.time("RIG_TRUTH_MOTION")
    inside = (motion_t >= start) & (motion_t <= end)
    vx = trace.signal("RIG_TRUTH_MOTION", "TRUE_VX")[inside]
    vy = trace.signal("RIG_TRUTH_MOTION", "TRUE_VY")[inside]
    r = np.interp(motion_t[inside], trace.time("IMU"), trace.signal("IMU", "YAW_RATE"))
    lr = load_vehicle().body.cg_to_rear_axle
    rear = np.degrees(np.arctan((vy - lr * r) / vx))   # vx > 1 m/s throughout the run
    assert m.max_rear_slip_deg == pytest.approx(np.max(np.abs(rear)), rel=1e-9)
    cmd_t = trace.time("MOTOR_TORQUE_CMD")
    sent = np.stack([trace.signal("MOTOR_TORQUE_CMD", f"TORQUE_CMD_{w}")
                     for w in WHEELS])[:, (cmd_t >= start) & (cmd_t <= end)]
    assert m.rms_torque == pytest.approx(math.sqrt(np.mean(sent ** 2)), rel=1e-9)
    assert m.peak_torque == np.max(np.abs(sent))
    assert m.failsafe_time == 0.0                       # a healthy run never fails safe
    errors = ltr_prediction_errors(trace, (start, end), 0.5)
    assert m.ltr_prediction_rms_error == pytest.approx(math.sqrt(np.mean(errors ** 2)),
                                                       rel=1e-9)
