"""FMVSS 126 scoring against hand-built traces whose answers are known in closed form, and the
series' amplitudes against the regulation's rule (49 CFR 571.126 S5.2, S7.9)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwid.offline import fmvss126
from fwid.offline.truth import TruthTrace

F = 0.7          # Hz
DWELL = 0.5      # s
T0 = 1.0         # s, the program starts
DT = 0.001       # s
SPEED = 22.22    # m/s (80 km/h)
A = math.radians(20.0)        # the 0.3 g angle


def sine_with_dwell(t: np.ndarray, amplitude: float, sign: float = 1.0) -> np.ndarray:
    """The regulation's handwheel program, started at T0."""
    s = t - T0
    out = np.where(s < 0.75 / F, amplitude * np.sin(2 * np.pi * F * s), -amplitude)
    rest = s - DWELL
    out = np.where((s >= 0.75 / F + DWELL) & (rest < 1.0 / F),
                   amplitude * np.sin(2 * np.pi * F * rest), out)
    return sign * np.where((s < 0.0) | (rest >= 1.0 / F), 0.0, out)


TIME = np.arange(0.0, 6.0, DT) + DT
BOS = T0 + math.asin(math.radians(5.0) / (5 * A)) / (2 * math.pi * F)   # for a 5A run
COS = T0 + 1.0 / F + DWELL
PEAK_TIME = T0 + 0.1 + 0.75 / F        # yaw rate: the sine's trough, 0.1 s late
PEAK = math.radians(30.0)


def yaw_response(t: np.ndarray, decay: float, sign: float = 1.0) -> np.ndarray:
    """A known yaw response: the handwheel sine (no dwell) 0.1 s late, scaled to 30 deg/s, to
    its trough after the reversal; from there a Gaussian decay of time constant ``decay``."""
    s = t - T0 - 0.1
    lobe = PEAK * np.sin(2 * np.pi * F * np.clip(s, 0.0, None))
    tail = -PEAK * np.exp(-(((t - PEAK_TIME) / decay) ** 2))
    return sign * np.where(t < PEAK_TIME, lobe, tail)


def expected_ratio(after_cos: float, decay: float) -> float:
    return math.exp(-(((COS + after_cos - PEAK_TIME) / decay) ** 2))


def trace(handwheel, yaw_rate, y=None, factor=5.0) -> TruthTrace:
    y = np.zeros_like(TIME) if y is None else y
    return TruthTrace(TIME, handwheel, yaw_rate, SPEED * TIME, y, amplitude=factor * A,
                      reference_angle=A)


def lateral(displacement_at_check: float, sign: float = 1.0) -> np.ndarray:
    """y(t): zero to BOS, then a quadratic reaching ``displacement_at_check`` at BOS + 1.07 s."""
    s = np.clip(TIME - BOS, 0.0, None)
    return sign * displacement_at_check * (s / 1.07) ** 2


DECAY = 1.62     # s: ratio 1.0 s after COS 0.309, 1.75 s after 0.092: a pass


def test_pure_sine_with_a_known_yaw_response():
    truth = trace(sine_with_dwell(TIME, 5 * A), yaw_response(TIME, DECAY), lateral(2.0))
    score = fmvss126.score(truth)
    assert score.bos == pytest.approx(BOS, abs=2e-4)          # 5 deg, not 2 deg (-7 ms)
    assert score.cos == pytest.approx(COS, abs=DT)            # last sample > 2 deg: -4.5 ms
    # The 6 Hz filter moves the top of this flat, lopsided peak (a sine in, a slow Gaussian
    # out) by a little; its value stays.
    assert score.peak_time == pytest.approx(PEAK_TIME, abs=0.03)
    assert score.peak_yaw_rate_dps == pytest.approx(30.0, rel=0.01)
    assert score.ratio_1s == pytest.approx(expected_ratio(1.0, DECAY), abs=0.005)
    assert score.ratio_175s == pytest.approx(expected_ratio(1.75, DECAY), abs=0.005)
    assert 0.30 < score.ratio_1s < 0.35
    assert score.displacement == pytest.approx(2.0, abs=0.01)
    assert score.displacement_required and score.factor == pytest.approx(5.0)
    assert score.verdict == "pass" and score.failures == ""


def test_right_first_is_the_mirror_image():
    left = fmvss126.score(trace(sine_with_dwell(TIME, 5 * A), yaw_response(TIME, DECAY),
                                lateral(2.0)))
    right = fmvss126.score(trace(sine_with_dwell(TIME, 5 * A, -1.0),
                                 yaw_response(TIME, DECAY, -1.0), lateral(2.0, -1.0)))
    assert right.direction == "right" and left.direction == "left"
    for name in ("bos", "cos", "peak_yaw_rate_dps", "ratio_1s", "ratio_175s", "displacement"):
        assert getattr(right, name) == pytest.approx(getattr(left, name), abs=1e-9)


def test_slower_decay_fails_the_ratio_at_one_second():
    decay = 2.0                              # ratio at COS + 1 s 0.462
    score = fmvss126.score(trace(sine_with_dwell(TIME, 5 * A), yaw_response(TIME, decay),
                                 lateral(2.0)))
    assert score.ratio_1s == pytest.approx(expected_ratio(1.0, decay), abs=0.005)
    assert score.verdict == "fail" and "at COS + 1 s" in score.failures


def test_completion_of_steer_is_the_return_to_zero_after_the_dwell():
    # The handwheel crosses zero twice: at the reversal (T0 + 0.714 s) and on its return after
    # the dwell; then it overshoots to +1.5 deg and back, a robot's ringing. COS is the return,
    # not the reversal, not the last sample above some angle (that would be before it).
    handwheel = sine_with_dwell(TIME, 5 * A)
    ring = (TIME > COS) & (TIME < COS + 0.3)
    handwheel = handwheel + np.where(ring, math.radians(1.5) * np.sin(np.pi * (TIME - COS) / 0.3),
                                     0.0)
    events = fmvss126.steer_events(TIME, handwheel)
    assert events.reversal == pytest.approx(T0 + 0.5 / F, abs=2e-4)
    assert events.cos == pytest.approx(COS, abs=DT)
    assert events.bos == pytest.approx(BOS, abs=2e-4)


def test_peak_is_the_first_local_peak_after_the_reversal_not_a_window_maximum():
    # Two humps after the reversal: 30 deg/s first, then 45 deg/s (inside BOS .. COS + 1 s).
    # The residual yaw rate at COS + 1 s is 12 deg/s: 40 % of the first peak (a fail),
    # 27 % of the window's maximum (a pass, wrongly).
    base = yaw_response(TIME, DECAY)
    second_hump = -math.radians(45.0) * np.exp(-(((TIME - (PEAK_TIME + 0.7)) / 0.15) ** 2))
    residual = -math.radians(12.0) * np.exp(-(((TIME - (COS + 1.0)) / 0.35) ** 2))
    yaw = np.where(TIME < PEAK_TIME, base, -PEAK * np.exp(-(((TIME - PEAK_TIME) / 0.25) ** 2))
                   + second_hump + residual)
    score = fmvss126.score(trace(sine_with_dwell(TIME, 5 * A), yaw, lateral(2.0)))
    assert math.degrees(float(np.max(-yaw[TIME <= COS + 1.0]))) > 40.0   # the window max
    assert score.peak_yaw_rate_dps == pytest.approx(30.0, rel=0.02)
    assert score.peak_time == pytest.approx(PEAK_TIME, abs=0.02)
    assert score.ratio_1s == pytest.approx(0.40, abs=0.02)
    assert score.verdict == "fail"


@pytest.mark.parametrize("factor", [1.5, 3.0, 4.5])
def test_below_5a_a_short_displacement_passes(factor):
    bos = T0 + math.asin(math.radians(5.0) / (factor * A)) / (2 * math.pi * F)
    y = 1.2 * (np.clip(TIME - bos, 0.0, None) / 1.07) ** 2
    score = fmvss126.score(trace(sine_with_dwell(TIME, factor * A), yaw_response(TIME, DECAY),
                                 y, factor=factor))
    assert score.displacement == pytest.approx(1.2, abs=0.01)
    assert not score.displacement_required
    assert score.verdict == "pass"


def test_from_5a_a_short_displacement_fails():
    score = fmvss126.score(trace(sine_with_dwell(TIME, 5 * A), yaw_response(TIME, DECAY),
                                 lateral(1.5)))
    assert score.displacement_required and score.verdict == "fail"
    assert "displacement 1.50 m < 1.83 m" in score.failures


def test_displacement_counts_in_the_steer_direction_only():
    # 2 m to the right after a left-first steer: |2 m| > 1.83 m, but the wrong way.
    score = fmvss126.score(trace(sine_with_dwell(TIME, 5 * A), yaw_response(TIME, DECAY),
                                 lateral(2.0, -1.0)))
    assert score.displacement == pytest.approx(-2.0, abs=0.01)
    assert score.verdict == "fail"


def test_displacement_is_taken_at_bos_plus_1_07_s_from_the_initial_path():
    # The vehicle drives at a 2 deg heading before BOS: the initial straight path is that
    # line, not the x axis. Across it the CoG moves 1.9 m by BOS + 1.07 s.
    heading = math.radians(2.0)
    along = SPEED * TIME
    across = lateral(1.9)
    truth = TruthTrace(TIME, sine_with_dwell(TIME, 5 * A), yaw_response(TIME, DECAY),
                       along * math.cos(heading) - across * math.sin(heading),
                       along * math.sin(heading) + across * math.cos(heading),
                       amplitude=5 * A, reference_angle=A)
    assert fmvss126.score(truth).displacement == pytest.approx(1.9, abs=0.01)


def test_no_peak_after_the_reversal_fails():
    # A vehicle that answers the first lobe and never the reversal (it ploughs on).
    yaw = PEAK * np.exp(-(((TIME - (T0 + 0.5)) / 0.3) ** 2))
    score = fmvss126.score(trace(sine_with_dwell(TIME, 5 * A), yaw, lateral(2.0)))
    assert score.verdict == "fail" and "no yaw-rate peak" in score.failures


@pytest.mark.parametrize(("a_deg", "expected_last", "count"), [
    (20.0, 270.0, 25),     # 6.5A = 130 < 270: 0.5A steps to 13A = 260 deg, then 270 deg
    (44.0, 286.0, 11),     # 270 < 6.5A = 286 <= 300: 1.5A .. 6.5A
    (50.0, 300.0, 10),     # 6.5A = 325 > 300: 1.5A .. 5.5A (275 deg), then 300 deg
])
def test_series_amplitudes(a_deg, expected_last, count):
    factors = fmvss126.series_factors(math.radians(a_deg))
    amplitudes = [f * a_deg for f in factors]
    assert len(factors) == count
    assert factors[0] == 1.5 and amplitudes[-1] == pytest.approx(expected_last)
    steps = np.diff(factors[:-1])
    assert np.allclose(steps, 0.5)
    assert all(a < expected_last for a in amplitudes[:-1])
