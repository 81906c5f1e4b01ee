"""Signal store: the up/down error counter, timeouts and the fault hold, on scripted frames."""

from __future__ import annotations

from fwid.daemon.signal_store import SignalStore
from fwid.dbc.contract import Contract, DecodedFrame, Verdict

CONTRACT = Contract()
IMU_TIMEOUT = 10 * 0.010


def store() -> SignalStore:
    return SignalStore(CONTRACT, ("IMU",), timeout_cycles=10, error_threshold=5)


def frame(verdict: Verdict, value: float = 1.0) -> DecodedFrame:
    signals = {"YAW_RATE": value} if verdict.usable else {}
    return DecodedFrame(0x140, "IMU", verdict, signals)


def test_message_is_stale_after_its_timeout():
    s = store()
    s.feed(frame(Verdict.FIRST), 0.0)
    assert s.valid("IMU", IMU_TIMEOUT)
    assert not s.valid("IMU", IMU_TIMEOUT + 1e-6)


def test_bad_frames_below_threshold_are_dropped_without_invalidating():
    s = store()
    s.feed(frame(Verdict.FIRST, 1.0), 0.0)
    for i in range(4):
        s.feed(frame(Verdict.BAD_CRC), 0.001 * (i + 1))
    assert s.valid("IMU", 0.005)
    assert s.values("IMU") == {"YAW_RATE": 1.0}      # the bad frames changed nothing
    assert s.states["IMU"].error_level == 4


def test_threshold_locks_out_until_the_counter_is_back_at_zero():
    s = store()
    s.feed(frame(Verdict.FIRST), 0.0)
    for i in range(5):
        s.feed(frame(Verdict.COUNTER_REPEATED), 0.001 * (i + 1))
    assert not s.valid("IMU", 0.006)
    for i in range(4):                                 # 5 -> 1: still locked out
        s.feed(frame(Verdict.OK, 2.0), 0.01 * (i + 1))
        assert not s.valid("IMU", 0.01 * (i + 1))
    assert s.values("IMU") == {"YAW_RATE": 1.0}      # nothing accepted while locked out
    s.feed(frame(Verdict.OK, 3.0), 0.05)               # 1 -> 0: valid again, value taken
    assert s.valid("IMU", 0.05)
    assert s.values("IMU") == {"YAW_RATE": 3.0}


def test_a_single_bad_frame_stays_visible_for_the_hold_time():
    s = store()
    s.feed(frame(Verdict.FIRST), 0.0)
    s.feed(frame(Verdict.BAD_CRC), 0.1)
    s.feed(frame(Verdict.OK), 0.11)                    # the counter is back at zero at once
    assert s.states["IMU"].error_level == 0
    assert s.recent_errors(0.12, hold=1.0) == {Verdict.BAD_CRC}
    assert s.recent_errors(1.2, hold=1.0) == set()


def test_skipped_counter_is_used_but_counted():
    s = store()
    s.feed(frame(Verdict.FIRST, 1.0), 0.0)
    s.feed(frame(Verdict.COUNTER_SKIPPED, 2.0), 0.03)
    assert s.values("IMU") == {"YAW_RATE": 2.0}
    assert s.states["IMU"].error_level == 1


def test_unknown_and_foreign_messages_are_ignored():
    s = store()
    s.feed(DecodedFrame(0x7FF, None, Verdict.UNKNOWN_ID), 0.0)
    s.feed(DecodedFrame(0x300, "RIG_TRUTH_MOTION", Verdict.FIRST, {"TRUE_VX": 1.0}), 0.0)
    assert s.unknown_frames == 1
    assert set(s.states) == {"IMU"}
