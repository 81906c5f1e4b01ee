"""The run record's lift events, counted by hand over a scripted sequence of loads."""

from __future__ import annotations

import pytest

from fwid.plant_emulator.record import RunRecord

H = 0.001
DOWN = (4000.0, 4000.0, 3500.0, 3500.0)
FL_UP = (0.0, 8000.0, 3500.0, 3500.0)
LEFT_UP = (0.0, 8000.0, 0.0, 7000.0)


def run(loads_per_step, heights=(0.0, 0.0, 0.0, 0.0)) -> RunRecord:
    record = RunRecord()
    for k, loads in enumerate(loads_per_step):
        lift = heights if loads is LEFT_UP else (0.0, 0.0, 0.0, 0.0)
        record.update(k * H, H, loads, 0.0, 0.0, 0.0, 0.0, lift, False, False)
    return record


def test_a_lift_ends_when_the_wheel_lands_and_the_next_lift_is_a_new_event():
    record = run([DOWN] * 5 + [FL_UP] * 3 + [DOWN] * 4 + [FL_UP] * 2 + [DOWN] * 3)
    assert [(e.wheel, e.start) for e in record.wheel_lifts] == [
        ("FL", pytest.approx(5 * H)), ("FL", pytest.approx(12 * H))]
    assert [e.duration for e in record.wheel_lifts] == [pytest.approx(3 * H),
                                                        pytest.approx(2 * H)]
    assert not record.two_wheel_lifts


def test_a_two_wheel_lift_keeps_the_lower_wheel_height_and_ends_with_it():
    heights = (0.06, 0.0, 0.04, 0.0)
    record = run([DOWN] * 2 + [LEFT_UP] * 4 + [DOWN] * 2 + [LEFT_UP] + [DOWN], heights)
    assert [e.wheel for e in record.two_wheel_lifts] == ["LEFT", "LEFT"]
    first, second = record.two_wheel_lifts
    assert first.duration == pytest.approx(4 * H) and second.duration == pytest.approx(H)
    assert first.max_height == pytest.approx(0.04)   # both left wheels at least this high
    assert record.two_wheel_lift_time == pytest.approx(5 * H)
    assert not record.tip_up   # 40 mm < 2 in
    assert sorted(e.wheel for e in record.wheel_lifts) == ["FL", "FL", "RL", "RL"]
