"""The estimators' small filters against their closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwid.daemon.core.estimation.filters import (
    MAX_SAMPLE_GAP,
    ComplementaryFilter,
    FilteredDerivative,
    LowPass,
)

DT = 0.01
TAU = 0.02


def test_complementary_filter_follows_a_ramp_without_lag_when_the_rate_is_right():
    """Measurement r = a t and rate a: the estimate stays on the ramp (a low pass of the same
    time constant lags it by a tau)."""
    fused, plain = ComplementaryFilter(), LowPass(TAU)
    slope = 2.5
    for k in range(200):
        r = slope * k * DT
        estimate = fused.update(r, slope, DT, TAU)
        lagged = plain.update(r, DT)
    assert estimate == pytest.approx(r, abs=1e-9)
    # the low pass's steady lag of the ramp: slope x tau (discrete: slope x tau exactly here)
    assert r - lagged == pytest.approx(slope * TAU, rel=1e-6)


def test_complementary_filter_offset_from_a_wrong_rate_is_rate_error_times_tau():
    """A constant measurement with a rate wrong by e settles e x dt (1 - K) / K above it,
    K = dt / tau: e x (tau - dt)."""
    fused = ComplementaryFilter()
    error = 0.4
    for _ in range(500):
        estimate = fused.update(1.0, error, DT, TAU)
    assert estimate - 1.0 == pytest.approx(error * (TAU - DT), rel=1e-9)


def test_complementary_filter_passes_white_noise_by_the_first_order_factor():
    """With a zero rate it is a low pass of gain K: white noise of sigma comes out with
    sigma sqrt(K / (2 - K))."""
    rng = np.random.default_rng(7)
    sigma = 0.002
    fused = ComplementaryFilter()
    out = [fused.update(float(x), 0.0, DT, TAU) for x in rng.normal(0.0, sigma, 40_000)]
    gain = DT / TAU
    assert np.std(out[100:]) == pytest.approx(sigma * math.sqrt(gain / (2.0 - gain)), rel=0.03)


def test_complementary_filter_starts_at_its_first_measurement_and_forgets_on_reset():
    fused = ComplementaryFilter()
    assert fused.update(0.3, 100.0, DT, TAU) == 0.3
    fused.reset()
    assert fused.value is None
    assert fused.update(-0.1, 0.0, DT, TAU) == -0.1


def test_complementary_filter_with_a_time_constant_below_dt_is_the_measurement():
    fused = ComplementaryFilter()
    fused.update(0.0, 0.0, DT, TAU)
    assert fused.update(0.5, 7.0, DT, DT / 2) == 0.5


def test_filtered_derivative_steps_by_dt_over_tau_plus_dt_toward_the_backward_difference():
    derivative = FilteredDerivative(TAU)
    assert derivative.update(1.0, 0.0) == 0.0           # no previous sample: no difference yet
    gain = DT / (TAU + DT)
    assert derivative.update(1.5, DT) == pytest.approx(gain * 0.5 / DT, rel=1e-12)
    for k in range(2, 300):                             # a ramp of 50/s: settles on its slope
        value = derivative.update(1.0 + 0.5 * k, k * DT)
    assert value == pytest.approx(0.5 / DT, rel=1e-9)


def test_filtered_derivative_ignores_a_repeated_sample_and_times_the_next_by_the_samples():
    """A tick that sees the previous sample again (its frame came late) changes nothing; the
    next sample's difference is over the samples' own interval, not the ticks'. Timed by the
    ticks, a 50/s ramp read as 0 on the repeat and 100/s on the sample after it."""
    derivative = FilteredDerivative(TAU)
    for k in range(300):
        settled = derivative.update(0.5 * k, k * DT)
    assert derivative.update(0.5 * 299, 299 * DT) == settled    # the same sample again
    assert derivative.update(0.5 * 300, 300 * DT) == pytest.approx(0.5 / DT, rel=1e-9)
    # a sample late by 4 ms within its tick: the slope over its own 14 ms, then 6 ms
    assert derivative.update(0.5 * 301.4, 301.4 * DT) == pytest.approx(0.5 / DT, rel=1e-9)
    assert derivative.update(0.5 * 302, 302 * DT) == pytest.approx(0.5 / DT, rel=1e-9)


def test_filtered_derivative_starts_afresh_after_a_gap_in_the_samples():
    derivative = FilteredDerivative(TAU)
    derivative.update(0.0, 0.0)
    assert derivative.update(1.0, DT) > 0.0
    assert derivative.update(5.0, DT + MAX_SAMPLE_GAP + 0.01) == 0.0   # not 4 / gap
    gain = DT / (TAU + DT)
    later = DT + MAX_SAMPLE_GAP + 0.01 + DT
    assert derivative.update(5.1, later) == pytest.approx(gain * 0.1 / DT, rel=1e-9)


def test_filtered_derivative_forgets_value_and_sample_on_reset():
    derivative = FilteredDerivative(TAU)
    for k in range(50):
        derivative.update(2.0 * k, k * DT)
    derivative.reset()
    assert derivative.value == 0.0
    assert derivative.update(-7.0, 50 * DT) == 0.0      # the old samples give no difference
    gain = DT / (TAU + DT)
    assert derivative.update(-7.0 + 0.1, 51 * DT) == pytest.approx(gain * 0.1 / DT, rel=1e-12)
