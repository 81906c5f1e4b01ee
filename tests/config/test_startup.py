"""The daemon's log lines are written by a thread: a stderr that stalls (journald busy, a slow
file system) never stops the caller, and every line still comes out."""

from __future__ import annotations

import io
import logging
import threading
import time

from fwid.config.startup import DroppingQueueHandler, setup_logging


class StallingStream(io.StringIO):
    """A stream whose every write waits until it is released."""

    def __init__(self) -> None:
        super().__init__()
        self.released = threading.Event()

    def write(self, text: str) -> int:
        self.released.wait(10.0)
        return super().write(text)


def test_a_stalled_stderr_does_not_stop_the_caller():
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    stream = StallingStream()
    try:
        setup_logging("INFO", background=True, stream=stream)
        log = logging.getLogger("fwid.test")
        start = time.monotonic()
        for i in range(50):
            log.warning("line %d", i)
        took = time.monotonic() - start
        assert took < 0.5, took                   # not 50 stalled writes
        stream.released.set()
        queue_handler = next(h for h in root.handlers if isinstance(h, DroppingQueueHandler))
        end = time.monotonic() + 5.0
        while stream.getvalue().count("\n") < 50 and time.monotonic() < end:
            time.sleep(0.01)
        lines = stream.getvalue().splitlines()
        assert len(lines) == 50 and lines[-1].endswith("fwid.test WARNING line 49"), lines[-1:]
        assert queue_handler.dropped == 0
    finally:
        stream.released.set()
        root.handlers[:] = handlers
        root.setLevel(level)
