"""Latest value, age and validity of every received message (the daemon's view of the bus).

Validity per message, in the spirit of opendbc's CAN parser: a frame that fails its contract
check is dropped whole and raises an up/down error counter; the message is invalid while that
counter is at the threshold, or when no usable frame came within ``timeout_cycles`` DBC cycles.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from fwid.daemon.sender_clock import SenderClock
from fwid.dbc.contract import Contract, DecodedFrame, Verdict


@dataclass
class MessageState:
    name: str
    timeout: float                       # s
    sender_clock: SenderClock
    values: dict[str, float] | None = None
    last_usable_time: float | None = None   # s, when the newest usable frame arrived
    error_level: int = 0                 # up/down counter of contract failures
    locked_out: bool = False             # error level reached the threshold; clears at zero
    last_error: Verdict | None = None    # the latest failed check while error_level > 0

    @property
    def sample_time(self) -> float | None:
        """When the newest usable frame was sent, s (on the sender's grid)."""
        return self.sender_clock.sent

    def fresh(self, now: float) -> bool:
        return self.last_usable_time is not None and now - self.last_usable_time <= self.timeout


class SignalStore:
    """Feeds on :class:`DecodedFrame` objects; answers what is valid at a given time."""

    def __init__(self, contract: Contract, messages: tuple[str, ...], timeout_cycles: float,
                 error_threshold: int) -> None:
        self._error_threshold = error_threshold
        def state(name: str) -> MessageState:
            cycle = contract.messages[name].cycle_time
            timeout = timeout_cycles * cycle
            return MessageState(name, timeout, SenderClock(cycle, restart_after=timeout))

        self.states = {name: state(name) for name in messages}
        self.verdict_counts: Counter[tuple[str, Verdict]] = Counter()
        self.last_error_time: dict[Verdict, float] = {}   # newest failed check of each kind
        self.unknown_frames = 0

    def feed(self, frame: DecodedFrame, timestamp: float) -> None:
        if frame.name is None:
            self.unknown_frames += 1
            return
        self.verdict_counts[(frame.name, frame.verdict)] += 1
        state = self.states.get(frame.name)
        if state is None:       # a known message this node does not consume (its own, the rig's)
            return
        if frame.verdict.is_auth:
            # Refused by authentication: not the sender's frame (or an old one). Counted and
            # visible, but it neither raises the error counter nor touches the values.
            if frame.verdict is not Verdict.FRESHNESS_SYNC:
                self.last_error_time[frame.verdict] = timestamp
            return
        if frame.verdict.is_error:
            self.last_error_time[frame.verdict] = timestamp
            state.error_level = min(state.error_level + 1, self._error_threshold)
            state.last_error = frame.verdict
            if state.error_level >= self._error_threshold:
                state.locked_out = True
        elif state.error_level > 0:
            state.error_level -= 1
            if state.error_level == 0:
                state.locked_out = False
                state.last_error = None
        if frame.verdict.usable and not state.locked_out:
            state.values = frame.signals
            state.last_usable_time = timestamp
            state.sender_clock.update(timestamp)

    def valid(self, name: str, now: float) -> bool:
        state = self.states[name]
        return not state.locked_out and state.fresh(now)

    def values(self, name: str) -> dict[str, float] | None:
        return self.states[name].values

    def invalidate_all(self) -> None:
        """Forget every value (after the bus went away)."""
        for state in self.states.values():
            state.values = None
            state.last_usable_time = None
            state.sender_clock.reset()
            state.error_level = 0
            state.locked_out = False
            state.last_error = None

    def recent_errors(self, now: float, hold: float) -> set[Verdict]:
        """The kinds of failed check seen within ``hold`` seconds, or still held by a
        message's error counter: a single bad frame stays visible for ``hold``."""
        held = {s.last_error for s in self.states.values() if s.last_error is not None}
        return held | {v for v, t in self.last_error_time.items() if now - t <= hold}

    def error_count(self, verdict: Verdict) -> int:
        return sum(n for (_, v), n in self.verdict_counts.items() if v is verdict)
