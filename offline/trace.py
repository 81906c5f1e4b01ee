"""Decode a run's bus traffic (a recording or a lockstep run) into signal time series."""

from __future__ import annotations

from collections import defaultdict

import can
import numpy as np

from fwid.dbc.contract import COUNTER_MODULO, Contract, FrameChecker


def in_sender_sequence(frames: list[can.Message],
                       contract: Contract | None = None) -> list[can.Message]:
    """``frames`` without the foreign frames that pass E2E on a sender's identifier.

    E2E (an 8-bit CRC, a 4-bit alive counter) detects faults, not other writers: a flood's
    random frame on a sender's identifier passes the CRC once in 256 and would be read as the
    sender's. A sender's frames continue each other's counters; a foreign one continues none of
    them but by chance (2 in 16). An intact frame is kept when its counter is one past one of
    the two intact frames before it on its identifier or one short of one of the two after it
    (a foreign or a lost frame in between costs the sender's nothing), or when it is the
    identifier's only intact frame. Frames that fail E2E are left in: every reader rejects
    them anyway.
    """
    checker = FrameChecker(contract or Contract())
    counters: dict[int, list[int]] = defaultdict(list)
    indices: dict[int, list[int]] = defaultdict(list)
    for index, frame in enumerate(frames):
        if frame.is_error_frame:
            continue
        decoded = checker.check(frame.arbitration_id, bytes(frame.data))
        if decoded.counter is not None:
            counters[frame.arbitration_id].append(decoded.counter)
            indices[frame.arbitration_id].append(index)
    foreign: set[int] = set()
    for frame_id, sequence in counters.items():
        if len(sequence) < 2:
            continue
        for k, counter in enumerate(sequence):
            continues = any((counter - before) % COUNTER_MODULO == 1
                            for before in sequence[max(k - 2, 0):k])
            continued = any((after - counter) % COUNTER_MODULO == 1
                            for after in sequence[k + 1:k + 3])
            if not (continues or continued):
                foreign.add(indices[frame_id][k])
    return [frame for index, frame in enumerate(frames) if index not in foreign]


class BusTrace:
    """Every usable frame's signals in SI units, as arrays per message."""

    def __init__(self, frames: list[can.Message], contract: Contract | None = None) -> None:
        checker = FrameChecker(contract or Contract())
        times: defaultdict[str, list[float]] = defaultdict(list)
        values: defaultdict[str, defaultdict[str, list[float]]] = defaultdict(
            lambda: defaultdict(list))
        self.rejected = 0
        for frame in frames:
            if frame.is_error_frame:
                continue
            decoded = checker.check(frame.arbitration_id, bytes(frame.data))
            if decoded.name is None or not decoded.verdict.usable:
                self.rejected += 1
                continue
            times[decoded.name].append(frame.timestamp)
            for name, value in decoded.signals.items():
                values[decoded.name][name].append(value)
        self._times = {m: np.asarray(t) for m, t in times.items()}
        self._values = {m: {s: np.asarray(v) for s, v in sig.items()}
                        for m, sig in values.items()}
        start = min((t[0] for t in self._times.values() if len(t)), default=0.0)
        self.start = float(start)

    def has(self, message: str) -> bool:
        return message in self._times

    def time(self, message: str) -> np.ndarray:
        """Seconds since the first frame of the trace."""
        return self._times[message] - self.start

    def signal(self, message: str, name: str) -> np.ndarray:
        return self._values[message][name]

    def at(self, message: str, name: str, times: np.ndarray) -> np.ndarray:
        """``name`` interpolated onto ``times`` (trace seconds)."""
        return np.interp(times, self.time(message), self.signal(message, name))

    def held(self, message: str, name: str, times: np.ndarray) -> np.ndarray:
        """``name`` of the newest ``message`` frame at or before each of ``times`` (what a
        receiver has then: a zero-order hold, not an interpolation); nan before the first."""
        index = np.searchsorted(self.time(message), times, side="right") - 1
        values = self.signal(message, name)
        return np.where(index >= 0, values[np.maximum(index, 0)], np.nan)
