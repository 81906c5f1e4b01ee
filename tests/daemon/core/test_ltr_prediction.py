"""The LTR prediction: the driver-steering extrapolation (fit, window, profile) and the eq. (15)
rollout against Euler steps by hand."""

from __future__ import annotations

import dataclasses
import math

import pytest

from fwid.daemon.core.ltr_prediction import LtrPredictor, SteeringExtrapolator, steering_profile
from fwid.daemon.core.vehicle_model import VehicleModel


def _profile(tuning, samples):
    return steering_profile(_fitted(tuning.prediction, samples).coefficients(),
                            tuning.prediction)


def _without_ramp_end_rule(tuning):
    """The fit alone: no ramp is fast enough to count as one whose end restarts the window."""
    return dataclasses.replace(tuning, prediction=dataclasses.replace(
        tuning.prediction, steering_ramp_end_rate_deg_s=3000.0))


@pytest.mark.parametrize("ramp_end_rule", [True, False])
def test_ramp_end_does_not_invent_a_reversal(tuning, ramp_end_rule):
    """A 720 deg/s ramp ending inside the fit window bends the fit; the extrapolation must stay
    at or beyond the held angle, never swing back (the single-tick sign flips)."""
    if not ramp_end_rule:
        tuning = _without_ramp_end_rule(tuning)
    rate, end = math.radians(720.0), 0.25
    samples = [(k * 0.01, rate * min(k * 0.01, end)) for k in range(33)]
    profile = _profile(tuning, samples)
    held = rate * end
    assert all(profile.angle(k * 0.02) > 0.9 * held for k in range(25))


def test_a_ramps_end_restarts_the_window_at_its_corner(tuning):
    """A 500 deg/s step steer to 15 deg: 10 ms after the wheel stopped, the samples before the
    corner have left the window and the angle is held (the ramp's fit extrapolated it for
    another 0.16 s). While the ramp runs, it is fitted as before."""
    p = tuning.prediction
    rate = math.radians(500.0)
    ramp = [(k * 0.01, 0.0) for k in range(10)] + [
        (0.1 + k * 0.01, rate * k * 0.01) for k in range(1, 4)]           # 5, 10, 15 deg
    during = _fitted(p, ramp).coefficients()
    assert during[1] > 0.5 * rate
    held = rate * 0.03
    ex = _fitted(p, [*ramp, (0.14, held)])
    assert list(ex.samples) == [(0.13, held), (0.14, held)]
    assert ex.coefficients() == (held, 0.0, 0.0)
    later = _fitted(p, ramp + [(0.14 + k * 0.01, held) for k in range(5)]).coefficients()
    assert later == pytest.approx((held, 0.0, 0.0), abs=1e-9)


@pytest.mark.parametrize(("next_rate_share", "restarts"), [(0.2, True), (0.3, False)])
def test_a_ramp_end_is_a_fall_to_the_ratio_of_the_rate_before(tuning, next_rate_share,
                                                              restarts):
    """The rule's two figures: the interval before at least 100 deg/s (config), the newest at
    most 0.25 of it; and not after a slower one (90 deg/s, ending just as abruptly)."""
    p = tuning.prediction
    assert (p.steering_ramp_end_rate_deg_s, p.steering_ramp_end_ratio) == (100.0, 0.25)
    for ramp_dps, expect in ((120.0, restarts), (90.0, False)):
        rate = math.radians(ramp_dps)
        samples = [(k * 0.01, rate * k * 0.01) for k in range(8)]
        samples.append((0.08, samples[-1][1] + next_rate_share * rate * 0.01))
        assert (len(_fitted(p, samples).samples) == 2) == expect, ramp_dps


def test_extrapolated_rate_is_clamped(tuning):
    """A steering step (quantised sample jump) extrapolates at most at the handwheel's maximum
    rate over the hold time."""
    samples = [(k * 0.01, 0.0 if k < 14 else 1.0) for k in range(16)]
    profile = _profile(tuning, samples)
    p = tuning.prediction
    assert abs(profile.c1) <= p.max_steering_wheel_rate
    assert profile.angle(1.0) <= 1.0 + p.max_steering_wheel_rate * p.steering_hold_after


def _fitted(tuning, samples, sensor_rate=0.0):
    ex = SteeringExtrapolator(tuning)
    for t, angle in samples:
        ex.add(t, angle, sensor_rate)
    return ex


def test_a_stall_in_the_window_hands_the_rate_to_the_sensor_until_it_has_left(tuning):
    """The HIL rig's once-a-second stall (a 49 ms gap between two ticks, the sender stalled
    too, then caught up with a jump): while the gap is inside the fit window the extrapolation
    is the newest angle at the sensor's own rate; once the window holds only regular samples
    the fit is back."""
    rate, sensor = math.radians(230.0), math.radians(200.0)
    before = [(k * 0.01, rate * k * 0.01) for k in range(10)]          # up to t = 0.09 s
    # After the gap the sender goes on from where it stopped: one step further per sample.
    after = [(0.139 + k * 0.01, rate * (0.10 + k * 0.01)) for k in range(40)]
    samples = before + after
    times = [t for t, _ in samples]
    window = tuning.prediction.steering_fit_window
    for n in range(11, len(samples) + 1):
        c = _fitted(tuning.prediction, samples[:n], sensor).coefficients()
        gap_inside = times[n - 1] - window <= 0.09
        if gap_inside:
            assert c == (samples[n - 1][1], sensor, 0.0)
        else:
            assert c[1] == pytest.approx(rate, rel=1e-6) and c[1] != sensor


def test_tick_jitter_below_the_stall_factor_keeps_the_fit(tuning):
    """Ticks 1-19 ms apart (the offline runner's largest tick jitter on a 10 ms period) are not a
    stall: the fit, not the sensor's rate, extrapolates a 300 deg/s ramp."""
    import random

    rng = random.Random(3)
    t, times = 0.0, []
    for _ in range(40):
        t += 0.001 + 0.018 * rng.random()
        times.append(t)
    rate = math.radians(300.0)
    c = _fitted(tuning.prediction, [(x, rate * x) for x in times], 0.123).coefficients()
    assert c[1] == pytest.approx(rate, rel=1e-6)


def test_the_fit_recovers_a_quadratic_about_the_newest_sample(tuning):
    def y(t):
        return 0.1 + 0.5 * t - 0.8 * t * t

    times = [k * 0.01 for k in range(16)]
    c0, c1, c2 = _fitted(tuning.prediction, [(t, y(t)) for t in times]).coefficients()
    t_now = times[-1]
    assert c0 == pytest.approx(y(t_now), abs=1e-9)
    assert c1 == pytest.approx(0.5 - 1.6 * t_now, abs=1e-7)
    assert c2 == pytest.approx(-0.8, abs=1e-5)
    three = _fitted(tuning.prediction, [(t, y(t)) for t in times[:3]]).coefficients()
    assert three == pytest.approx((y(0.02), 0.5 - 1.6 * 0.02, -0.8), abs=1e-9)


def test_the_fit_window_keeps_samples_younger_than_the_window(tuning):
    p = dataclasses.replace(tuning.prediction, steering_fit_window=0.125)
    ex = _fitted(p, [(k / 64, 10.0 + k) for k in range(40)])   # exact binary times
    assert [t for t, _ in ex.samples] == [k / 64 for k in range(32, 40)]


def test_the_window_holds_sixteen_samples_at_100_hz_whatever_the_rounding(tuning):
    """Times summed in 10 ms steps are not multiples of 0.01: the sample one window old sat
    on either side of the edge, and the fit used 16 or 17 samples from tick to tick (enough to
    move FMVSS 126 5A's lateral displacement by 0.02 m)."""
    ex = SteeringExtrapolator(tuning.prediction)
    t, counts = 2.0, set()
    for k in range(300):
        t += 0.01
        ex.add(t, 0.001 * k, 0.0)
        if k >= 16:
            counts.add(len(ex.samples))
    assert tuning.prediction.steering_fit_window == pytest.approx(0.16)
    assert counts == {16}


def test_a_repeat_of_the_newest_frame_is_not_a_new_sample(tuning):
    """A tick with no new steering frame hands the core the same frame again: it adds
    nothing; a sample older than the newest is ignored; one at its time replaces it."""
    ex = _fitted(tuning.prediction, [(0.0, 0.1), (0.01, 0.2), (0.01, 0.2)])
    assert list(ex.samples) == [(0.0, 0.1), (0.01, 0.2)]
    ex.add(0.005, 0.9, 0.0)
    assert list(ex.samples) == [(0.0, 0.1), (0.01, 0.2)]
    ex.add(0.01, 0.25, 0.0)
    assert list(ex.samples) == [(0.0, 0.1), (0.01, 0.25)]


def test_too_few_samples_give_the_latest_angle_held(tuning):
    p = tuning.prediction
    assert SteeringExtrapolator(p).coefficients() == (0.0, 0.0, 0.0)
    assert _fitted(p, [(0.0, 0.3), (0.01, 0.4)]).coefficients() == (0.4, 0.0, 0.0)
    assert _fitted(p, [(0.5, 0.3)] * 3).coefficients() == (0.3, 0.0, 0.0)   # no time spread


def test_profile_decelerates_to_the_vertex_or_continues_the_rate(tuning):
    p = tuning.prediction
    assert p.steering_hold_after == 0.25
    decelerating = steering_profile((0.1, 2.0, -5.0), p)      # vertex at 0.2 s < hold
    assert decelerating.hold == pytest.approx(0.2)
    assert decelerating.angle(0.3) == pytest.approx(0.1 + 2.0 * 0.2 - 5.0 * 0.04)
    accelerating = steering_profile((0.1, 1.0, 3.0), p)
    assert accelerating.c2 == 0.0 and accelerating.hold == 0.25
    assert accelerating.angle(1.0) == pytest.approx(0.35)
    fast = steering_profile((0.0, -100.0, 0.0), p)
    assert fast.c1 == -p.max_steering_wheel_rate
    assert steering_profile((100.0, 0.0, 0.0), p).angle(0.0) == p.max_steering_wheel_angle


def test_the_rollout_is_eulers_method_on_the_model(vehicle, tuning):
    """Two steps by hand with the model's own derivatives: steering at tau = 0 and h through
    the steering ratio, loads from roll, roll rate and the accelerations, ax = vx_dot - vy r."""
    model = VehicleModel(vehicle)
    p = dataclasses.replace(tuning.prediction, n_predict=2)
    ratio, h, mu = vehicle.driveline.steering_ratio, p.step, 1.0
    steering = steering_profile((0.5, 1.0, 0.0), p)
    forces = (300.0, 300.0, 300.0, 300.0)
    state = (20.0, 0.2, 0.3, 0.02, 0.05)
    ay, ax = 5.0, 0.3
    x, a_y, a_x = state, ay, ax
    for k in range(2):
        fz = model.wheel_loads(x[3], x[4], a_y, a_x)
        out = model.derivatives(x, forces, steering.angle(k * h) / ratio, fz, mu)
        x = tuple(x[i] + h * out.xdot[i] for i in range(5))
        a_y, a_x = out.lateral_accel, out.xdot[0] - x[1] * x[2]
    expected = model.load_transfer_ratio(x[3], x[4], a_y)
    got = LtrPredictor(model, p, ratio).predict(state, steering, forces, mu, ay, ax)
    assert got.ltr == pytest.approx(expected, rel=1e-12)
    assert (got.roll, got.roll_rate) == pytest.approx((x[3], x[4]), rel=1e-12)
    assert got.peak_ltr >= abs(got.ltr)
    assert got.peak_ltr >= abs(model.load_transfer_ratio(state[3], state[4], ay))


def test_a_stopped_vehicle_predicts_no_transfer(vehicle, tuning):
    model = VehicleModel(vehicle)
    state = (0.5, 0.0, 0.0, 0.01, 0.0)
    got = LtrPredictor(model, tuning.prediction, 16.0).predict(
        state, steering_profile((0.0, 0.0, 0.0), tuning.prediction), (0.0,) * 4, 1.0, 2.0, 0.0)
    assert got.ltr == 0.0 and got.roll == 0.01
    assert got.peak_ltr == abs(model.load_transfer_ratio(0.01, 0.0, 2.0))


def test_a_fit_against_the_net_motion_holds_the_angle(tuning):
    """Ramp, then hold inside the window: the fit's rate at the newest sample opposes the
    window's net motion, so the extrapolation holds (c1 = c2 = 0) at the fitted angle."""
    rate, end = math.radians(720.0), 0.25
    p = _without_ramp_end_rule(tuning).prediction
    ex = _fitted(p, [(k * 0.01, rate * min(k * 0.01, end)) for k in range(33)])
    c0, c1, c2 = ex.coefficients()
    assert (c1, c2) == (0.0, 0.0) and c0 == pytest.approx(rate * end, rel=0.05)


def test_samples_at_only_two_times_give_the_latest_angle_held(tuning):
    p = tuning.prediction
    assert _fitted(p, [(0.0, 1.0), (0.0, 1.0), (0.01, 2.0)]).coefficients() == (2.0, 0.0, 0.0)
    assert _fitted(p, [(0.3, 1.0), (0.3, 1.5), (0.3, 2.0)]).coefficients() == (2.0, 0.0, 0.0)
