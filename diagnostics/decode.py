"""Fast, precomputed decoding of the contract's frames in DBC units, with the contract verdict.

Measured (bench/bench_diagnostics.py): cantools 45's ``Message.decode`` (bitstruct's C code)
is ~410,000 frames/s here, faster than a pure-Python shift-and-mask per signal (~310,000), so
values come from the message's bound ``decode`` looked up once per ID (no database lookup per
frame); everything around it (CRC from a precomputed seed, counter, range) is done here once
per frame. The verdicts are :class:`dbc.contract.FrameChecker`'s exactly (tested); unlike the
checker this also decodes the values of a frame with a bad CRC or MAC, for display. Values are
the DBC's physical values (what ``cantools decode`` prints), not SI.

Secured messages (contract version 2): with the keys (``verifiers``, one per channel and
direction) the MAC and the freshness window are checked first, as the receivers do
(``bad_mac``, ``stale_freshness``, ``counter_jump``, ``freshness_sync``); without them a
secured frame that passes its E2E checks is ``unverified`` (``counter_skipped`` and the
failures still show as such).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from decimal import Decimal

from fwid.dbc.contract import (
    AUTH_VERDICTS,
    COUNTER_MODULO,
    PROTOCOL_SIGNALS,
    Contract,
    Verdict,
)
from fwid.dbc.crc8 import CRC8_TABLE
from fwid.dbc.secoc import MAX_DELTA, RESYNC_CYCLES, AuthVerdict, Verifier


def decimals_of(scale: float, offset: float = 0.0) -> int:
    """Digits after the point that a value with this resolution needs (0.05 -> 2, 0.025 -> 3)."""
    digits = 0
    for number in (scale, offset):
        exponent = Decimal(repr(float(number))).normalize().as_tuple().exponent
        if isinstance(exponent, int):
            digits = max(digits, -exponent)
    return digits


@dataclass(frozen=True)
class SignalCodec:
    name: str
    scale: float
    offset: float
    unit: str
    minimum: float
    maximum: float
    choices: dict[int, str] | None
    decimals: int
    integer: bool            # scale and offset are integers: the value is an int


@dataclass
class MessageCodec:
    name: str
    frame_id: int
    length: int
    cycle_time: float                        # s, 0 if not periodic
    is_fd: bool
    pdu_length: int                          # bytes under the CRC (the E2E PDU)
    data_id: int
    direction: str | None                    # whose key secures it; None: not secured
    crc_seed: int                            # CRC state after the two data-ID bytes
    signals: tuple[SignalCodec, ...]         # all signals in DBC order
    data_signals: tuple[SignalCodec, ...]    # without CRC8 / ALIVE_COUNTER / SecOC fields
    decode: Callable[..., dict[str, float]] | None = None    # cantools Message.decode
    by_name: dict[str, SignalCodec] = field(default_factory=dict)


@dataclass(slots=True)
class Decoded:
    """A decoded frame: values in DBC units (all signals, CRC8 and ALIVE_COUNTER included)."""

    name: str | None
    verdict: Verdict
    values: dict[str, float | int]
    out_of_range: tuple[str, ...] = ()
    counter: int | None = None
    lost_frames: int = 0


class FastDecoder:
    """Decodes frames of the contract; keeps the last alive counter of each message on each
    channel (a log of two buses, as ``candump -L any`` records, has two counter sequences).
    Only frames of the message's format (classic, or CAN FD for a secured message) with an
    11-bit identifier are contract frames: an extended frame or one of the other format on a
    contract ID is not one (``Decoded.name`` None, verdict ``unknown_id``). ``keys``
    (direction -> key) enables verification."""

    def __init__(self, contract: Contract, keys: dict[str, bytes] | None = None) -> None:
        self.contract = contract
        self.keys = dict(keys or {})
        self.codecs: dict[int, MessageCodec] = {}
        self.by_name: dict[str, MessageCodec] = {}
        self._last_counter: dict[tuple[str, int], int] = {}
        self._verifiers: dict[tuple[str, str], Verifier] = {}
        for message in contract.database.messages:
            codec = _compile(contract, message)
            self.codecs[codec.frame_id] = codec
            self.by_name[codec.name] = codec

    def reset(self) -> None:
        self._last_counter.clear()
        self._verifiers.clear()

    def _verifier(self, channel: str, direction: str) -> Verifier | None:
        verifier = self._verifiers.get((channel, direction))
        if verifier is None and direction in self.keys:
            verifier = Verifier(self.keys[direction], MAX_DELTA, RESYNC_CYCLES)
            self._verifiers[(channel, direction)] = verifier
        return verifier

    def values(self, codec: MessageCodec, data: bytes) -> dict[str, float | int]:
        """DBC-unit values of every signal (no checks; ``data`` must have the DBC length)."""
        return codec.decode(data, False, True)      # decode_choices=False, scaling=True

    def decode(self, frame_id: int, data: bytes, is_extended: bool = False,
               channel: str = "", is_fd: bool | None = None, timestamp: float = 0.0
               ) -> Decoded:
        """``is_fd`` None: from the length (only a CAN FD frame is longer than 8 bytes);
        ``timestamp`` (s): the receive time, for the freshness resynchronisation."""
        if is_fd is None:
            is_fd = len(data) > 8
        codec = None if is_extended else self.codecs.get(frame_id)
        if codec is None or codec.is_fd != is_fd:
            return Decoded(None, Verdict.UNKNOWN_ID, {})
        if len(data) != codec.length:
            return Decoded(codec.name, Verdict.BAD_DLC, {})
        values = self.values(codec, data)
        counter = data[1] & 0x0F
        verified = False
        if codec.direction is not None:
            verifier = self._verifier(channel, codec.direction)
            if verifier is not None:
                auth = verifier.verify(codec.data_id, codec.cycle_time, data, timestamp)
                if auth is not AuthVerdict.AUTHENTIC:
                    return Decoded(codec.name, AUTH_VERDICTS[auth], values, (), counter)
                verified = True
        crc = codec.crc_seed
        table = CRC8_TABLE
        for byte in data[1:codec.pdu_length]:
            crc = table[crc ^ byte]
        if crc ^ 0xFF != data[0]:
            return Decoded(codec.name, Verdict.BAD_CRC, values, (), counter)
        key = (channel, frame_id)
        last = self._last_counter.get(key)
        lost = 0
        if last is None:
            self._last_counter[key] = counter
            verdict = Verdict.FIRST
        else:
            step = (counter - last) % COUNTER_MODULO
            if step == 0:
                verdict = Verdict.COUNTER_REPEATED
            else:
                self._last_counter[key] = counter
                if step == 1:
                    verdict = Verdict.OK
                else:
                    verdict = Verdict.COUNTER_SKIPPED
                    lost = step - 1
        out_of_range = tuple(s.name for s in codec.data_signals
                             if not s.minimum <= values[s.name] <= s.maximum)
        if out_of_range and verdict.usable:
            verdict = Verdict.OUT_OF_RANGE
        elif codec.direction is not None and not verified and verdict in _INTACT:
            verdict = Verdict.UNVERIFIED        # (a skipped counter still says so)
        return Decoded(codec.name, verdict, values, out_of_range, counter, lost)


_INTACT = (Verdict.OK, Verdict.FIRST)


def _compile(contract: Contract, message) -> MessageCodec:
    spec = contract.by_id[message.frame_id]
    crc = 0xFF
    for byte in (spec.data_id & 0xFF, spec.data_id >> 8):
        crc = CRC8_TABLE[crc ^ byte]
    codecs = []
    for s in message.signals:
        scale, offset = float(s.scale), float(s.offset)
        codecs.append(SignalCodec(
            name=s.name, scale=scale, offset=offset, unit=s.unit or "",
            minimum=float(s.minimum) if s.minimum is not None else float("-inf"),
            maximum=float(s.maximum) if s.maximum is not None else float("inf"),
            choices={int(k): str(v) for k, v in s.choices.items()} if s.choices else None,
            decimals=decimals_of(scale, offset),
            integer=scale.is_integer() and offset.is_integer()))
    signals = tuple(codecs)
    return MessageCodec(
        name=message.name, frame_id=message.frame_id, length=message.length,
        cycle_time=(message.cycle_time or 0) / 1000.0, is_fd=spec.is_fd,
        pdu_length=spec.pdu_length, data_id=spec.data_id, direction=spec.direction,
        crc_seed=crc, signals=signals,
        data_signals=tuple(s for s in signals if s.name not in PROTOCOL_SIGNALS),
        decode=message.decode, by_name={s.name: s for s in signals})
