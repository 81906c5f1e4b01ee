"""fwid-offline trace against the manoeuvre's definition, the bus frames and the run's metrics."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from fwid.offline.cli import main
from fwid.offline.lockstep import RunSpec
from fwid.offline.tick_trace import HEADER, TORQUE_SIGNALS, tick_rows
from fwid.plant_emulator.settings import load_plant_settings

STEP = RunSpec("step_steer", "active", 80.0, "left", amplitude_deg=30.0)
STEER_START, STEER_RATE, AMPLITUDE = 2.0, 500.0, 30.0   # config/manoeuvres/step_steer.yaml
LOOKAHEAD = 0.5                                         # n_predict x step
QUANTUM = 0.1                                           # deg, STEER_WHEEL_ANGLE resolution
# The sensor's white noise (config/plant.yaml), 4 sigma, plus the DBC rounding.
SENSOR_BOUND = (4.0 * math.degrees(load_plant_settings().sensors.noise["STEER_WHEEL_ANGLE"])
                + QUANTUM / 2)


def _ramp(t: np.ndarray) -> np.ndarray:
    return np.clip(STEER_RATE * (t - STEER_START), 0.0, AMPLITUDE)


@pytest.fixture(scope="module")
def step(lockstep):
    _, trace, metrics = lockstep(STEP)
    return trace, metrics, tick_rows(trace, 0.0, math.inf, LOOKAHEAD)


def test_one_row_per_status_frame_inside_the_window(lockstep):
    _, trace, _ = lockstep(STEP)
    rows = tick_rows(trace, 1.95, 2.25, LOOKAHEAD)
    status_t = trace.time("CTRL_STATUS")
    assert [r.time for r in rows] == list(status_t[(status_t >= 1.95) & (status_t <= 2.25)])
    assert len(rows) == 30


def test_the_handwheel_follows_the_step_steer_as_defined(step):
    _, _, rows = step
    t = np.array([r.time for r in rows])
    handwheel = np.array([r.handwheel_deg for r in rows])
    # The newest STEERING frame is at most one 10 ms period (plus the 1 ms tick delay) old.
    low, high = _ramp(t - 0.011) - SENSOR_BOUND, _ramp(t) + SENSOR_BOUND
    assert np.all((handwheel >= low) & (handwheel <= high))
    assert np.ptp(handwheel) == pytest.approx(AMPLITUDE, abs=2 * SENSOR_BOUND)


def test_columns_are_frames_held_not_interpolated(step):
    trace, _, rows = step
    sent = set(np.round(np.degrees(trace.signal("STEERING", "STEER_WHEEL_ANGLE")), 6))
    assert all(round(r.handwheel_deg, 6) in sent for r in rows)
    commands = set(zip(*(trace.signal("MOTOR_TORQUE_CMD", s) for s in TORQUE_SIGNALS),
                       strict=True))
    assert all(r.torques in commands for r in rows)
    # The ramp moves 5 deg per frame: an interpolated column would fall between the frames.
    ramping = [r for r in rows if STEER_START + 0.02 < r.time < STEER_START + 0.05]
    assert ramping and all(r.handwheel_deg % 5.0 < 0.2 or r.handwheel_deg % 5.0 > 4.8
                           for r in ramping)


def test_the_true_ltr_ahead_is_the_true_ltr_one_look_ahead_later(step):
    trace, _, rows = step
    times = np.array([r.time for r in rows])
    truth_end = trace.time("RIG_TRUTH_EVENTS")[-1]
    for i, row in enumerate(rows):
        if row.time + LOOKAHEAD > truth_end:
            assert math.isnan(row.ltr_true_ahead)   # past the recording's end
            continue
        # The tick one look-ahead later sits within a millisecond of t + 0.5 s.
        later = int(np.argmin(np.abs(times - (row.time + LOOKAHEAD))))
        assert row.ltr_true_ahead == pytest.approx(rows[later].ltr_true, abs=0.01), i
    assert sum(math.isnan(r.ltr_true_ahead) for r in rows) == pytest.approx(50, abs=1)
    # During the step the true LTR climbs by far more than the tolerance over one look-ahead.
    onset = next(r for r in rows if r.time >= STEER_START)
    assert onset.ltr_true_ahead - onset.ltr_true > 0.2


def test_the_rows_modes_add_up_to_the_metrics_mode_times(step):
    trace, metrics, _ = step
    # The metrics count the manoeuvre's running phase only (RIG_TRUTH_EVENTS.MANOEUVRE_PHASE 2).
    phase_t = trace.time("RIG_TRUTH_EVENTS")
    running = phase_t[trace.signal("RIG_TRUTH_EVENTS", "MANOEUVRE_PHASE") == 2]
    rows = tick_rows(trace, running[0], running[-1], LOOKAHEAD)
    for mode, seconds in metrics.mode_time.items():
        ticks = sum(r.mode == mode for r in rows)
        assert ticks * 0.01 == pytest.approx(seconds, abs=0.02), mode
    assert metrics.mode_time["ROLLOVER_PREVENTION"] > 0.0


def test_a_window_that_ends_before_it_starts_is_an_error(step):
    trace, _, _ = step
    with pytest.raises(ValueError, match="before start"):
        tick_rows(trace, 3.0, 2.0, LOOKAHEAD)


def test_the_command_prints_and_writes_the_window(tmp_path, capsys):
    out = tmp_path / "ticks.csv"
    assert main(["trace", "step_steer", "--amplitude-deg", "30", "--from", "2.0", "--to",
                 "2.049", "--csv", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "step_steer_80kph_30deg_left active: 5 ticks" in printed
    with out.open() as f:
        table = list(csv.reader(f))
    assert tuple(table[0]) == HEADER and len(table) == 6
    assert [float(row[0]) for row in table[1:]] == sorted(float(row[0]) for row in table[1:])
