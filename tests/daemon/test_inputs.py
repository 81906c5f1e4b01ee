"""The snapshot the core is handed every tick: the newest value of each input and, for the
steering, when its frame arrived (the extrapolation of the handwheel is timed by the frames,
not by the ticks)."""

from __future__ import annotations

import math

import pytest

from fwid.config.keys import published_signers
from fwid.config.vehicle import load_vehicle
from fwid.daemon.core.controller import StabilityController
from fwid.daemon.core.tuning import load_tuning
from fwid.daemon.inputs import snapshot
from fwid.daemon.settings import load_daemon_settings
from fwid.daemon.tick import ControlTick
from fwid.dbc.contract import Contract, FrameEncoder

from ..support.scripted_vehicle import steady_values

VEHICLE = load_vehicle()
RAMP_STEP_DEG = 3.0   # per 10 ms cycle: a 300 deg/s ramp on the DBC's 0.1 deg grid


def _control() -> tuple[ControlTick, StabilityController, FrameEncoder]:
    core = StabilityController(VEHICLE, load_tuning())
    control = ControlTick(load_daemon_settings(), VEHICLE, core)
    return control, core, FrameEncoder(Contract(), published_signers())


def _steering(cycle: int) -> dict[str, float]:
    return {"STEER_WHEEL_ANGLE": math.radians(RAMP_STEP_DEG * cycle),
            "STEER_WHEEL_RATE": math.radians(100.0 * RAMP_STEP_DEG)}


def test_the_snapshot_carries_the_steering_frames_receive_time():
    control, _, encoder = _control()
    assert snapshot(control.store, 1.0).steering_time is None   # never received
    for cycle in range(51):   # (frames are used once the freshness values are in sync)
        control.receive(*encoder.encode("STEERING", _steering(cycle)), 0.5 + 0.01 * cycle)
    control.receive(*encoder.encode("IMU", steady_values(0.3)["IMU"]), 1.003)
    m = snapshot(control.store, 1.004)
    assert m.validity.steering and m.steering_time == 0.5 + 0.01 * 50


def test_a_tick_before_its_steering_frame_does_not_bend_the_fit():
    """Sender and receiver clocks drift: every seventh cycle the steering frame arrives 3 ms
    after the tick it belongs to (which therefore sees the previous frame again) and before
    the next. Timed by its frame, the 300 deg/s ramp is extrapolated at 300 deg/s on every
    tick; timed by the tick, the repeated angle and the double step after it read as a rate
    up to 11 % off."""
    control, core, encoder = _control()
    values = steady_values(VEHICLE.tyre.effective_radius)
    rate = math.radians(100.0 * RAMP_STEP_DEG)
    fitted = []
    for cycle in range(60):
        now = 1.0 + 0.01 * cycle
        late = cycle % 7 == 3
        for name, signals in values.items():
            if name != "STEERING":
                control.receive(*encoder.encode(name, signals), now)
        steering = encoder.encode("STEERING", _steering(cycle))
        if not late:
            control.receive(*steering, now)
        control.tick(now + 0.001)
        if late:
            control.receive(*steering, now + 0.004)
        if cycle >= 20:
            fitted.append(core.steering.coefficients()[1])
    assert fitted == pytest.approx([rate] * len(fitted), rel=1e-3)
