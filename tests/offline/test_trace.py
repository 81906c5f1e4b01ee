"""Reading a recording on a bus others write to: a foreign frame that passes E2E by chance is
not taken for the sender's (the cangen flood test read a forged CTRL_DIAG as the daemon's)."""

from __future__ import annotations

import can
import numpy as np

from fwid.dbc.contract import Contract, FrameEncoder
from fwid.dbc.crc8 import e2e_crc
from fwid.offline.trace import BusTrace, in_sender_sequence

CONTRACT = Contract()
DIAG = CONTRACT.messages["CTRL_DIAG"]
PERIOD = 0.1


def diag_values(overrun_total: float) -> dict[str, float]:
    return {"TICK_TIME_MAX": 0.001, "TICK_LATENESS_MAX": 0.0002, "SOLVER_ITERATIONS": 25,
            "SOLVER_STATUS": 1, "TORQUE_LIMITED": 0, "OVERRUN_TOTAL": overrun_total}


def sender_frames(count: int) -> list[can.Message]:
    """The daemon's CTRL_DIAG, one per 100 ms, counters 0, 1, 2, ... (OVERRUN_TOTAL 3)."""
    encoder = FrameEncoder(CONTRACT)
    frames = []
    for k in range(count):
        frame_id, data = encoder.encode("CTRL_DIAG", diag_values(3))
        frames.append(can.Message(timestamp=k * PERIOD, arbitration_id=frame_id, data=data,
                                  is_extended_id=False))
    return frames


def foreign_frame(after: can.Message, counter: int, crc_ok: bool = True) -> can.Message:
    """A frame on the same identifier with OVERRUN_TOTAL 225 and the given counter: what a
    flood's random payload is one time in 256 (its CRC right)."""
    _, data = FrameEncoder(CONTRACT).encode("CTRL_DIAG", diag_values(225))
    payload = bytearray(data)
    payload[1] = (payload[1] & 0xF0) | counter
    payload[0] = e2e_crc(DIAG.data_id, payload[:DIAG.pdu_length]) ^ (0 if crc_ok else 0x5A)
    return can.Message(timestamp=after.timestamp + PERIOD / 2, arbitration_id=DIAG.frame_id,
                       data=bytes(payload), is_extended_id=False)


def overrun_totals(frames: list[can.Message]) -> np.ndarray:
    return BusTrace(frames, CONTRACT).signal("CTRL_DIAG", "OVERRUN_TOTAL")


def test_a_foreign_frame_that_passes_the_crc_is_read_as_the_senders_without_the_filter():
    frames = sender_frames(10)
    frames.insert(5, foreign_frame(frames[4], counter=11))    # after counter 4, before 5
    assert overrun_totals(frames).max() == 225                # the hazard the filter removes
    kept = in_sender_sequence(frames, CONTRACT)
    assert overrun_totals(kept).tolist() == [3] * 10
    assert len(kept) == 10


def test_a_foreign_frame_is_dropped_wherever_it_falls_and_whatever_its_counter():
    # After the sender's counter 4, a foreign 5 continues it and a foreign 4 is continued by
    # the sender's next: only those two of sixteen pass for the sender's (with the CRC, one
    # flood frame in 2048). The first, a middle and the last gap.
    for position in (1, 5, 10):
        for counter in range(16):
            frames = sender_frames(10)
            previous = frames[position - 1]
            frames.insert(position, foreign_frame(previous, counter))
            kept = in_sender_sequence(frames, CONTRACT)
            previous_counter = (position - 1) % 16
            if counter in (previous_counter, (previous_counter + 1) % 16):
                continue        # indistinguishable by counters alone
            assert overrun_totals(kept).tolist() == [3] * 10, (position, counter)


def test_the_senders_frames_survive_lost_frames_and_a_restart():
    frames = sender_frames(12)
    del frames[3]                    # the recorder lost one: counters 2, 4 (the 4 is genuine)
    restarted = sender_frames(4)     # a new process counts from 0 again
    for k, frame in enumerate(restarted):
        frame.timestamp = 2.0 + k * PERIOD
    frames += restarted
    assert in_sender_sequence(frames, CONTRACT) == frames


def test_frames_failing_e2e_and_other_identifiers_are_passed_through():
    frames = sender_frames(6)
    broken = foreign_frame(frames[2], counter=9, crc_ok=False)
    unknown = can.Message(timestamp=0.05, arbitration_id=0x7F0, data=bytes(8),
                          is_extended_id=False)
    frames[3:3] = [broken, unknown]
    assert in_sender_sequence(frames, CONTRACT) == frames
    assert BusTrace(frames, CONTRACT).rejected == 2
