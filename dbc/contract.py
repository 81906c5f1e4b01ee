"""Encode and check frames against the DBC contract (version 2).

Every message carries ``CRC8`` (byte 0) and ``ALIVE_COUNTER`` (low nibble of byte 1), see
:mod:`dbc.crc8`; a secured message adds the freshness value and the MAC (:mod:`dbc.secoc`).
:class:`FrameEncoder` fills all of them; :class:`FrameChecker` verifies DLC, MAC and freshness
(when it has the direction's key), CRC, counter progression and signal ranges and returns
physical values in SI units with a verdict. Decoding never raises on bus data.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import cantools

from fwid.dbc import DBC_PATH
from fwid.dbc.crc8 import e2e_crc
from fwid.dbc.packing import MessagePacker
from fwid.dbc.secoc import (
    DIRECTION_OF_SENDER,
    PDU_BYTES,
    SECOC_SIGNALS,
    SECURED_LENGTH,
    AuthVerdict,
    Signer,
    Verifier,
)
from fwid.dbc.units import si_factor

CRC_SIGNAL = "CRC8"
COUNTER_SIGNAL = "ALIVE_COUNTER"
COUNTER_MODULO = 16
E2E_SIGNALS = (CRC_SIGNAL, COUNTER_SIGNAL)
PROTOCOL_SIGNALS = E2E_SIGNALS + SECOC_SIGNALS


class Verdict(enum.Enum):
    """What the contract check found; the first failing check wins."""

    OK = "ok"
    FIRST = "first"                    # first frame of this message: counter accepted as start
    COUNTER_SKIPPED = "counter_skipped"  # frames were lost; this one is fresh and usable
    COUNTER_REPEATED = "counter_repeated"
    BAD_CRC = "bad_crc"
    BAD_DLC = "bad_dlc"
    OUT_OF_RANGE = "out_of_range"
    UNKNOWN_ID = "unknown_id"
    # Authentication (secured messages, checked before everything but the DLC):
    BAD_MAC = "bad_mac"
    STALE_FRESHNESS = "stale_freshness"
    COUNTER_JUMP = "counter_jump"
    FRESHNESS_SYNC = "freshness_sync"
    UNVERIFIED = "unverified"   # a secured frame intact by E2E, its MAC not checked (no key)

    @property
    def usable(self) -> bool:
        """The values may be used (the frame is intact and new)."""
        return self in (Verdict.OK, Verdict.FIRST, Verdict.COUNTER_SKIPPED)

    @property
    def is_auth(self) -> bool:
        """Refused by authentication: not the sender's frame, or not a new one."""
        return self in AUTH_VERDICTS.values()

    @property
    def is_error(self) -> bool:
        """Counts against the message's error counter. An authentication refusal does not:
        a frame without a valid MAC or with an old freshness value says nothing about the
        genuine sender, and counting it would let any bus writer invalidate an input."""
        return self not in (Verdict.OK, Verdict.FIRST, Verdict.UNVERIFIED) and not self.is_auth


AUTH_VERDICTS = {
    AuthVerdict.BAD_MAC: Verdict.BAD_MAC,
    AuthVerdict.STALE_FRESHNESS: Verdict.STALE_FRESHNESS,
    AuthVerdict.COUNTER_JUMP: Verdict.COUNTER_JUMP,
    AuthVerdict.SYNCING: Verdict.FRESHNESS_SYNC,
}


@dataclass(frozen=True)
class SignalSpec:
    name: str
    unit: str
    si_factor: float
    minimum: float
    maximum: float
    choices: Mapping[int, str] | None
    length: int                   # bits

    @property
    def modulo(self) -> int:
        """Where a counter in this field wraps: 2 ** length."""
        return 1 << self.length


@dataclass(frozen=True)
class MessageSpec:
    name: str
    frame_id: int
    length: int
    cycle_time: float          # s
    data_id: int
    sender: str
    signals: tuple[SignalSpec, ...]
    comment: str
    is_fd: bool = False

    # Derived once per message (the codec asks for them on every frame, 1000 times a second
    # in the offline runner); the fields are frozen, so they cannot go stale.
    @cached_property
    def secured(self) -> bool:
        """Carries a freshness value and a MAC (a SecOC-style secured PDU)."""
        return any(s.name in SECOC_SIGNALS for s in self.signals)

    @cached_property
    def direction(self) -> str | None:
        """Whose key secures it (None for a message that is not secured)."""
        return DIRECTION_OF_SENDER[self.sender] if self.secured else None

    @cached_property
    def pdu_length(self) -> int:
        """Bytes of the E2E-protected PDU (the whole payload of a message not secured)."""
        return PDU_BYTES if self.secured else self.length

    @cached_property
    def data_signals(self) -> tuple[SignalSpec, ...]:
        return tuple(s for s in self.signals if s.name not in PROTOCOL_SIGNALS)

    def signal(self, name: str) -> SignalSpec:
        return next(s for s in self.signals if s.name == name)


@dataclass(frozen=True)
class DecodedFrame:
    frame_id: int
    name: str | None
    verdict: Verdict
    signals: dict[str, float] = field(default_factory=dict)   # SI units; empty if undecodable
    out_of_range: tuple[str, ...] = ()
    counter: int | None = None
    lost_frames: int = 0
    freshness: int | None = None     # the secured message's freshness value
    verified: bool = False           # the MAC and freshness were checked (and passed)


def load_database(path: str | Path = DBC_PATH) -> cantools.database.can.Database:
    """The DBC parsed strictly by cantools (overlapping signals, bad ranges raise)."""
    database = cantools.database.load_file(str(path), strict=True)
    if not isinstance(database, cantools.database.can.Database):
        raise ValueError(f"{path}: not a CAN database")
    return database


def _required(value: float | None, what: str) -> float:
    if value is None:
        raise ValueError(f"{what} is missing")
    return float(value)


class Contract:
    """The parsed DBC: message specs by name and by ID, their packers by name, and the
    cantools database."""

    def __init__(self, path: str | Path = DBC_PATH) -> None:
        self.database = load_database(path)
        self.messages: dict[str, MessageSpec] = {}
        self.by_id: dict[int, MessageSpec] = {}
        self.packers: dict[str, MessagePacker] = {}
        for message in self.database.messages:
            spec = _message_spec(message)
            self.messages[spec.name] = spec
            self.by_id[spec.frame_id] = spec
            self.packers[spec.name] = MessagePacker(message)

    def sent_by(self, node: str) -> tuple[MessageSpec, ...]:
        return tuple(m for m in self.messages.values() if m.sender == node)


def _message_spec(message: cantools.database.Message) -> MessageSpec:
    if message.dbc is None:
        raise ValueError(f"{message.name}: no DBC attributes")
    attributes = message.dbc.attributes
    signals = tuple(
        SignalSpec(
            name=s.name,
            unit=s.unit or "",
            si_factor=si_factor(s.unit),
            minimum=_bound(s.minimum, s.name, 0.0, f"{message.name}.{s.name} minimum"),
            maximum=_bound(s.maximum, s.name, float((1 << s.length) - 1),
                           f"{message.name}.{s.name} maximum"),
            choices={int(k): str(v) for k, v in s.choices.items()} if s.choices else None,
            length=s.length,
        )
        for s in message.signals
    )
    names = {s.name for s in signals}
    if not set(E2E_SIGNALS) <= names:
        raise ValueError(f"{message.name}: lacks {CRC_SIGNAL}/{COUNTER_SIGNAL}")
    secoc = names & set(SECOC_SIGNALS)
    if secoc and (secoc != set(SECOC_SIGNALS) or message.length != SECURED_LENGTH
                  or not message.is_fd or message.senders[0] not in DIRECTION_OF_SENDER):
        raise ValueError(f"{message.name}: a secured message is a {SECURED_LENGTH}-byte CAN FD "
                         f"frame with {' and '.join(SECOC_SIGNALS)} from "
                         f"{' or '.join(DIRECTION_OF_SENDER)}")
    return MessageSpec(
        name=message.name,
        frame_id=message.frame_id,
        length=message.length,
        cycle_time=_required(message.cycle_time, f"{message.name} cycle time") / 1000.0,
        data_id=int(attributes["E2EDataID"].value),
        sender=message.senders[0],
        signals=signals,
        comment=message.comment or "",
        is_fd=bool(message.is_fd),
    )


def _bound(value: float | None, signal: str, default: float, what: str) -> float:
    """A signal's DBC limit; the freshness value and the MAC span their whole field."""
    if signal in SECOC_SIGNALS:
        return default if value is None else float(value)
    return _required(value, what)


class FrameEncoder:
    """Encodes SI values into payloads, filling the alive counter and the CRC, and for a
    secured message the freshness value and the MAC with ``signers[direction]``."""

    def __init__(self, contract: Contract, signers: Mapping[str, Signer] | None = None) -> None:
        self._contract = contract
        self._signers = dict(signers or {})
        self._counters: dict[str, int] = {}

    def encode(self, name: str, values_si: Mapping[str, float]) -> tuple[int, bytes]:
        """Return (frame ID, payload). Values outside the DBC range saturate at its limits,
        as a sensor's output does; a missing or non-finite value raises ValueError."""
        spec = self._contract.messages[name]
        counter = self._counters.get(name, -1) + 1
        counter %= COUNTER_MODULO
        self._counters[name] = counter
        physical: dict[str, float] = {name: 0 for name in PROTOCOL_SIGNALS}
        physical[COUNTER_SIGNAL] = counter
        for signal in spec.data_signals:
            value = values_si.get(signal.name)
            if value is None:
                raise ValueError(f"{name}: no value for {signal.name}")
            value = float(value) / signal.si_factor
            if not math.isfinite(value):
                raise ValueError(f"{name}: {signal.name} is not finite")
            physical[signal.name] = min(max(value, signal.minimum), signal.maximum)
        payload = bytearray(self._contract.packers[name].pack(physical)[:spec.pdu_length])
        payload[0] = e2e_crc(spec.data_id, payload)
        if spec.direction is None:
            return spec.frame_id, bytes(payload)
        signer = self._signers.get(spec.direction)
        if signer is None:
            raise ValueError(f"{name}: a secured message needs the {spec.direction} key")
        return spec.frame_id, signer.secure(spec.data_id, bytes(payload))


class FrameChecker:
    """Checks received frames; keeps the last counter of each message for progression.

    With ``verifiers`` (direction -> :class:`dbc.secoc.Verifier`) a secured message of that
    direction is authenticated first (MAC, then freshness window; refusals are the
    ``bad_mac``/``stale_freshness``/``counter_jump``/``freshness_sync`` verdicts) and needs
    ``now``; without its direction's verifier it is only E2E-checked and ``verified`` is False.
    """

    def __init__(self, contract: Contract,
                 verifiers: Mapping[str, Verifier] | None = None) -> None:
        self._contract = contract
        self._verifiers = dict(verifiers or {})
        self._last_counter: dict[int, int] = {}

    def reset(self) -> None:
        """Forget counters and freshness references (after a bus reconnect every message
        starts afresh and resynchronises)."""
        self._last_counter.clear()
        for verifier in self._verifiers.values():
            verifier.restart()

    def check(self, frame_id: int, data: bytes | bytearray, now: float | None = None,
              is_fd: bool | None = None) -> DecodedFrame:
        """``is_fd``: the frame's format as received (None: not known, as in a log without
        it); a classic frame on a CAN FD message's identifier or the reverse is ``bad_dlc``."""
        spec = self._contract.by_id.get(frame_id)
        if spec is None:
            return DecodedFrame(frame_id, None, Verdict.UNKNOWN_ID)
        if len(data) != spec.length or (is_fd is not None and is_fd != spec.is_fd):
            return DecodedFrame(frame_id, spec.name, Verdict.BAD_DLC)
        freshness = None
        verifier = self._verifiers.get(spec.direction) if spec.direction else None
        if spec.secured:
            freshness = int.from_bytes(data[PDU_BYTES:PDU_BYTES + 8], "little")
        if verifier is not None:
            if now is None:
                raise ValueError("checking a secured frame needs its receive time")
            auth = verifier.verify(spec.data_id, spec.cycle_time, bytes(data), now)
            if auth is not AuthVerdict.AUTHENTIC:
                return DecodedFrame(frame_id, spec.name, AUTH_VERDICTS[auth],
                                    freshness=freshness)
        if e2e_crc(spec.data_id, data[:spec.pdu_length]) != data[0]:
            return DecodedFrame(frame_id, spec.name, Verdict.BAD_CRC, freshness=freshness)
        counter = data[1] & 0x0F
        verdict, lost = self._counter_verdict(frame_id, counter)
        raw = self._contract.packers[spec.name].unpack(data)
        values: dict[str, float] = {}
        out_of_range = []
        for signal in spec.data_signals:
            value = raw[signal.name]
            assert isinstance(value, int | float)   # decode_choices=False: numbers only
            if not signal.minimum <= value <= signal.maximum:
                out_of_range.append(signal.name)
            values[signal.name] = value * signal.si_factor
        if out_of_range and verdict.usable:
            verdict = Verdict.OUT_OF_RANGE
        return DecodedFrame(frame_id, spec.name, verdict, values, tuple(out_of_range), counter,
                            lost, freshness, verifier is not None)

    def _counter_verdict(self, frame_id: int, counter: int) -> tuple[Verdict, int]:
        last = self._last_counter.get(frame_id)
        if last is None:
            self._last_counter[frame_id] = counter
            return Verdict.FIRST, 0
        step = (counter - last) % COUNTER_MODULO
        if step == 0:
            return Verdict.COUNTER_REPEATED, 0
        self._last_counter[frame_id] = counter
        if step == 1:
            return Verdict.OK, 0
        return Verdict.COUNTER_SKIPPED, step - 1
