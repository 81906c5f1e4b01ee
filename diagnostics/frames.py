"""A received or logged CAN frame, lighter than ``can.Message`` (the hot paths create many)."""

from __future__ import annotations

import can

CAN_EFF_FLAG = 0x80000000
CAN_RTR_FLAG = 0x40000000
CAN_ERR_FLAG = 0x20000000
CAN_EFF_MASK = 0x1FFFFFFF


class Frame:
    """One classic (or FD) frame. ``timestamp`` is seconds since the epoch (kernel time live)."""

    __slots__ = ("arbitration_id", "channel", "data", "dlc", "is_error", "is_extended", "is_fd",
                 "is_remote", "timestamp")

    def __init__(self, timestamp: float, channel: str, arbitration_id: int, data: bytes,
                 *, is_extended: bool = False, is_remote: bool = False, is_error: bool = False,
                 is_fd: bool | None = None, dlc: int | None = None) -> None:
        """``is_fd`` None: from the length (only a CAN FD frame carries more than 8 bytes)."""
        self.timestamp = timestamp
        self.channel = channel
        self.arbitration_id = arbitration_id
        self.data = data
        self.is_extended = is_extended
        self.is_remote = is_remote
        self.is_error = is_error
        self.is_fd = len(data) > 8 if is_fd is None else is_fd
        self.dlc = len(data) if dlc is None else dlc

    def __repr__(self) -> str:
        return (f"Frame({self.timestamp:.6f}, {self.channel!r}, 0x{self.arbitration_id:X}, "
                f"{self.data.hex()}, ext={self.is_extended}, rtr={self.is_remote}, "
                f"err={self.is_error})")

    def candump_id(self) -> str:
        """The identifier as candump writes it: 3 hex digits, 8 for extended and error frames
        (an error frame carries CAN_ERR_FLAG)."""
        if self.is_error:
            return f"{(self.arbitration_id & CAN_EFF_MASK) | CAN_ERR_FLAG:08X}"
        if self.is_extended:
            return f"{self.arbitration_id:08X}"
        return f"{self.arbitration_id:03X}"

    def key(self) -> tuple[object, ...]:
        """What identifies the frame on the bus (timestamp and channel left out)."""
        return (self.arbitration_id, self.is_extended, self.is_remote, self.is_error,
                self.dlc, bytes(self.data))

    @classmethod
    def from_message(cls, message: can.Message, default_channel: str = "can0") -> Frame:
        channel = message.channel
        if channel is None:
            channel = default_channel
        elif isinstance(channel, int) or (isinstance(channel, str) and channel.isdigit()):
            channel = f"can{channel}"
        return cls(float(message.timestamp or 0.0), str(channel), message.arbitration_id,
                   bytes(message.data), is_extended=message.is_extended_id,
                   is_remote=message.is_remote_frame, is_error=message.is_error_frame,
                   is_fd=message.is_fd, dlc=message.dlc)

    def to_message(self) -> can.Message:
        return can.Message(timestamp=self.timestamp, channel=self.channel,
                           arbitration_id=self.arbitration_id, is_extended_id=self.is_extended,
                           is_remote_frame=self.is_remote, is_error_frame=self.is_error,
                           is_fd=self.is_fd, dlc=self.dlc, data=self.data, check=False)
