"""The contract's own packing against cantools' Message.encode / decode_simple, the reference:
every message of the DBC, random raw values over each field's whole range (its ends, zero and
values whose scaled form rounds at .5 among them), the same bytes and the same values."""

from __future__ import annotations

import random

import cantools
import pytest

from fwid.dbc.contract import Contract
from fwid.dbc.packing import MessagePacker

CONTRACT = Contract()
MESSAGES = [m.name for m in CONTRACT.database.messages]


def raw_limits(signal) -> tuple[int, int]:
    if signal.is_signed:
        return -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
    return 0, (1 << signal.length) - 1


def random_raw(signal, rng: random.Random) -> int:
    lowest, highest = raw_limits(signal)
    return rng.choice((lowest, highest, 0, min(highest, 1), rng.randint(lowest, highest)))


@pytest.mark.parametrize("name", MESSAGES)
def test_packing_gives_cantools_bytes_and_values(name):
    message = CONTRACT.database.get_message_by_name(name)
    packer = CONTRACT.packers[name]
    rng = random.Random(name)
    for _ in range(300):
        raws = {s.name: random_raw(s, rng) for s in message.signals}
        physical = {s.name: s.conversion.raw_to_scaled(raws[s.name], False)
                    for s in message.signals}
        # half-way values between two raw steps: the rounding must be cantools' own
        physical = {s.name: v + 0.5 * s.scale * rng.choice((0, 0, 1))
                    if raws[s.name] < raw_limits(s)[1] else v
                    for s, v in zip(message.signals, physical.values(), strict=True)}
        expected = message.encode(physical, scaling=True, strict=False)
        assert packer.pack(physical) == expected
        decoded = packer.unpack(expected)
        reference = message.decode_simple(expected, decode_choices=False, scaling=True)
        assert decoded == reference
        assert [type(v) for v in decoded.values()] == [type(reference[k]) for k in decoded]


def test_random_payloads_unpack_as_cantools_decodes_them():
    rng = random.Random(3)
    for name in MESSAGES:
        message = CONTRACT.database.get_message_by_name(name)
        for _ in range(200):
            data = bytes(rng.getrandbits(8) for _ in range(message.length))
            assert CONTRACT.packers[name].unpack(data) == message.decode_simple(
                data, decode_choices=False, scaling=True)


def test_a_raw_value_outside_its_field_is_refused():
    packer = CONTRACT.packers["MOTOR_TORQUE_CMD"]
    values = {s.name: 0 for s in CONTRACT.database.get_message_by_name(
        "MOTOR_TORQUE_CMD").signals}
    values["TORQUE_CMD_FL"] = 2048.0   # 12-bit signed field: -2048..2047
    with pytest.raises(ValueError, match="TORQUE_CMD_FL"):
        packer.pack(values)
    values["TORQUE_CMD_FL"] = 2047.0
    assert packer.pack(values)


def test_a_big_endian_or_float_signal_is_refused():
    dbc = """VERSION ""
BU_: A
BO_ 256 M: 8 A
 SG_ X : 7|16@0+ (1,0) [0|65535] "" A
BO_ 257 N: 8 A
 SG_ Y : 0|32@1- (1,0) [0|1] "" A
SIG_VALTYPE_ 257 Y : 1;
"""
    database = cantools.database.load_string(dbc, "dbc")
    for name, signal in (("M", "X"), ("N", "Y")):
        with pytest.raises(ValueError, match=f"{name}.{signal}"):
            MessagePacker(database.get_message_by_name(name))
