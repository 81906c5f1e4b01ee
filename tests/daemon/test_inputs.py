"""The snapshot the core is handed every tick: the newest value of each input and when its
frame was sent (on the sender's cycle grid, read from the receive times). The extrapolation of
the handwheel and the estimators' derivatives are timed by those: a tick that comes before its
cycle's frame sees the previous sample again, and timed by the ticks that reads as no change
and the next sample as a double one; timed by the receive times, each frame's varying latency
reads as motion."""

from __future__ import annotations

import math
import random
from collections.abc import Callable

import numpy as np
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
RAMP_RATE = math.radians(100.0 * RAMP_STEP_DEG)   # rad/s


def _control() -> tuple[ControlTick, StabilityController, FrameEncoder]:
    core = StabilityController(VEHICLE, load_tuning())
    control = ControlTick(load_daemon_settings(), VEHICLE, core)
    return control, core, FrameEncoder(Contract(), published_signers())


def _steering(cycle: int) -> dict[str, float]:
    return {"STEER_WHEEL_ANGLE": math.radians(RAMP_STEP_DEG * cycle),
            "STEER_WHEEL_RATE": RAMP_RATE}


def _receive_all_but(control: ControlTick, encoder: FrameEncoder,
                     values: dict[str, dict[str, float]], skipped: tuple[str, ...],
                     now: float) -> None:
    """Every message of ``values`` but the ``skipped`` ones, received at ``now``."""
    for name, signals in values.items():
        if name not in skipped:
            control.receive(*encoder.encode(name, signals), now)


def test_the_snapshot_carries_each_inputs_send_time():
    control, _, encoder = _control()
    never = snapshot(control.store, 1.0)
    assert never.sample_times.steering is None and never.sample_time("steering") == 1.0
    for cycle in range(51):   # (frames are used once the freshness values are in sync)
        control.receive(*encoder.encode("STEERING", _steering(cycle)), 0.5 + 0.01 * cycle)
        control.receive(*encoder.encode("IMU", steady_values(0.3)["IMU"]), 0.503 + 0.01 * cycle)
    m = snapshot(control.store, 1.004)
    assert m.validity.steering and m.sample_time("steering") == pytest.approx(0.5 + 0.01 * 50)
    assert m.validity.imu and m.sample_time("imu") == pytest.approx(0.503 + 0.01 * 50)
    assert m.sample_times.wheel_speeds is None   # never received


def _fitted_ramp_rates(cycles: int, settled: int, tick_offset: float,
                       steering_delay: Callable[[int], float]) -> list[float]:
    """The fitted handwheel rate on each tick from cycle ``settled`` of a 300 deg/s ramp whose
    STEERING frame of cycle k arrives ``steering_delay(k)`` after the other inputs; the tick
    comes ``tick_offset`` after them (a frame later than that is seen by the next tick)."""
    control, core, encoder = _control()
    values = steady_values(VEHICLE.tyre.effective_radius)
    fitted = []
    for cycle in range(cycles):
        now = 1.0 + 0.01 * cycle
        _receive_all_but(control, encoder, values, ("STEERING",), now)
        steering = encoder.encode("STEERING", _steering(cycle))
        delay = steering_delay(cycle)
        if delay <= tick_offset:
            control.receive(*steering, now + delay)
        control.tick(now + tick_offset)
        if delay > tick_offset:
            control.receive(*steering, now + delay)
        if cycle >= settled:
            fitted.append(core.steering.coefficients()[1])
    return fitted


def test_a_tick_before_its_steering_frame_does_not_bend_the_fit():
    """Sender and receiver clocks drift: every seventh cycle the steering frame arrives 3 ms
    after the tick it belongs to (which therefore sees the previous frame again) and before
    the next. Timed by its frame, the 300 deg/s ramp is extrapolated at 300 deg/s on every
    tick; timed by the tick, the repeated angle and the double step after it read as a rate
    up to 11 % off."""
    fitted = _fitted_ramp_rates(60, 20, 0.001, lambda cycle: 0.004 if cycle % 7 == 3 else 0.0)
    assert fitted == pytest.approx([RAMP_RATE] * len(fitted), rel=1e-3)


def test_late_frames_do_not_bend_the_wheel_and_yaw_accelerations():
    """The wheels spin up at 40 rad/s^2 and the yaw rate rises at 30 deg/s^2 (whole steps of
    the bus's 0.05 rad/s and 0.025 deg/s); every seventh cycle the WHEEL_SPEEDS and IMU
    frames arrive 3 ms after their tick. Timed by the frames, the estimator's filtered wheel
    and yaw accelerations stay on the ramps' slopes; timed by the ticks, the repeat reads as
    zero and the sample after it as double (a third off each way through the 20 ms filters)."""
    control, core, encoder = _control()
    values = steady_values(VEHICLE.tyre.effective_radius)
    wheel_step, yaw_step = 0.4, math.radians(0.3)   # per 10 ms cycle
    omega0 = values["WHEEL_SPEEDS"]["WHEEL_SPEED_FL"]
    ramps = ("WHEEL_SPEEDS", "IMU")
    seen = []
    for cycle in range(60):
        now = 1.0 + 0.01 * cycle
        late = cycle % 7 == 3
        ramped = {**values,
                  "WHEEL_SPEEDS": {k: omega0 + wheel_step * cycle for k in values["WHEEL_SPEEDS"]},
                  "IMU": {**values["IMU"], "YAW_RATE": yaw_step * cycle}}
        _receive_all_but(control, encoder, ramped, ramps, now)
        held = [encoder.encode(name, ramped[name]) for name in ramps]
        for frame in () if late else held:
            control.receive(*frame, now)
        control.tick(now + 0.001)
        for frame in held if late else ():
            control.receive(*frame, now + 0.004)
        if cycle >= 30:   # the filters have settled on the ramps
            estimator = core.estimator
            seen.append([f.value for f in estimator.forces.accel] + [estimator.yaw_accel.value])
    seen_array = np.array(seen)
    assert seen_array[:, :4] == pytest.approx(np.full((len(seen), 4), wheel_step / 0.01),
                                              rel=1e-3)
    assert seen_array[:, 4] == pytest.approx(np.full(len(seen), yaw_step / 0.01), rel=1e-3)


def test_the_steering_frames_latency_does_not_bend_the_fit():
    """Each steering frame of the 300 deg/s ramp arrives 0..4 ms after it was sent (the
    real-time rig's latency, varying from frame to frame). Timed on the sender's grid the fit
    keeps the ramp's rate within 1 % (0.7 % here); timed by the receive times, up to 4.6 % off."""
    rng = random.Random(11)
    fitted = _fitted_ramp_rates(80, 40, 0.0045, lambda cycle: rng.uniform(0.0, 0.004))
    assert fitted == pytest.approx([RAMP_RATE] * len(fitted), rel=0.01)
