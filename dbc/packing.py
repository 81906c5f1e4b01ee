"""A message's signals packed into and unpacked from its payload with Python's integers.

cantools packs through bitstruct formats rebuilt into dictionaries on every call and converts
each value through its generic signal path: 4-10 us a frame on the `python` machine kind, about
a third of a frame's encode and a quarter of its check, 1,000 frames a second in the offline
runner. The contract's messages are little-endian integer signals only (the DBC says so and
:class:`MessagePacker` refuses anything else), so a payload is one integer: each field is
``(raw & mask) << start``. The scaling is cantools' own conversion object of the signal
(``numeric_scaled_to_raw`` / ``raw_to_scaled``), so rounding and the integer-or-float type of a
value are exactly cantools'; `tests/dbc/test_packing.py` holds every message's bytes and values
to ``Message.encode`` / ``Message.decode_simple``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import cantools


def _field(signal: Any) -> tuple[Any, ...]:
    """(name, start bit, mask, sign bit or 0, lowest raw, highest raw, to raw, to scaled)."""
    length = signal.length
    mask = (1 << length) - 1
    sign_bit = 1 << (length - 1) if signal.is_signed else 0
    lowest, highest = (-sign_bit, sign_bit - 1) if signal.is_signed else (0, mask)
    conversion = signal.conversion
    return (signal.name, signal.start, mask, sign_bit, lowest, highest,
            conversion.numeric_scaled_to_raw, conversion.raw_to_scaled)


class MessagePacker:
    """Packs and unpacks one message's signals (physical values in the DBC's units)."""

    def __init__(self, message: cantools.database.Message) -> None:
        for signal in message.signals:
            if signal.byte_order != "little_endian" or signal.conversion.is_float:
                raise ValueError(f"{message.name}.{signal.name}: the contract's signals are "
                                 "little-endian integers")
            if signal.multiplexer_ids or signal.is_multiplexer:
                raise ValueError(f"{message.name}.{signal.name}: multiplexed signals are not "
                                 "part of the contract")
        self.name = message.name
        self.length = message.length
        self._fields = tuple(_field(s) for s in message.signals)

    def pack(self, values: Mapping[str, float]) -> bytes:
        """The payload of ``values`` (one per signal; other keys are ignored). A value whose
        raw integer does not fit its field raises ValueError, as cantools' packing does."""
        packed = 0
        for name, start, mask, _, lowest, highest, to_raw, _ in self._fields:
            raw = to_raw(values[name])
            if not lowest <= raw <= highest:
                raise ValueError(f"{self.name}.{name}: raw value {raw} does not fit its field")
            packed |= (raw & mask) << start
        return packed.to_bytes(self.length, "little")

    def unpack(self, data: bytes | bytearray) -> dict[str, int | float]:
        """Every signal's physical value in ``data`` (``self.length`` bytes)."""
        packed = int.from_bytes(data, "little")
        values: dict[str, int | float] = {}
        for name, start, mask, sign_bit, _, _, _, to_scaled in self._fields:
            raw = (packed >> start) & mask
            if raw & sign_bit:
                raw -= sign_bit << 1
            values[name] = to_scaled(raw, False)
        return values
