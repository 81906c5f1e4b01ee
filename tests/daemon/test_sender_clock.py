"""The sender's cycle grid read from receive times (daemon/sender_clock.py), against the send
times the test knows."""

from __future__ import annotations

import itertools
import random
import statistics

import pytest

from fwid.daemon.sender_clock import SenderClock

CYCLE = 0.01
RESTART = 0.1


def _spacing_errors(sent: list[float], estimated: list[float]) -> list[float]:
    true = [b - a for a, b in itertools.pairwise(sent)]
    read = [b - a for a, b in itertools.pairwise(estimated)]
    return [r - t for t, r in zip(true, read, strict=True)]


def test_frames_on_time_keep_their_receive_times():
    clock = SenderClock(CYCLE, RESTART)
    times = [0.5 + CYCLE * k for k in range(100)]
    assert [clock.update(t) for t in times] == pytest.approx(times, abs=1e-12)


def test_jittered_arrivals_are_put_back_on_the_senders_grid():
    """Latency uniform 0..4 ms on a 10 ms cycle: the receive times' spacings are off by 1.6 ms
    RMS; the grid's by a tenth of that, and it never says a frame was sent after it arrived
    or before it was sent."""
    rng = random.Random(7)
    clock = SenderClock(CYCLE, RESTART)
    sent = [1.0 + CYCLE * k for k in range(2000)]
    received = [t + rng.uniform(0.0, 0.004) for t in sent]
    estimated = [clock.update(t) for t in received]
    settled = slice(50, None)
    raw = statistics.pstdev(_spacing_errors(sent[settled], received[settled]))
    on_grid = statistics.pstdev(_spacing_errors(sent[settled], estimated[settled]))
    assert raw > 0.0015 and on_grid < 0.1 * raw
    assert all(s - 1e-12 <= e <= r + 1e-12
               for s, e, r in zip(sent, estimated, received, strict=True))


def test_a_lost_frame_counts_as_two_cycles_and_a_slow_sender_is_followed():
    clock = SenderClock(CYCLE, RESTART)
    for k in range(10):
        clock.update(CYCLE * k)
    assert clock.update(CYCLE * 11 + 0.001) == pytest.approx(CYCLE * 11, abs=2e-5)
    period = CYCLE * 1.0001                    # the sender's clock 100 ppm slow
    start = CYCLE * 11
    for k in range(1, 3000):
        estimate = clock.update(start + period * k)
    # the grid lags the sender by its drift over the share it moves by, here 0.1 ms
    assert estimate == pytest.approx(start + period * 2999, abs=2e-4)


def test_after_a_silence_the_grid_restarts_at_the_next_frame():
    clock = SenderClock(CYCLE, RESTART)
    clock.update(0.0)
    clock.update(0.01)
    assert clock.update(0.01 + RESTART + 0.0037) == 0.01 + RESTART + 0.0037
    clock.reset()
    assert clock.update(0.0005) == 0.0005   # (also an older time after a reset)
