"""The run figures against independent references: the bus's own truth signals (the metrics
read the plant's full-resolution summary), the manoeuvre's definition, physics."""

from __future__ import annotations

import numpy as np
import pytest

from fwid.config.vehicle import load_vehicle
from fwid.offline.lockstep import RunSpec
from fwid.offline.metrics import MODE_NAMES
from fwid.offline.path import course_path
from fwid.plant_emulator.courses import COURSES

FISHHOOK = RunSpec("fishhook", "active", 65.0, "left")
FISHHOOK_PASSIVE = RunSpec("fishhook", "passive", 65.0, "left")
BRAKING = RunSpec("straight_braking", "active")
LANE_CHANGE = RunSpec("iso3888_2", "active", 45.0, "left")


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
