"""A SocketCAN bus that reads every queued frame with one system call and sends with one.

python-can's ``SocketcanBus`` spends six system calls on each received frame (two clock reads,
``select``, ``recvmsg``, the ``SIOCGIFNAME`` ioctl Python's socket module makes to name the
sender's interface, and a clock read after ``select``) and four on each sent one (a clock read,
``select``, ``send``, a clock read). That is nothing on a kernel with a vDSO, but inside
user-mode Linux, where this project's HIL rig runs on hosts without CAN, every system call
and every clock read is a trap of about 20 us: at 100 Hz they took about a fifth of the
guest's one CPU for the daemon and the plant together.

:class:`BatchSocketcanBus` keeps python-can's socket, filters and ``Message`` objects and
changes only the two hot paths:

- ``recv``: frames come from a queue filled by ``recvmmsg(2)`` (up to :data:`BATCH` frames,
  each with its kernel receive time, one call, no name lookup); when nothing is queued it
  waits in ``ppoll(2)`` with a nanosecond timeout (Python's ``select`` also reads the clock).
  A signal ends the wait early: ``recv`` returns a frame queued by then, else None, and the
  caller's loop goes on (python-can's ``select`` resumes the wait instead, PEP 475; resuming
  here would need a clock read on every wait).
- ``send`` with ``timeout`` 0 or None: one non-blocking ``send(2)``; a full socket buffer
  ("Transmit buffer full"), ENOBUFS and every other error raise ``can.CanOperationError``
  with its errno, as python-can does. A positive timeout (wait for the queue to drain) is
  python-can's own ``send``.
"""

from __future__ import annotations

import collections
import ctypes
import ctypes.util
import errno
import os
import select
import socket
import struct
from typing import Any

import can
from can.interfaces.socketcan.constants import (
    CAN_EFF_FLAG,
    CAN_ERR_FLAG,
    CAN_RTR_FLAG,
    CANFD_BRS,
    CANFD_ESI,
    CANFD_MTU,
    SO_TIMESTAMPNS,
)
from can.interfaces.socketcan.socketcan import (
    SocketcanBus,
    build_can_frame,
    dissect_can_frame,
)

BATCH = 64                       # frames per recvmmsg call
_TIMESPEC = struct.Struct("@qq")  # struct timespec on LP64 Linux: tv_sec, tv_nsec
_CONTROL_SIZE = socket.CMSG_SPACE(_TIMESPEC.size)
_CONTROL_DATA = socket.CMSG_LEN(0)                 # offset of the timestamp in the cmsg
_CMSG_HEADER = struct.Struct("@Nii")               # cmsg_len, cmsg_level, cmsg_type


class _IoVec(ctypes.Structure):
    _fields_ = [("iov_base", ctypes.c_void_p), ("iov_len", ctypes.c_size_t)]


class _MsgHdr(ctypes.Structure):
    _fields_ = [("msg_name", ctypes.c_void_p), ("msg_namelen", ctypes.c_uint32),
                ("msg_iov", ctypes.POINTER(_IoVec)), ("msg_iovlen", ctypes.c_size_t),
                ("msg_control", ctypes.c_void_p), ("msg_controllen", ctypes.c_size_t),
                ("msg_flags", ctypes.c_int)]


class _MMsgHdr(ctypes.Structure):
    _fields_ = [("msg_hdr", _MsgHdr), ("msg_len", ctypes.c_uint)]


class _PollFd(ctypes.Structure):
    _fields_ = [("fd", ctypes.c_int), ("events", ctypes.c_short), ("revents", ctypes.c_short)]


class _TimeSpec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


_libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
_libc.recvmmsg.argtypes = [ctypes.c_int, ctypes.POINTER(_MMsgHdr), ctypes.c_uint, ctypes.c_int,
                           ctypes.c_void_p]
_libc.ppoll.argtypes = [ctypes.POINTER(_PollFd), ctypes.c_ulong, ctypes.POINTER(_TimeSpec),
                        ctypes.c_void_p]


class BatchReader:
    """``recvmmsg`` into preallocated buffers on one socket file descriptor; decodes each
    datagram as a SocketCAN frame (classic or FD) with its SO_TIMESTAMPNS stamp."""

    def __init__(self, fd: int, channel: str, batch: int = BATCH) -> None:
        self.fd = fd
        self.channel = channel
        self.batch = batch
        self._frames = ctypes.create_string_buffer(batch * CANFD_MTU)
        self._controls = ctypes.create_string_buffer(batch * _CONTROL_SIZE)
        self._iovecs = (_IoVec * batch)()
        self._headers = (_MMsgHdr * batch)()
        frames_at, controls_at = ctypes.addressof(self._frames), ctypes.addressof(self._controls)
        for i in range(batch):
            self._iovecs[i].iov_base = frames_at + i * CANFD_MTU
            self._iovecs[i].iov_len = CANFD_MTU
            hdr = self._headers[i].msg_hdr
            hdr.msg_iov = ctypes.pointer(self._iovecs[i])
            hdr.msg_iovlen = 1
            hdr.msg_control = controls_at + i * _CONTROL_SIZE
            hdr.msg_controllen = _CONTROL_SIZE
        self._filled = 0   # entries the last call filled: the kernel rewrote their controllen
        self._poll = _PollFd(fd, select.POLLIN, 0)
        self._timeout = _TimeSpec()
        self._timeout_at = ctypes.pointer(self._timeout)

    def read_queued(self) -> list[can.Message]:
        """Every frame the socket holds now (at most ``batch``), oldest first; [] if none."""
        for i in range(self._filled):
            self._headers[i].msg_hdr.msg_controllen = _CONTROL_SIZE
        self._filled = 0
        count = _libc.recvmmsg(self.fd, self._headers, self.batch, socket.MSG_DONTWAIT, None)
        if count < 0:
            code = ctypes.get_errno()
            if code in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EINTR):
                return []
            raise can.CanOperationError(f"Error receiving: {os.strerror(code)}", code)
        self._filled = count
        return [self._message(i) for i in range(count)]

    def wait(self, timeout: float | None) -> bool:
        """Wait until a frame is queued (True) or ``timeout`` seconds pass (False); None waits
        without limit. A signal ends the wait early: True if a frame is queued by then."""
        limit = None
        if timeout is not None:
            whole = int(timeout)
            self._timeout.tv_sec, self._timeout.tv_nsec = whole, int((timeout - whole) * 1e9)
            limit = self._timeout_at
        ready = _libc.ppoll(ctypes.byref(self._poll), 1, limit, None)
        if ready < 0 and ctypes.get_errno() == errno.EINTR:
            # The signal's Python handler runs before the next line; a frame that came before
            # the signal is still taken (a node stopped by SIGTERM judges what it was sent).
            self._timeout.tv_sec = self._timeout.tv_nsec = 0
            ready = _libc.ppoll(ctypes.byref(self._poll), 1, self._timeout_at, None)
        if ready < 0:
            code = ctypes.get_errno()
            if code == errno.EINTR:
                return False
            raise can.CanOperationError(f"Failed to receive: {os.strerror(code)}", code)
        if ready and self._poll.revents & select.POLLNVAL:
            raise can.CanOperationError("Failed to receive: socket closed", errno.EBADF)
        return ready > 0

    def _message(self, i: int) -> can.Message:
        entry = self._headers[i]
        frame = ctypes.string_at(ctypes.addressof(self._frames) + i * CANFD_MTU, entry.msg_len)
        can_id, length, flags, data = dissect_can_frame(frame)
        extended = bool(can_id & CAN_EFF_FLAG)
        return can.Message(
            timestamp=self._timestamp(i, entry.msg_hdr.msg_controllen),
            channel=self.channel,
            arbitration_id=can_id & (0x1FFFFFFF if extended else 0x7FF),
            is_extended_id=extended,
            is_remote_frame=bool(can_id & CAN_RTR_FLAG),
            is_error_frame=bool(can_id & CAN_ERR_FLAG),
            is_fd=len(frame) == CANFD_MTU,
            # MSG_DONTROUTE marks a frame this host sent (Documentation/networking/can.rst)
            is_rx=not entry.msg_hdr.msg_flags & socket.MSG_DONTROUTE,
            bitrate_switch=bool(flags & CANFD_BRS),
            error_state_indicator=bool(flags & CANFD_ESI),
            dlc=length,
            data=data,
        )

    def _timestamp(self, i: int, control_length: int) -> float:
        """The kernel's receive time (CLOCK_REALTIME, s) of entry ``i``; 0.0 without one."""
        if control_length < _CONTROL_DATA + _TIMESPEC.size:
            return 0.0
        control = ctypes.string_at(ctypes.addressof(self._controls) + i * _CONTROL_SIZE,
                                   _CONTROL_DATA + _TIMESPEC.size)
        _length, level, kind = _CMSG_HEADER.unpack_from(control)
        if level != socket.SOL_SOCKET or kind != SO_TIMESTAMPNS:   # SCM_ = SO_ (SocketcanBus)
            return 0.0
        seconds, nanoseconds = _TIMESPEC.unpack_from(control, _CONTROL_DATA)
        return seconds + nanoseconds * 1e-9


class BatchSocketcanBus(SocketcanBus):
    """python-can's SocketCAN bus with batched receive and a one-call send (module doc)."""

    def __init__(self, channel: str, **kwargs: Any) -> None:
        super().__init__(channel=channel, **kwargs)
        self._reader = BatchReader(self.socket.fileno(), channel)
        self._queued: collections.deque[can.Message] = collections.deque()
        self._found_empty = False

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if not self._queued:
            will_wait = timeout is None or timeout > 0.0
            # Found empty by the last call and about to wait: straight to ppoll, which
            # returns at once if a frame came since (readiness is level-triggered).
            if not (will_wait and self._found_empty):
                self._queued.extend(self._reader.read_queued())
            if not self._queued and will_wait and self._reader.wait(timeout):
                self._queued.extend(self._reader.read_queued())
            if not self._is_filtered:   # the kernel refused the filters: python-can's own check
                self._queued = collections.deque(filter(self._matches_filters, self._queued))
            self._found_empty = not self._queued
        return self._queued.popleft() if self._queued else None

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if timeout:
            super().send(msg, timeout)
            return
        try:
            self.socket.send(build_can_frame(msg), socket.MSG_DONTWAIT)
        except BlockingIOError as error:   # python-can's select found the socket not writable
            raise can.CanOperationError("Transmit buffer full", error.errno) from error
        except OSError as error:
            raise can.CanOperationError(f"Failed to transmit: {error.strerror}",
                                        error.errno) from error
