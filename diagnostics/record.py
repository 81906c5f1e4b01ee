"""``fwid-diag record``: live frames into a log (candump -L for .log, python-can writers by
suffix), with rotation by size or time."""

from __future__ import annotations

from collections.abc import Iterable

from fwid.diagnostics.frames import Frame
from fwid.diagnostics.logfile import RotatingRecorder

FLUSH_EVERY = 0.5   # s of frame time


def record(frames: Iterable[Frame | None], recorder: RotatingRecorder, count: int = 0) -> int:
    last_flush = 0.0
    for frame in frames:
        if frame is None:
            recorder.flush()
            continue
        recorder.write(frame)
        if count and recorder.frames >= count:
            break
        if frame.timestamp - last_flush >= FLUSH_EVERY:
            recorder.flush()
            last_flush = frame.timestamp
    return recorder.frames
