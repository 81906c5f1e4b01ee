"""Logging helpers: one line per event, repeats rate-limited."""

from __future__ import annotations

import logging
from collections import Counter

log = logging.getLogger("fwid.daemon")


class RateLimitedLog:
    """One line per event; the same event again within ``interval`` s is counted, not logged."""

    def __init__(self, interval: float = 5.0) -> None:
        self.interval = interval
        self._last: dict[str, float] = {}
        self._suppressed: Counter[str] = Counter()

    def warning(self, key: str, now: float, message: str, *args: object) -> None:
        last = self._last.get(key)
        if last is not None and now - last < self.interval:
            self._suppressed[key] += 1
            return
        extra = f" ({self._suppressed.pop(key)} more since)" if key in self._suppressed else ""
        self._last[key] = now
        log.warning(message + extra, *args)
