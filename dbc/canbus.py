"""Opening a python-can bus and sending on it without ever blocking the caller's loop.

On SocketCAN the bus is :class:`dbc.batch_socketcan.BatchSocketcanBus`: python-can's, with a
receive path of one system call per batch of frames."""

from __future__ import annotations

import errno
import socket
import time
from collections.abc import Callable

import can

from fwid.dbc.batch_socketcan import BatchSocketcanBus

RECEIVE_BUFFER_BYTES = 1 << 20


def open_bus(channel: str, interface: str = "socketcan",
             receive_ids: tuple[int, ...] | None = None) -> can.BusABC:
    """Open ``channel``; with ``receive_ids`` only those identifiers pass the kernel filter."""
    filters: list[can.typechecking.CanFilter] | None = None
    if receive_ids is not None:
        filters = [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in receive_ids]
    if interface == "socketcan":   # fd=True: CAN_RAW_FD_FRAMES (the secured messages are FD)
        bus: can.BusABC = BatchSocketcanBus(channel, can_filters=filters,
                                            receive_own_messages=False, fd=True)
    else:
        bus = can.Bus(interface=interface, channel=channel, can_filters=filters)
    raw_socket = getattr(bus, "socket", None)
    if isinstance(raw_socket, socket.socket):
        # The default receive buffer holds a few hundred frames; a stalled reader loses
        # frames beyond that. The kernel caps the request at net.core.rmem_max.
        raw_socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
    return bus


RETRY_PAUSE = 0.0002   # s between two attempts at a send refused with ENOBUFS


def send_frame(bus: can.BusABC, frame_id: int, payload: bytes, retry_budget: float,
               clock: Callable[[], float] = time.monotonic,
               sleep: Callable[[float], None] = time.sleep) -> bool:
    """Send one frame (CAN FD with bit-rate switch when the payload is longer than 8 bytes);
    retry ENOBUFS (python-can raises it at once) for at most ``retry_budget`` seconds of
    ``clock`` after the first refusal, then give up. Returns whether the frame went out."""
    fd = len(payload) > 8
    message = can.Message(arbitration_id=frame_id, data=payload, is_extended_id=False,
                          is_fd=fd, bitrate_switch=fd)
    give_up_at: float | None = None   # the clock is read only once a send is refused
    while True:
        try:
            bus.send(message, timeout=0)
            return True
        except can.CanOperationError as exc:
            no_buffer = exc.error_code == errno.ENOBUFS or "No buffer space" in str(exc)
            if not no_buffer:
                raise
            now = clock()
            give_up_at = now + retry_budget if give_up_at is None else give_up_at
            if now >= give_up_at:
                raise
            sleep(RETRY_PAUSE)
