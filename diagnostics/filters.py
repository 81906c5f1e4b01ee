"""Frame selection: candump-style ``id:mask`` / ``id~mask`` filters, message names, signals.

candump semantics (can-utils ``candump.c``): ``<can_id>:<can_mask>`` passes a frame when
``frame_id & mask == can_id & mask``; ``<can_id>~<can_mask>`` passes it when they differ; an
identifier is 1 to 3 hex digits (at most 7FF) or exactly 8 (29 bits, extended frames only).
Several filters are ORed, as in candump without ``-j``; as there, the frame format is not
compared for an 11-bit filter. Message
names add ``<id>:7FF`` filters to that OR; signal
regular expressions select which signals are shown and drop frames that have none of them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from fwid.diagnostics.decode import FastDecoder

CAN_INV_FILTER = 0x20000000


class FilterError(ValueError):
    """A filter that cannot be parsed or names something the DBC lacks."""


@dataclass(frozen=True)
class IdFilter:
    can_id: int
    mask: int
    inverted: bool = False
    extended: bool | None = None     # None: matches standard and extended frames

    def matches(self, arbitration_id: int, is_extended: bool = False) -> bool:
        if self.extended is not None and self.extended != is_extended:
            return False
        hit = (arbitration_id & self.mask) == (self.can_id & self.mask)
        return hit != self.inverted

    def kernel(self) -> dict[str, object]:
        """The python-can ``can_filters`` entry that makes the kernel apply this filter."""
        entry: dict[str, object] = {
            "can_id": self.can_id | (CAN_INV_FILTER if self.inverted else 0),
            "can_mask": self.mask}
        if self.extended is not None:
            entry["extended"] = self.extended
        return entry


# candump's forms: 1 to 3 hex digits for an 11-bit identifier or mask, exactly 8 for a 29-bit
# one (candump sets CAN_EFF_FLAG for an 8-digit identifier); 4 to 7 digits, 0x, signs are not.
_FILTER = re.compile(r"^\s*([0-9A-Fa-f]{1,3}|[0-9A-Fa-f]{8})\s*([:~])\s*"
                     r"([0-9A-Fa-f]{1,3}|[0-9A-Fa-f]{8})\s*$")


def parse_filter(text: str) -> IdFilter:
    match = _FILTER.match(text)
    if match is None:
        raise FilterError(f"bad filter {text!r}: expected <can_id>:<can_mask> or "
                          "<can_id>~<can_mask> in hex, as candump takes them (e.g. 110:7F0)")
    id_text, kind, mask_text = match.groups()
    can_id, mask = int(id_text, 16), int(mask_text, 16)
    extended = len(id_text) == 8
    if can_id > 0x1FFFFFFF or mask > 0x1FFFFFFF:
        raise FilterError(f"bad filter {text!r}: identifier and mask must fit in 29 bits")
    if not extended and can_id > 0x7FF:
        raise FilterError(f"bad filter {text!r}: a 3-digit identifier is 11 bits (at most "
                          "7FF); write 29-bit identifiers with 8 digits")
    # As in candump the frame format is not part of an 11-bit filter: 110:7FF passes 0x110
    # standard and extended frames alike; an 8-digit identifier only extended ones.
    return IdFilter(can_id, mask, kind == "~", True if extended else None)


class Selection:
    """Which frames pass and which of their signals are shown. Decisions are cached per ID."""

    def __init__(self, decoder: FastDecoder, filters: list[str] | None = None,
                 messages: list[str] | None = None, signals: list[str] | None = None) -> None:
        self.id_filters = [parse_filter(f) for f in filters or ()]
        for name in messages or ():
            codec = decoder.by_name.get(name) or decoder.by_name.get(name.upper())
            if codec is None:
                known = ", ".join(sorted(decoder.by_name))
                raise FilterError(f"unknown message {name!r} (the DBC has: {known})")
            self.id_filters.append(IdFilter(codec.frame_id, 0x7FF, False, False))
        self.patterns: list[re.Pattern[str]] = []
        for pattern in signals or ():
            try:
                self.patterns.append(re.compile(pattern, re.IGNORECASE))
            except re.error as error:
                raise FilterError(f"bad signal regular expression {pattern!r}: {error}") from None
        self._decoder = decoder
        self._id_cache: dict[tuple[int, bool], bool] = {}
        self._signal_cache: dict[str, tuple[str, ...] | None] = {}
        if self.patterns and not any(self.shown_signals(n) for n in decoder.by_name):
            raise FilterError("no signal of the DBC matches " +
                              " or ".join(repr(p.pattern) for p in self.patterns))

    @property
    def restricts_signals(self) -> bool:
        return bool(self.patterns)

    def passes_id(self, arbitration_id: int, is_extended: bool = False) -> bool:
        key = (arbitration_id, is_extended)
        hit = self._id_cache.get(key)
        if hit is None:
            hit = not self.id_filters or any(
                f.matches(arbitration_id, is_extended) for f in self.id_filters)
            if hit and self.patterns:
                codec = None if is_extended else self._decoder.codecs.get(arbitration_id)
                hit = codec is not None and bool(self.shown_signals(codec.name))
            self._id_cache[key] = hit
        return hit

    def shown_signals(self, message: str) -> tuple[str, ...] | None:
        """Names of the signals to show (None: all of them)."""
        if not self.patterns:
            return None
        shown = self._signal_cache.get(message)
        if shown is None:
            codec = self._decoder.by_name[message]
            shown = tuple(s.name for s in codec.signals
                          if any(p.search(s.name) for p in self.patterns))
            self._signal_cache[message] = shown
        return shown

    def kernel_filters(self) -> list[dict[str, object]] | None:
        """Filters for the kernel (python-can ``can_filters``), or None to receive everything."""
        if not self.id_filters and not self.patterns:
            return None
        if not self.id_filters:
            ids = [c.frame_id for c in self._decoder.codecs.values()
                   if self.shown_signals(c.name)]
            return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]
        return [f.kernel() for f in self.id_filters]
