"""Live frames from a bus: socketcan read straight from the raw socket (one ``recvmsg`` per
frame, kernel timestamps, kernel filters, 1 MiB receive buffer, drop counter), any other
python-can interface (``virtual``, ...) through ``bus.recv``.

:meth:`LiveSource.frames` yields a :class:`Frame` per frame and ``None`` when nothing arrived for
``idle`` seconds, so a caller can flush output or refresh a view without extra syscalls.
"""

from __future__ import annotations

import contextlib
import socket
import struct
import time
from collections.abc import Iterator

import can

from fwid.dbc.canbus import open_bus
from fwid.diagnostics.frames import CAN_EFF_FLAG, CAN_EFF_MASK, CAN_ERR_FLAG, CAN_RTR_FLAG, Frame

SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
SO_RXQ_OVFL = 40
SO_RCVBUFFORCE = getattr(socket, "SO_RCVBUFFORCE", 33)
# open_bus asks for 1 MiB, which the kernel caps at net.core.rmem_max (often 208 KiB, a few
# hundred frames: a vcan skb takes ~0.8 KiB). With CAP_NET_ADMIN (root on a rig) force more,
# as candump -r does: a 1 s stall at a full 500 kbit/s bus then still loses nothing.
FORCED_RECEIVE_BUFFER = 8 << 20
_TIMESPEC = struct.Struct("@ll")
_UINT32 = struct.Struct("@I")
_HEADER = struct.Struct("=IB")
CANFD_MTU = 72


class SourceError(Exception):
    """The bus cannot be opened."""


class LiveSource:
    def __init__(self, channel: str, interface: str = "socketcan",
                 kernel_filters: list[dict[str, object]] | None = None) -> None:
        self.channel = channel
        self.interface = interface
        try:
            self.bus = open_bus(channel, interface)
            if kernel_filters is not None:
                self.bus.set_filters(kernel_filters)   # type: ignore[arg-type]
        except (OSError, can.CanError, ValueError, ImportError) as error:
            reason = getattr(error, "strerror", None) or str(error) or type(error).__name__
            raise SourceError(f"cannot open {interface} channel {channel}: {reason}") from None
        raw = getattr(self.bus, "socket", None)
        self.socket: socket.socket | None = raw if isinstance(raw, socket.socket) else None
        self.kernel_drops = 0
        self._drop_base: int | None = None
        if self.socket is not None:
            with contextlib.suppress(OSError):
                self.socket.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
            with contextlib.suppress(OSError):
                self.socket.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, FORCED_RECEIVE_BUFFER)

    @property
    def receive_buffer(self) -> int | None:
        """The socket's receive buffer in bytes (what the kernel granted)."""
        if self.socket is None:
            return None
        return self.socket.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)

    def close(self) -> None:
        self.bus.shutdown()

    def __enter__(self) -> LiveSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def frames(self, idle: float = 0.1) -> Iterator[Frame | None]:
        if self.socket is not None:
            yield from self._socketcan_frames(self.socket, idle)
            return
        channel = self.channel
        while True:
            message = self.bus.recv(timeout=idle)
            yield None if message is None else Frame.from_message(message, channel)

    def _socketcan_frames(self, sock: socket.socket, idle: float) -> Iterator[Frame | None]:
        sock.settimeout(None)
        seconds = int(idle)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO,
                        _TIMESPEC.pack(seconds, int((idle - seconds) * 1e6)))
        ancillary_size = socket.CMSG_SPACE(_TIMESPEC.size) + socket.CMSG_SPACE(_UINT32.size)
        channel = self.channel
        recvmsg = sock.recvmsg
        unpack_header = _HEADER.unpack_from
        unpack_time = _TIMESPEC.unpack_from
        now = time.time
        while True:
            try:
                raw, ancillary, _flags, _addr = recvmsg(CANFD_MTU, ancillary_size)
            except BlockingIOError:
                yield None
                continue
            except InterruptedError:
                continue
            can_id, length = unpack_header(raw)
            timestamp = None
            for level, kind, payload in ancillary:
                if level == socket.SOL_SOCKET:
                    if kind == SO_TIMESTAMPNS:
                        sec, nsec = unpack_time(payload)
                        timestamp = sec + nsec * 1e-9
                    elif kind == SO_RXQ_OVFL:
                        self._note_drops(_UINT32.unpack_from(payload)[0])
            frame = Frame(now() if timestamp is None else timestamp, channel,
                          can_id & CAN_EFF_MASK, raw[8:8 + length],
                          is_extended=bool(can_id & CAN_EFF_FLAG),
                          is_remote=bool(can_id & CAN_RTR_FLAG),
                          is_error=bool(can_id & CAN_ERR_FLAG), is_fd=len(raw) > 16)
            if frame.is_remote:
                frame.data = b""
            yield frame

    def _note_drops(self, total: int) -> None:
        # The counter is per socket since it was created; the first value is the baseline 0.
        if self._drop_base is None:
            self._drop_base = 0
        self.kernel_drops = total - self._drop_base
