"""The batched SocketCAN bus on a real vcan0, against python-can's own SocketcanBus reading
and writing the same channel (the reference: both take the kernel's frames and stamps)."""

from __future__ import annotations

import socket
import threading
import time

import can

from fwid.dbc.canbus import open_bus

from .conftest import CHANNEL

FIELDS = ("timestamp", "arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame",
          "is_fd", "is_rx", "bitrate_switch", "error_state_indicator", "dlc", "data", "channel")


def reference_bus() -> can.BusABC:
    bus = can.Bus(interface="socketcan", channel=CHANNEL, fd=True)
    bus.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)   # none of them lost
    return bus


def messages() -> list[can.Message]:
    return [
        can.Message(arbitration_id=0x123, data=b"12345678", is_extended_id=False),
        can.Message(arbitration_id=0x1ABCDE, data=b"\x01", is_extended_id=True),
        can.Message(arbitration_id=0x055, is_remote_frame=True, dlc=3, is_extended_id=False),
        can.Message(arbitration_id=0x300, data=bytes(range(24)), is_fd=True,
                    bitrate_switch=True, is_extended_id=False),
    ]


def drain(bus: can.BusABC) -> list[can.Message]:
    frames = []
    while (message := bus.recv(0.0)) is not None:
        frames.append(message)
    return frames


def test_it_receives_what_python_can_receives_field_for_field():
    with reference_bus() as reference, open_bus(CHANNEL) as batched, \
            can.Bus(interface="socketcan", channel=CHANNEL, fd=True) as sender:
        for _ in range(50):                # 200 frames: more than one batch of 64
            for message in messages():
                sender.send(message)
        time.sleep(0.2)
        got, expected = drain(batched), drain(reference)
    assert len(expected) == 200
    assert [{f: getattr(m, f) for f in FIELDS} for m in got] == \
        [{f: getattr(m, f) for f in FIELDS} for m in expected]


def test_what_it_sends_python_can_receives_unchanged():
    with reference_bus() as reference, open_bus(CHANNEL) as batched:
        for message in messages():
            batched.send(message, timeout=0)
        time.sleep(0.1)
        received = drain(reference)
    sent_fields = [f for f in FIELDS if f not in ("timestamp", "is_rx", "channel")]
    assert [{f: getattr(m, f) for f in sent_fields} for m in received] == \
        [{f: getattr(m, f) for f in sent_fields} for m in messages()]


def test_a_poll_after_an_empty_one_still_sees_a_new_frame():
    with open_bus(CHANNEL) as batched, \
            can.Bus(interface="socketcan", channel=CHANNEL, fd=True) as sender:
        drain(batched)
        assert batched.recv(0.0) is None
        sender.send(messages()[0])
        time.sleep(0.05)
        assert batched.recv(0.0) is not None


def test_a_blocking_receive_wakes_at_the_frame_or_times_out():
    with open_bus(CHANNEL) as batched, \
            can.Bus(interface="socketcan", channel=CHANNEL, fd=True) as sender:
        drain(batched)
        start = time.monotonic()
        assert batched.recv(0.1) is None
        assert 0.09 <= time.monotonic() - start < 1.0
        timer = threading.Timer(0.2, sender.send, (messages()[1],))
        start = time.monotonic()
        timer.start()
        message = batched.recv(5.0)
        waited = time.monotonic() - start
        timer.join()
    assert message is not None and message.arbitration_id == 0x1ABCDE
    assert 0.15 <= waited < 2.0


def test_the_kernel_filter_passes_only_the_identifiers_asked_for():
    with open_bus(CHANNEL, receive_ids=(0x123, 0x300)) as batched, \
            can.Bus(interface="socketcan", channel=CHANNEL, fd=True) as sender:
        for message in messages():
            sender.send(message)
        time.sleep(0.1)
        received = drain(batched)
    assert [m.arbitration_id for m in received] == [0x123, 0x300]
