"""``fwid-diag replay``: put a log's frames on a bus with the recorded timing or as fast as
possible. Error frames are not sent (a node cannot send one); every other frame goes out on the
given channel whatever channel it was recorded on."""

from __future__ import annotations

import errno
import struct
import time
from collections.abc import Iterable

import can

from fwid.diagnostics.frames import CAN_EFF_FLAG, CAN_RTR_FLAG, Frame
from fwid.diagnostics.live import LiveSource

_CAN_FRAME = struct.Struct("=IB3x8s")
RETRY_BUDGET = 1.0   # s to retry a full transmit queue (ENOBUFS) before giving up on a frame


class ReplayError(Exception):
    pass


class Sender:
    def __init__(self, source: LiveSource) -> None:
        self.source = source
        self.failed = 0

    def send(self, frame: Frame) -> bool:
        sock = self.source.socket
        give_up = time.monotonic() + RETRY_BUDGET
        while True:
            try:
                if sock is not None and not frame.is_fd:
                    can_id = frame.arbitration_id
                    if frame.is_extended:
                        can_id |= CAN_EFF_FLAG
                    if frame.is_remote:
                        can_id |= CAN_RTR_FLAG
                    sock.send(_CAN_FRAME.pack(can_id, frame.dlc, frame.data))
                else:
                    message = frame.to_message()
                    message.channel = None
                    self.source.bus.send(message, timeout=0)
                return True
            except (OSError, can.CanOperationError) as error:
                code = getattr(error, "errno", None) or getattr(error, "error_code", None)
                full = code == errno.ENOBUFS or "No buffer space" in str(error)
                if not full:
                    raise ReplayError(f"cannot send on {self.source.channel}: {error}") from None
                if time.monotonic() >= give_up:
                    self.failed += 1
                    return False
                time.sleep(0.0002)


def replay(frames: Iterable[Frame], sender: Sender, fast: bool = False,
           speed: float = 1.0) -> int:
    """Send the frames; returns how many went out."""
    sent = 0
    first_log: float | None = None
    start = 0.0
    monotonic = time.monotonic
    for frame in frames:
        if frame.is_error:
            continue
        if not fast:
            if first_log is None:
                first_log = frame.timestamp
                start = monotonic()
            delay = start + (frame.timestamp - first_log) / speed - monotonic()
            if delay > 0:
                time.sleep(delay)
        if sender.send(frame):
            sent += 1
    return sent
