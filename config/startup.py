"""Start-up shared by the fwid-* programs: the ``--log-level`` option and the log format."""

from __future__ import annotations

import argparse
import atexit
import logging
import logging.handlers
import queue
import sys
from typing import TextIO

LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")
LOG_FORMAT = "%(asctime)s %(name)s %(levelname)s %(message)s"


def add_log_level_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--log-level", default="INFO", choices=LOG_LEVELS,
                        help="log lines on stderr from this level up (default INFO)")


LOG_QUEUE = 1000   # records waiting for a slow stderr before new ones are dropped
_LOG_WRITERS: list[logging.handlers.QueueListener] = []   # started by setup_logging


class DroppingQueueHandler(logging.handlers.QueueHandler):
    """Hands records to a writer thread; a full queue drops (and counts) instead of blocking."""

    dropped = 0

    def enqueue(self, record: logging.LogRecord) -> None:
        try:
            self.queue.put_nowait(record)
        except queue.Full:
            self.dropped += 1


def setup_logging(level: str, background: bool = False,
                  stream: TextIO | None = None) -> None:
    """Log to stderr from ``level`` up, one line per record in :data:`LOG_FORMAT`.

    ``background``: a thread writes the lines, so a caller never waits for stderr. The
    daemon's loop must not: under systemd stderr is journald's socket, and a journald (or, in
    user-mode Linux, a host file system) that stalls for seconds would stop the loop, and its
    watchdog pings, with it (the soak saw a 2.3 s stall). At most LOG_QUEUE records wait; the
    queue is written out at exit."""
    stream = sys.stderr if stream is None else stream
    if not background:
        logging.basicConfig(stream=stream, level=level, format=LOG_FORMAT)
        return
    writer = logging.StreamHandler(stream)
    writer.setFormatter(logging.Formatter(LOG_FORMAT))
    records: queue.Queue[logging.LogRecord] = queue.Queue(LOG_QUEUE)
    listener = logging.handlers.QueueListener(records, writer)
    root = logging.getLogger()
    root.setLevel(level)
    root.addHandler(DroppingQueueHandler(records))
    listener.start()
    atexit.register(listener.stop)
    _LOG_WRITERS.append(listener)


def log_writer_threads() -> list[int]:
    """Native thread IDs of the background log writers that run (for the daemon's
    scheduling: fwid.daemon.realtime)."""
    return [w._thread.native_id for w in _LOG_WRITERS   # QueueListener's writer thread
            if w._thread is not None and w._thread.native_id is not None]
