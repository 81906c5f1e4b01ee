"""Driver-steering extrapolation of the LTR prediction (eq. 15 rollout input)."""

from __future__ import annotations

import math

from fwid.daemon.core.ltr_prediction import SteeringExtrapolator, steering_profile


def _profile(tuning, samples):
    ex = SteeringExtrapolator(tuning.prediction)
    for t, angle in samples:
        ex.add(t, angle)
    return steering_profile(ex.coefficients(), tuning.prediction)


def test_ramp_end_does_not_invent_a_reversal(tuning):
    """A 720 deg/s ramp ending inside the fit window bends the fit; the extrapolation must stay
    at or beyond the held angle, never swing back (the single-tick sign flips)."""
    rate, end = math.radians(720.0), 0.25
    samples = [(k * 0.01, rate * min(k * 0.01, end)) for k in range(33)]
    profile = _profile(tuning, samples)
    held = rate * end
    assert all(profile.angle(k * 0.02) > 0.9 * held for k in range(25))


def test_extrapolated_rate_is_clamped(tuning):
    """A steering step (quantised sample jump) extrapolates at most at the handwheel's maximum
    rate over the hold time."""
    samples = [(k * 0.01, 0.0 if k < 14 else 1.0) for k in range(16)]
    profile = _profile(tuning, samples)
    p = tuning.prediction
    assert abs(profile.c1) <= p.max_steering_wheel_rate
    assert profile.angle(1.0) <= 1.0 + p.max_steering_wheel_rate * p.steering_hold_after
