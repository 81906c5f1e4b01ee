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

    def warning(self, key: str, now: float, message: str, *args: object) -> bool:
        """Log ``message % args`` unless ``key`` was logged less than ``interval`` s ago;
        True if it was logged."""
        return self._emit(logging.WARNING, key, now, message, args)

    def info(self, key: str, now: float, message: str, *args: object) -> bool:
        """As :meth:`warning`, at INFO."""
        return self._emit(logging.INFO, key, now, message, args)

    def error(self, key: str, now: float, message: str, *args: object,
              detail: str = "") -> bool:
        """As :meth:`warning`, at ERROR; ``detail`` (a traceback) follows on its own lines."""
        return self._emit(logging.ERROR, key, now, message, args, detail)

    def _emit(self, level: int, key: str, now: float, message: str, args: tuple[object, ...],
              detail: str = "") -> bool:
        last = self._last.get(key)
        if last is not None and now - last < self.interval:
            self._suppressed[key] += 1
            return False
        extra = f" ({self._suppressed.pop(key)} more since)" if key in self._suppressed else ""
        self._last[key] = now
        text = message + extra
        if detail:
            text += "\n%s"
            args = (*args, detail)
        log.log(level, text, *args)
        return True
