"""The fast decoder agrees with the contract's FrameChecker (verdicts, values) and with
cantools (values in DBC units) on valid, corrupted and random frames."""

from __future__ import annotations

import random

import pytest

from fwid.config.keys import published_key_ring, published_signers, published_verifiers
from fwid.dbc.contract import FrameChecker, FrameEncoder, Verdict
from fwid.dbc.crc8 import e2e_crc
from fwid.diagnostics.decode import FastDecoder, decimals_of
from fwid.diagnostics.synth import values_at


@pytest.mark.parametrize(("scale", "digits"), [(1, 0), (0.5, 1), (0.05, 2), (0.025, 3),
                                                (0.004, 3), (0.001, 3), (0.25, 2)])
def test_decimals_follow_the_resolution(scale: float, digits: int) -> None:
    assert decimals_of(scale) == digits


def test_verdicts_and_values_match_frame_checker(contract) -> None:
    """With the keys on both sides, over every kind of damage: the same verdict, counter,
    loss, ranges and values as the receivers' FrameChecker (every verdict but ``unverified``,
    which needs no keys, is seen)."""
    rng = random.Random(6)
    signers = published_signers()
    encoder = FrameEncoder(contract, signers)
    checker = FrameChecker(contract, published_verifiers())
    decoder = FastDecoder(contract, published_key_ring().keys)
    seen = set()
    previous = (0, bytearray())
    for step in range(4000):
        now = 0.002 * step
        spec = rng.choice(list(contract.messages.values()))
        values = {s.name: rng.uniform(1.2 * s.minimum, 1.2 * s.maximum) * s.si_factor
                  for s in spec.data_signals}
        frame_id, payload = encoder.encode(spec.name, values)
        data = bytearray(payload)
        roll = rng.random()
        if roll < 0.04:
            data[rng.randrange(1, 8)] ^= 1 << rng.randrange(8)       # bad CRC or bad MAC
        elif roll < 0.07 and spec.direction is not None:              # authentic, bad CRC
            pdu = bytearray(data[:8])
            pdu[rng.randrange(1, 8)] ^= 1 << rng.randrange(8)
            data = bytearray(signers[spec.direction].secure(spec.data_id, bytes(pdu)))
        elif roll < 0.08 and spec.direction is not None:              # freshness jump
            signers[spec.direction].counter._next[spec.data_id] += 50
            data = bytearray(encoder.encode(spec.name, values)[1])
        elif roll < 0.10:
            data = bytearray(rng.getrandbits(8) for _ in range(spec.length))    # garbage
        elif roll < 0.12:
            data = data[:rng.randrange(0, 8)]                         # short
        elif roll < 0.14:
            frame_id = rng.randrange(0x7FF)                           # maybe unknown
        elif roll < 0.18 and step:
            frame_id, data = previous                                 # repeat: replay
        elif roll < 0.22 and spec.direction is None:
            data[2:] = bytes(rng.getrandbits(8) for _ in range(6))    # often out of range
            data[0] = e2e_crc(contract.by_id[frame_id].data_id, data)
        previous = frame_id, bytearray(data)
        is_fd = len(data) > 8
        expected = checker.check(frame_id, bytes(data), now, is_fd)
        got = decoder.decode(frame_id, bytes(data), timestamp=now)
        if expected.verdict is Verdict.BAD_DLC and got.name is None:
            continue     # a classic frame on an FD identifier: the tool marks it, not judged
        assert got.verdict is expected.verdict, (step, expected, got)
        assert got.counter == expected.counter or not expected.verdict.usable
        assert got.lost_frames == expected.lost_frames
        assert got.out_of_range == expected.out_of_range
        seen.add(got.verdict)
        for signal in (contract.by_id[frame_id].data_signals if expected.signals else ()):
            assert got.values[signal.name] * signal.si_factor == pytest.approx(
                expected.signals[signal.name], abs=1e-9)
    assert seen == set(Verdict) - {Verdict.UNVERIFIED}


def test_without_keys_a_secured_frame_is_unverified_and_a_forgery_is_not_noticed(contract
                                                                                  ) -> None:
    encoder = FrameEncoder(contract, published_signers())
    decoder = FastDecoder(contract)
    _, genuine = encoder.encode("DRIVER", values_at(contract, "DRIVER", 0))
    forged = bytearray(genuine)
    forged[-1] ^= 1
    assert decoder.decode(0x160, genuine).verdict is Verdict.UNVERIFIED
    keyed = FastDecoder(contract, published_key_ring().keys)
    assert keyed.decode(0x160, bytes(forged)).verdict is Verdict.BAD_MAC
    assert decoder.decode(0x160, bytes(forged)).verdict is Verdict.COUNTER_REPEATED


def test_values_match_cantools_for_every_message(contract, decoder) -> None:
    encoder = FrameEncoder(contract, published_signers())
    for t in (0.0, 1.3, 2.9, 4.4):
        for name in contract.messages:
            frame_id, payload = encoder.encode(name, values_at(contract, name, t))
            reference = contract.database.decode_message(frame_id, payload,
                                                         decode_choices=False)
            got = decoder.decode(frame_id, payload)
            assert got.verdict.usable or got.verdict is Verdict.UNVERIFIED
            assert set(got.values) == set(reference)
            for key, value in reference.items():
                assert got.values[key] == pytest.approx(value, abs=1e-9), (name, key)


def test_bad_crc_frames_still_show_values_but_leave_the_counter(contract, decoder) -> None:
    encoder = FrameEncoder(contract, published_signers())
    _, first = encoder.encode("IMU", values_at(contract, "IMU", 0))
    _, second = encoder.encode("IMU", values_at(contract, "IMU", 0))
    corrupted = bytes([first[0] ^ 0x55]) + first[1:]
    assert decoder.decode(0x140, first).verdict is Verdict.UNVERIFIED     # no keys
    bad = decoder.decode(0x140, corrupted)
    assert bad.verdict is Verdict.BAD_CRC and bad.values
    assert decoder.decode(0x140, second).verdict is Verdict.UNVERIFIED
    assert decoder.decode(0x140, second).verdict is Verdict.COUNTER_REPEATED
