"""The bus contract: round trips, range boundaries and every verdict of the frame checker."""

from __future__ import annotations

import math

import cantools
import pytest

from fwid.config.keys import published_signers, published_verifiers
from fwid.dbc import DBC_PATH
from fwid.dbc.contract import Contract, FrameChecker, FrameEncoder, Verdict
from fwid.dbc.crc8 import crc8_sae_j1850, e2e_crc

CONTRACT = Contract()


def midrange_values(name: str) -> dict[str, float]:
    """A value inside every signal's range, different per signal, in SI units."""
    spec = CONTRACT.messages[name]
    values = {}
    for index, signal in enumerate(spec.data_signals):
        fraction = 0.2 + 0.05 * index
        physical = signal.minimum + fraction * (signal.maximum - signal.minimum)
        values[signal.name] = physical * signal.si_factor
    return values



def test_crc8_catalogue_check_value():
    # CRC-8/SAE-J1850 in the CRC RevEng catalogue: check = 0x4B, residue 0xC4.
    assert crc8_sae_j1850(b"123456789") == 0x4B


def test_crc_depends_on_data_id():
    payload = bytes(8)
    assert e2e_crc(0x1111, payload) != e2e_crc(0x1112, payload)


@pytest.mark.parametrize("name", sorted(CONTRACT.messages))
def test_round_trip_every_message(name):
    encoder, checker = FrameEncoder(CONTRACT, published_signers()), FrameChecker(CONTRACT)
    values = midrange_values(name)
    frame_id, payload = encoder.encode(name, values)
    decoded = checker.check(frame_id, payload)
    assert decoded.name == name
    assert decoded.verdict is Verdict.FIRST
    message = CONTRACT.database.get_message_by_name(name)
    for signal in CONTRACT.messages[name].data_signals:
        scale = message.get_signal_by_name(signal.name).scale * signal.si_factor
        assert decoded.signals[signal.name] == pytest.approx(values[signal.name], abs=scale)
    # cantools, an independent decoder, reads the same physical values from our payload
    reference = cantools.database.load_file(str(DBC_PATH)).decode_message(
        frame_id, payload, decode_choices=False)
    for signal in CONTRACT.messages[name].data_signals:
        assert reference[signal.name] * signal.si_factor == pytest.approx(
            decoded.signals[signal.name], abs=1e-9)


@pytest.mark.parametrize("name", sorted(CONTRACT.messages))
def test_range_boundaries_are_exact(name):
    encoder, checker = FrameEncoder(CONTRACT, published_signers()), FrameChecker(CONTRACT)
    spec = CONTRACT.messages[name]
    for bound in ("minimum", "maximum"):
        values = {s.name: getattr(s, bound) * s.si_factor for s in spec.data_signals}
        decoded = checker.check(*encoder.encode(name, values))
        assert decoded.verdict.usable, (name, bound, decoded.out_of_range)
        for s in spec.data_signals:
            assert decoded.signals[s.name] == pytest.approx(values[s.name], rel=1e-9, abs=1e-12)


def test_encoder_saturates_and_rejects_non_finite():
    encoder, checker = FrameEncoder(CONTRACT, published_signers()), FrameChecker(CONTRACT)
    values = midrange_values("WHEEL_SPEEDS")
    values["WHEEL_SPEED_FL"] = 1e6
    decoded = checker.check(*encoder.encode("WHEEL_SPEEDS", values))
    assert decoded.signals["WHEEL_SPEED_FL"] == 200.0
    values["WHEEL_SPEED_FL"] = math.nan
    with pytest.raises(ValueError, match="not finite"):
        encoder.encode("WHEEL_SPEEDS", values)
    del values["WHEEL_SPEED_FL"]
    with pytest.raises(ValueError, match="no value"):
        encoder.encode("WHEEL_SPEEDS", values)


def test_units_are_converted_to_si_once():
    encoder, checker = FrameEncoder(CONTRACT, published_signers()), FrameChecker(CONTRACT)
    frame = checker.check(*encoder.encode("STEERING", {
        "STEER_WHEEL_ANGLE": math.radians(90.0), "STEER_WHEEL_RATE": math.radians(720.0)}))
    assert frame.signals["STEER_WHEEL_ANGLE"] == pytest.approx(math.radians(90.0))
    raw = CONTRACT.database.decode_message("STEERING", encoder.encode("STEERING", {
        "STEER_WHEEL_ANGLE": math.radians(90.0), "STEER_WHEEL_RATE": 0.0})[1])
    assert raw["STEER_WHEEL_ANGLE"] == pytest.approx(90.0)


def frames(name: str, count: int) -> list[tuple[int, bytes]]:
    encoder = FrameEncoder(CONTRACT, published_signers())
    return [encoder.encode(name, midrange_values(name)) for _ in range(count)]


def test_counter_progression_ok_then_wraps():
    checker = FrameChecker(CONTRACT)
    verdicts = [checker.check(*f).verdict for f in frames("IMU", 40)]
    assert verdicts[0] is Verdict.FIRST
    assert all(v is Verdict.OK for v in verdicts[1:])   # includes two wraps 15 -> 0


def test_repeated_counter():
    checker = FrameChecker(CONTRACT)
    first, second = frames("IMU", 2)
    checker.check(*first)
    assert checker.check(*first).verdict is Verdict.COUNTER_REPEATED
    assert not Verdict.COUNTER_REPEATED.usable
    assert checker.check(*second).verdict is Verdict.OK


def test_skipped_counter_reports_lost_frames():
    checker = FrameChecker(CONTRACT)
    sequence = frames("IMU", 5)
    checker.check(*sequence[0])
    decoded = checker.check(*sequence[4])
    assert decoded.verdict is Verdict.COUNTER_SKIPPED
    assert decoded.lost_frames == 3
    assert decoded.verdict.usable and decoded.verdict.is_error


def test_bad_crc():
    checker = FrameChecker(CONTRACT)
    frame_id, payload = frames("WHEEL_SPEEDS", 1)[0]
    corrupted = bytearray(payload)
    corrupted[5] ^= 0x01
    decoded = checker.check(frame_id, bytes(corrupted))
    assert decoded.verdict is Verdict.BAD_CRC
    assert decoded.signals == {}


def test_wrong_dlc():
    checker = FrameChecker(CONTRACT)
    frame_id, payload = frames("WHEEL_SPEEDS", 1)[0]
    assert checker.check(frame_id, payload[:7]).verdict is Verdict.BAD_DLC
    assert checker.check(frame_id, b"").verdict is Verdict.BAD_DLC


def test_out_of_range_raw_value():
    # Raw 4095 on a 13-bit wheel speed is 204.75 rad/s, beyond the DBC's 200 rad/s maximum.
    checker = FrameChecker(CONTRACT)
    spec = CONTRACT.messages["WHEEL_SPEEDS"]
    payload = bytearray(spec.length)   # secured (20 bytes); this checker has no keys
    payload[1] = 0xF0 | 0x00     # counter 0, bits 12-15 = low nibble of raw 0xFFF
    payload[2] = 0xFF            # bits 16-23; raw FL = 0x0FFF (13 bits: 0 1111 1111 1111)
    payload[0] = e2e_crc(spec.data_id, payload)
    decoded = checker.check(spec.frame_id, bytes(payload))
    assert decoded.verdict is Verdict.OUT_OF_RANGE
    assert decoded.out_of_range == ("WHEEL_SPEED_FL",)
    assert decoded.signals["WHEEL_SPEED_FL"] == pytest.approx(204.75)


def test_unknown_id():
    decoded = FrameChecker(CONTRACT).check(0x7FF, bytes(8))
    assert decoded.verdict is Verdict.UNKNOWN_ID and decoded.name is None


def test_an_undecodable_frame_carries_no_values_counter_or_loss():
    checker = FrameChecker(CONTRACT)
    frame_id, payload = frames("IMU", 1)[0]
    for decoded in (checker.check(0x7FF, payload), checker.check(frame_id, payload[:7]),
                    checker.check(frame_id, bytes([payload[0] ^ 1]) + payload[1:])):
        assert decoded.signals == {} and decoded.out_of_range == ()
        assert decoded.counter is None and decoded.lost_frames == 0


def test_checker_never_raises_on_random_bus_data():
    import random

    rng = random.Random(1)
    checker = FrameChecker(CONTRACT)
    ids = [*CONTRACT.by_id, 0x000, 0x7FF]
    for _ in range(5000):
        length = rng.choice([0, 1, 7, 8, 8, 8])
        checker.check(rng.choice(ids), bytes(rng.getrandbits(8) for _ in range(length)))


def test_verdict_values_are_the_names_the_tools_print():
    assert {v.name.lower() for v in Verdict} == {v.value for v in Verdict}
    assert [v for v in Verdict if v.usable] == [Verdict.OK, Verdict.FIRST,
                                               Verdict.COUNTER_SKIPPED]


def test_counters_start_at_zero_and_count_no_loss_unless_skipped():
    encoder, checker = FrameEncoder(CONTRACT, published_signers()), FrameChecker(CONTRACT)
    decoded = [checker.check(*encoder.encode("IMU", midrange_values("IMU"))) for _ in range(3)]
    assert [d.counter for d in decoded] == [0, 1, 2]
    assert [d.lost_frames for d in decoded] == [0, 0, 0]
    again = checker.check(*FrameEncoder(CONTRACT, published_signers()).encode(
        "IMU", midrange_values("IMU")))
    assert again.verdict is Verdict.COUNTER_SKIPPED and again.lost_frames == 13   # 2 -> 0
    repeated = checker.check(*FrameEncoder(CONTRACT, published_signers()).encode(
        "IMU", midrange_values("IMU")))
    assert repeated.verdict is Verdict.COUNTER_REPEATED and repeated.lost_frames == 0


def crc8_bitwise(data: bytes) -> int:
    """CRC-8/SAE-J1850 bit by bit (poly 0x1D, init 0xFF, final XOR 0xFF), no table."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def test_e2e_crc_covers_the_data_id_low_byte_first_then_bytes_1_to_7():
    payload = bytes([0x00, 0x5A, 0x01, 0x80, 0xFF, 0x10, 0x33, 0xC4])
    for data_id in (0x1101, 0x1211, 0xBEEF, 0x0001):
        expected = crc8_bitwise(bytes([data_id & 0xFF, data_id >> 8]) + payload[1:])
        assert e2e_crc(data_id, payload) == expected, hex(data_id)
    assert crc8_sae_j1850(payload) == crc8_bitwise(payload)


def test_each_node_sends_its_messages():
    def names(node):
        return {m.name for m in CONTRACT.sent_by(node)}

    assert names("STAB_CTRL") == {"MOTOR_TORQUE_CMD", "CTRL_STATUS", "CTRL_DIAG",
                                  "CTRL_SECURITY"}
    assert names("TEST_RIG") == {"RIG_TRUTH_MOTION", "RIG_TRUTH_EVENTS"}
    assert len(names("VEHICLE")) == 7     # six sensor messages and MOTOR_GUARD


def test_a_dbc_with_overlapping_signals_is_refused(tmp_path):
    text = DBC_PATH.read_text(encoding="utf-8").replace(
        " SG_ CMD_STATE : 12|4@1+", " SG_ CMD_STATE : 10|4@1+")   # overlaps ALIVE_COUNTER
    broken = tmp_path / "broken.dbc"
    broken.write_text(text, encoding="utf-8")
    with pytest.raises(cantools.database.UnsupportedDatabaseFormatError, match="overlapping"):
        Contract(broken)


SECURED = ("MOTOR_TORQUE_CMD", "WHEEL_SPEEDS", "MOTOR_TORQUE_FB", "SUSPENSION_DISP", "IMU",
           "STEERING", "DRIVER")


def test_the_safety_relevant_messages_are_secured_can_fd_frames():
    secured = {m.name for m in CONTRACT.messages.values() if m.secured}
    assert secured == set(SECURED)
    for name in SECURED:
        spec = CONTRACT.messages[name]
        assert spec.is_fd and spec.length == 20 and spec.pdu_length == 8
    assert CONTRACT.messages["MOTOR_TORQUE_CMD"].direction == "ctrl_to_vehicle"
    assert CONTRACT.messages["DRIVER"].direction == "vehicle_to_ctrl"
    assert CONTRACT.database.version == "2.0.0"


def synced_checker(name: str) -> tuple[FrameChecker, FrameEncoder, float]:
    encoder, checker = FrameEncoder(CONTRACT, published_signers()), FrameChecker(
        CONTRACT, published_verifiers())
    spec = CONTRACT.messages[name]
    now = 0.0
    verdicts = []
    for _ in range(4):
        verdicts.append(checker.check(*encoder.encode(name, midrange_values(name)), now).verdict)
        now += spec.cycle_time
    assert verdicts == [Verdict.FRESHNESS_SYNC] * 3 + [Verdict.FIRST]
    return checker, encoder, now


def test_a_forged_frame_with_valid_crc_and_counter_is_bad_mac():
    checker, encoder, now = synced_checker("MOTOR_TORQUE_CMD")
    frame_id, genuine = encoder.encode("MOTOR_TORQUE_CMD", midrange_values("MOTOR_TORQUE_CMD"))
    forged = bytearray(genuine)
    forged[2] ^= 0x40                                      # another torque, then a valid CRC
    forged[0] = e2e_crc(CONTRACT.messages["MOTOR_TORQUE_CMD"].data_id, forged[:8])
    decoded = checker.check(frame_id, bytes(forged), now)
    assert decoded.verdict is Verdict.BAD_MAC and not decoded.signals
    assert checker.check(frame_id, genuine, now).verdict is Verdict.OK    # state untouched


def test_a_replayed_frame_is_stale_and_a_classic_frame_on_a_secured_id_is_bad_dlc():
    checker, encoder, now = synced_checker("DRIVER")
    frame_id, old = encoder.encode("DRIVER", midrange_values("DRIVER"))
    assert checker.check(frame_id, old, now, is_fd=True).verdict is Verdict.OK
    assert checker.check(frame_id, old, now, is_fd=True).verdict is Verdict.STALE_FRESHNESS
    assert checker.check(frame_id, old[:8], now).verdict is Verdict.BAD_DLC
    assert checker.check(frame_id, old, now, is_fd=False).verdict is Verdict.BAD_DLC


def test_authentication_refusals_are_not_e2e_errors_and_never_usable():
    for verdict in (Verdict.BAD_MAC, Verdict.STALE_FRESHNESS, Verdict.COUNTER_JUMP,
                    Verdict.FRESHNESS_SYNC):
        assert verdict.is_auth and not verdict.is_error and not verdict.usable
    assert not Verdict.BAD_CRC.is_auth and Verdict.BAD_CRC.is_error


def test_a_secured_message_needs_its_directions_signer():
    with pytest.raises(ValueError, match="ctrl_to_vehicle key"):
        FrameEncoder(CONTRACT).encode("MOTOR_TORQUE_CMD", midrange_values("MOTOR_TORQUE_CMD"))
