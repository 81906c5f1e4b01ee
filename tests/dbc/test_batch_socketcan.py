"""The batched SocketCAN reader on a host without CAN: a Unix datagram socket pair carries the
kernel's frame layouts (python-can's own ``build_can_frame`` writes them) and, with
SO_TIMESTAMPNS, the same receive-time ancillary data a CAN_RAW socket gives. The reader on a
real vcan0, against python-can's own bus, is tests/hil/test_batch_socketcan.py."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import can
import pytest
from can.interfaces.socketcan.constants import SO_TIMESTAMPNS
from can.interfaces.socketcan.socketcan import build_can_frame

from fwid.dbc.batch_socketcan import BatchReader

FIELDS = ("arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame", "is_fd",
          "bitrate_switch", "error_state_indicator", "dlc", "data")


@pytest.fixture
def pair() -> Iterator[tuple[socket.socket, socket.socket]]:
    sender, receiver = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    receiver.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    receiver.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    yield sender, receiver
    sender.close()
    receiver.close()


def sample_messages() -> list[can.Message]:
    return [
        can.Message(arbitration_id=0x123, data=b"\x01\x02\x03\x04\x05\x06\x07\x08",
                    is_extended_id=False),
        can.Message(arbitration_id=0x1ABCDE0F, data=b"\xff", is_extended_id=True),
        can.Message(arbitration_id=0x055, is_remote_frame=True, dlc=3, is_extended_id=False),
        can.Message(arbitration_id=0x300, data=bytes(range(20)) + bytes(4), is_fd=True,
                    bitrate_switch=True, is_extended_id=False),
        can.Message(arbitration_id=0x301, data=bytes(range(64)), is_fd=True,
                    error_state_indicator=True, is_extended_id=False),
        can.Message(arbitration_id=0x004, data=bytes(8), is_error_frame=True,
                    is_extended_id=False),
    ]


def test_each_frame_layout_decodes_to_the_message_that_was_packed(pair):
    sender, receiver = pair
    sent = sample_messages()
    before = time.time()
    for message in sent:
        sender.send(build_can_frame(message))
    after = time.time()
    received = BatchReader(receiver.fileno(), "vcan9").read_queued()
    assert len(received) == len(sent)
    for got, expected in zip(received, sent, strict=True):
        assert {f: getattr(got, f) for f in FIELDS} == {f: getattr(expected, f) for f in FIELDS}
        assert got.channel == "vcan9"
        assert got.is_rx   # no MSG_DONTROUTE: not sent by this host's socket
        # the kernel's receive time, CLOCK_REALTIME, between the clock reads around the sends
        assert before - 1e-3 <= got.timestamp <= after + 1e-3


def test_a_backlog_comes_in_batches_oldest_first_and_then_nothing(pair):
    sender, receiver = pair
    for n in range(150):
        sender.send(build_can_frame(can.Message(arbitration_id=n, data=n.to_bytes(2, "big"),
                                                is_extended_id=False)))
    reader = BatchReader(receiver.fileno(), "vcan0", batch=64)
    batches = [reader.read_queued() for _ in range(4)]
    assert [len(b) for b in batches] == [64, 64, 22, 0]
    frames = [m for b in batches for m in b]
    assert [m.arbitration_id for m in frames] == list(range(150))
    assert [int.from_bytes(m.data, "big") for m in frames] == list(range(150))
    stamps = [m.timestamp for m in frames]
    assert stamps == sorted(stamps) and stamps[0] > 0.0


def test_wait_returns_at_a_frame_or_after_the_timeout(pair):
    sender, receiver = pair
    reader = BatchReader(receiver.fileno(), "vcan0")
    start = time.monotonic()
    assert reader.wait(0.05) is False
    waited = time.monotonic() - start
    assert 0.045 <= waited < 0.5
    sender.send(build_can_frame(sample_messages()[0]))
    start = time.monotonic()
    assert reader.wait(5.0) is True
    assert time.monotonic() - start < 1.0
    assert len(reader.read_queued()) == 1


def test_a_closed_socket_is_an_error_not_an_empty_queue(pair):
    _sender, receiver = pair
    reader = BatchReader(receiver.fileno(), "vcan0")
    receiver.close()
    with pytest.raises(can.CanOperationError) as error:
        reader.read_queued()
    assert error.value.error_code is not None
