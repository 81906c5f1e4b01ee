"""A text progress bar on stderr (no dependency): run_lockstep's ``progress`` callback, or a
count of finished runs for the suite, sweeps and robustness pools.

On a terminal the bar redraws in place (carriage return); otherwise (CI logs, pipes) it prints
one line per tenth so a log stays short.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

WIDTH = 30


class ProgressBar:
    """``bar(done)`` with ``done`` in the units of ``total`` (simulated seconds, or runs)."""

    def __init__(self, total: float, label: str = "", unit: str = "s",
                 stream: TextIO | None = None) -> None:
        self.total = max(float(total), 1e-9)
        self.label = label
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.started = time.perf_counter()
        self._last_tenth = -1
        self.done = 0.0

    def __call__(self, done: float, note: str = "") -> None:
        self.done = float(done)
        share = min(self.done / self.total, 1.0)
        if self.tty:
            self.stream.write("\r" + self._line(share, note) + "\033[K")
            self.stream.flush()
            return
        tenth = int(share * 10)
        if tenth > self._last_tenth:
            self._last_tenth = tenth
            self.stream.write(self._line(share, note) + "\n")
            self.stream.flush()

    def _line(self, share: float, note: str) -> str:
        filled = round(share * WIDTH)
        bar = "#" * filled + "-" * (WIDTH - filled)
        elapsed = time.perf_counter() - self.started
        text = (f"{self.label} [{bar}] {100 * share:3.0f}% "
                f"{self.done:.1f}/{self.total:.0f} {self.unit} {elapsed:.1f} s")
        return f"{text} {note}".rstrip()

    def finish(self, note: str = "") -> None:
        """Draw 100 % (the estimate of the total may have been off) and end the line."""
        self.done = self.total
        self._last_tenth = -1
        if self.tty:
            self.stream.write("\r" + self._line(1.0, note) + "\033[K\n")
        else:
            self.stream.write(self._line(1.0, note) + "\n")
        self.stream.flush()
