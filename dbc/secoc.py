"""Authenticated messages in the spirit of AUTOSAR SecOC (contract version 2).

A secured message is a 20-byte CAN FD frame: bytes 0..7 the E2E-protected PDU of version 1
(CRC8, alive counter, data), bytes 8..15 the freshness value (64 bits, little-endian, like every
signal of the DBC), bytes 16..19 the MAC: the first 4 bytes of AES-128-CMAC (NIST SP 800-38B,
RFC 4493) over

    data ID (2 bytes, big-endian) || PDU (8 bytes) || freshness value (8 bytes, big-endian)

which is SecOC's DataToAuthenticator (identifier, authentic PDU, freshness value). The freshness
value goes whole on the bus, so the receiver never reconstructs it and a restart of either side
cannot make the two disagree about it; it never repeats for a key (:class:`FreshnessCounter`
reserves blocks of values in a state file before it uses them).

The receiver (:class:`FreshnessWindow`) accepts a value only above the last one it accepted and
at most ``max_delta`` above it (AUTOSAR E2E's MaxDeltaCounter: the loss it tolerates). A larger
step of an authentic frame (the sender restarted, or many frames were lost) and the receiver's
own start both resynchronise: for ``resync_time`` no frame of the message is used, the highest
authentic freshness value seen becomes the reference, and only frames above it are accepted.
Only the genuine sender can make new authentic values, so the highest one seen in a window of
a few cycles is the genuine sender's; a replayed frame is always below it.
"""

from __future__ import annotations

import enum
import os
from dataclasses import dataclass
from pathlib import Path

from cryptography.hazmat.primitives.ciphers import algorithms
from cryptography.hazmat.primitives.cmac import CMAC

PDU_BYTES = 8
FRESHNESS_BYTES = 8
MAC_BYTES = 4                      # truncated MAC: 32 of CMAC's 128 bits
SECURED_LENGTH = PDU_BYTES + FRESHNESS_BYTES + MAC_BYTES
KEY_BYTES = 16                     # AES-128
FRESHNESS_SIGNAL = "SECOC_FRESHNESS"
MAC_SIGNAL = "SECOC_MAC"
SECOC_SIGNALS = (FRESHNESS_SIGNAL, MAC_SIGNAL)

# The two directions, each with its own key: what STAB_CTRL sends and what the vehicle sends.
CTRL_TO_VEHICLE = "ctrl_to_vehicle"
VEHICLE_TO_CTRL = "vehicle_to_ctrl"
DIRECTIONS = (CTRL_TO_VEHICLE, VEHICLE_TO_CTRL)
DIRECTION_OF_SENDER = {"STAB_CTRL": CTRL_TO_VEHICLE, "VEHICLE": VEHICLE_TO_CTRL}


def cmac_aes128(key: bytes, message: bytes) -> bytes:
    """The full 16-byte AES-CMAC of ``message`` (RFC 4493)."""
    mac = CMAC(algorithms.AES(key))
    mac.update(message)
    return mac.finalize()


def data_to_authenticate(data_id: int, pdu: bytes, freshness: int) -> bytes:
    return data_id.to_bytes(2, "big") + pdu + freshness.to_bytes(FRESHNESS_BYTES, "big")


class Authenticator:
    """Truncated AES-128-CMAC with one key; the key schedule is done once, each MAC copies it."""

    def __init__(self, key: bytes) -> None:
        if len(key) != KEY_BYTES:
            raise ValueError(f"an AES-128 key is {KEY_BYTES} bytes, not {len(key)}")
        self._keyed = CMAC(algorithms.AES(key))

    def mac(self, data_id: int, pdu: bytes, freshness: int) -> bytes:
        mac = self._keyed.copy()
        mac.update(data_to_authenticate(data_id, pdu, freshness))
        return mac.finalize()[:MAC_BYTES]

    def secure(self, data_id: int, pdu: bytes, freshness: int) -> bytes:
        """The secured payload: PDU, freshness value, truncated MAC."""
        return (pdu + freshness.to_bytes(FRESHNESS_BYTES, "little")
                + self.mac(data_id, pdu, freshness))


def split_secured(data: bytes) -> tuple[bytes, int, bytes]:
    """(PDU, freshness value, MAC) of a secured payload of :data:`SECURED_LENGTH` bytes."""
    pdu = data[:PDU_BYTES]
    freshness = int.from_bytes(data[PDU_BYTES:PDU_BYTES + FRESHNESS_BYTES], "little")
    return pdu, freshness, data[PDU_BYTES + FRESHNESS_BYTES:]


class AuthVerdict(enum.Enum):
    AUTHENTIC = "authentic"
    BAD_MAC = "bad_mac"                   # not made with the key: forged or corrupted
    STALE_FRESHNESS = "stale_freshness"   # authentic but not newer than the last accepted: replay
    COUNTER_JUMP = "counter_jump"         # authentic, beyond the window: resynchronising
    SYNCING = "freshness_sync"            # authentic, received while resynchronising


@dataclass
class FreshnessWindow:
    """Receiver state of one secured message (see the module text)."""

    max_delta: int          # largest accepted step of the freshness value (frames lost + 1)
    resync_time: float      # s without acceptance while resynchronising
    last: int | None = None                # highest accepted value
    candidate: int | None = None           # highest authentic value seen while resynchronising
    resync_until: float | None = None

    @property
    def syncing(self) -> bool:
        return self.last is None

    def judge(self, freshness: int, now: float) -> AuthVerdict:
        """The verdict on an authentic frame's freshness value, received at ``now``."""
        if self.last is None:
            return self._resync(freshness, now)
        step = freshness - self.last
        if step <= 0:
            return AuthVerdict.STALE_FRESHNESS
        if step > self.max_delta:
            self.last = None
            self.candidate = None
            self._resync(freshness, now)
            return AuthVerdict.COUNTER_JUMP
        self.last = freshness
        return AuthVerdict.AUTHENTIC

    def _resync(self, freshness: int, now: float) -> AuthVerdict:
        if self.candidate is None or self.resync_until is None:
            self.candidate, self.resync_until = freshness, now + self.resync_time
            return AuthVerdict.SYNCING
        if now < self.resync_until:
            if freshness <= self.candidate:     # older than an authentic frame already seen
                return AuthVerdict.STALE_FRESHNESS
            self.candidate = freshness
            return AuthVerdict.SYNCING
        step = freshness - self.candidate
        if step <= 0:
            return AuthVerdict.STALE_FRESHNESS
        if step > self.max_delta:       # still moving on: observe afresh from this value
            self.candidate, self.resync_until = freshness, now + self.resync_time
            return AuthVerdict.COUNTER_JUMP
        self.last, self.candidate, self.resync_until = freshness, None, None
        return AuthVerdict.AUTHENTIC

    def restart(self) -> None:
        self.last = self.candidate = self.resync_until = None


class Verifier:
    """Checks secured payloads of one direction: MAC first, then freshness per message."""

    def __init__(self, key: bytes, max_delta: int, resync_cycles: float) -> None:
        self._authenticator = Authenticator(key)
        self._max_delta = max_delta
        self._resync_cycles = resync_cycles
        self.windows: dict[int, FreshnessWindow] = {}

    def verify(self, data_id: int, cycle_time: float, data: bytes, now: float) -> AuthVerdict:
        pdu, freshness, mac = split_secured(data)
        if self._authenticator.mac(data_id, pdu, freshness) != mac:
            return AuthVerdict.BAD_MAC
        window = self.windows.get(data_id)
        if window is None:
            window = FreshnessWindow(self._max_delta, self._resync_cycles * cycle_time)
            self.windows[data_id] = window
        return window.judge(freshness, now)

    def syncing(self) -> bool:
        return any(w.syncing for w in self.windows.values())

    def restart(self) -> None:
        """Forget every reference (after a reconnect): each message resynchronises."""
        for window in self.windows.values():
            window.restart()


class FreshnessError(RuntimeError):
    """The freshness state file cannot be read or written: the node must not send."""


RESERVATION_BLOCK = 1 << 16   # values reserved per write: 655 s of one message at 100 Hz


class FreshnessCounter:
    """Per-message freshness values of one sender that never repeat across restarts.

    The state file holds L, a bound below which every value may have been used. At start every
    message counts from L and L + block is written (atomically, fsynced) before the first frame;
    when a message reaches the written bound the next block is written. A crash loses at most
    one block of values, never reuses one. ``path=None`` keeps the state in memory (the offline
    runner's simulated processes, unit tests)."""

    def __init__(self, path: Path | None, block: int = RESERVATION_BLOCK) -> None:
        self._path = path
        self._block = block
        self._start = self._read()
        self._reserved = self._start
        self._next: dict[int, int] = {}
        self._reserve(self._start + block)

    def next(self, data_id: int) -> int:
        value = self._next.get(data_id, self._start)
        if value >= self._reserved:
            self._reserve(max(self._next.values(), default=value) + self._block)
        self._next[data_id] = value + 1
        return value

    @property
    def start(self) -> int:
        return self._start

    def _read(self) -> int:
        if self._path is None or not self._path.exists():
            return 0
        try:
            text = self._path.read_text(encoding="ascii").strip()
        except (OSError, UnicodeDecodeError) as exc:
            raise FreshnessError(f"{self._path}: cannot read: {exc}") from exc
        if not text.isdigit() or len(text) > 20 or int(text) >= 1 << 63:
            raise FreshnessError(f"{self._path}: not a freshness bound (a decimal below 2^63); "
                                 "a lost bound needs new keys, never a reset to 0")
        return int(text)

    def _reserve(self, bound: int) -> None:
        self._reserved = bound
        if self._path is None:
            return
        temporary = self._path.with_name(self._path.name + ".tmp")
        try:
            self._path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
            descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(descriptor, "w", encoding="ascii") as handle:
                handle.write(f"{bound}\n")
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(temporary, self._path)
            directory = os.open(self._path.parent, os.O_RDONLY)
            try:
                os.fsync(directory)
            finally:
                os.close(directory)
        except OSError as exc:
            raise FreshnessError(f"{self._path}: cannot write the freshness bound: {exc}") \
                from exc


class Signer:
    """Secures the PDUs of one sender: its direction's key and its freshness counter."""

    def __init__(self, key: bytes, counter: FreshnessCounter) -> None:
        self._authenticator = Authenticator(key)
        self.counter = counter

    def secure(self, data_id: int, pdu: bytes) -> bytes:
        return self._authenticator.secure(data_id, pdu, self.counter.next(data_id))


MAX_DELTA = 10         # largest accepted freshness step: 9 frames lost (a message is stale
                       # after 10 cycles anyway: daemon.yaml inputs.timeout_cycles)
RESYNC_CYCLES = 3.0    # cycles of observation when resynchronising (the genuine sender's next
                       # frame is due within one)


@dataclass
class NodeSecurity:
    """What one node needs: a signer for its own direction, a verifier for the other's."""

    signers: dict[str, Signer]
    verifiers: dict[str, Verifier]


def node_security(node: str, keys: dict[str, bytes], freshness_state: Path | None
                  ) -> NodeSecurity:
    """Signer and verifier of ``node`` (STAB_CTRL or VEHICLE) from the two directions' keys;
    the node's freshness bound lives in ``freshness_state`` (None: in memory)."""
    own = DIRECTION_OF_SENDER[node]
    (other,) = (d for d in DIRECTIONS if d != own)
    return NodeSecurity({own: Signer(keys[own], FreshnessCounter(freshness_state))},
                        {other: Verifier(keys[other], MAX_DELTA, RESYNC_CYCLES)})


def freshness_state_file(state_dir: Path, node: str) -> Path:
    return state_dir / f"freshness-{node}"
