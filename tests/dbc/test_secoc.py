"""AES-128-CMAC against RFC 4493's published vectors, a secured frame against OpenSSL's CMAC,
and the freshness rules: window, replay, jump, resynchronisation, persistence."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from fwid.dbc.secoc import (
    MAC_BYTES,
    SECURED_LENGTH,
    Authenticator,
    AuthVerdict,
    FreshnessCounter,
    FreshnessError,
    FreshnessWindow,
    Verifier,
    cmac_aes128,
    split_secured,
)

RFC4493_KEY = bytes.fromhex("2b7e151628aed2a6abf7158809cf4f3c")
RFC4493_MESSAGE = bytes.fromhex(
    "6bc1bee22e409f96e93d7e117393172aae2d8a571e03ac9c9eb76fac45af8e51"
    "30c81c46a35ce411e5fbc1191a0a52eff69f2445df4f9b17ad2b417be66c3710")


@pytest.mark.parametrize(("length", "tag"), [
    (0, "bb1d6929e95937287fa37d129b756746"),     # RFC 4493 example 1
    (16, "070a16b46b4d4144f79bdd9dd04a287c"),    # example 2
    (40, "dfa66747de9ae63030ca32611497c827"),    # example 3
    (64, "51f0bebf7e3b9d92fc49741779363cfe"),    # example 4
])
def test_cmac_matches_the_rfc4493_vectors(length, tag):
    assert cmac_aes128(RFC4493_KEY, RFC4493_MESSAGE[:length]).hex() == tag


# A secured IMU frame worked out by hand from the contract's text (dbc/secoc.py): data ID 4417
# (0x1141) big-endian, PDU 5A 03 10 20 30 40 50 60, freshness value 0x0000000100000002
# big-endian; the key is the repository's test key ctrl_to_vehicle. The full CMAC was computed
# with OpenSSL 3.0 outside this code:
#   printf '\x11\x41\x5a\x03\x10\x20\x30\x40\x50\x60\x00\x00\x00\x01\x00\x00\x00\x02' > v.bin
#   openssl mac -cipher AES-128-CBC -macopt hexkey:62e710dee6eddf974fa74c7f020749a7 -in v.bin CMAC
TEST_KEY = bytes.fromhex("62e710dee6eddf974fa74c7f020749a7")
DATA_ID = 0x1141
PDU = bytes.fromhex("5a03102030405060")
FRESHNESS = 0x0000000100000002
OPENSSL_CMAC = "EDF533B561CF3CE98C877683BE82CE61"
FRAME = PDU + FRESHNESS.to_bytes(8, "little") + bytes.fromhex(OPENSSL_CMAC)[:MAC_BYTES]


def test_secured_frame_matches_a_vector_made_with_openssl():
    secured = Authenticator(TEST_KEY).secure(DATA_ID, PDU, FRESHNESS)
    assert len(secured) == SECURED_LENGTH == 20
    assert secured == FRAME
    assert split_secured(secured) == (PDU, FRESHNESS, bytes.fromhex("EDF533B5"))


def test_secured_frame_agrees_with_the_openssl_command_line(tmp_path: Path):
    openssl = shutil.which("openssl")
    assert openssl, "openssl (the independent CMAC) is part of the base system"
    message = DATA_ID.to_bytes(2, "big") + PDU + (FRESHNESS + 7).to_bytes(8, "big")
    (tmp_path / "m.bin").write_bytes(message)
    result = subprocess.run([openssl, "mac", "-cipher", "AES-128-CBC", "-macopt",
                             f"hexkey:{TEST_KEY.hex()}", "-in", str(tmp_path / "m.bin"), "CMAC"],
                            capture_output=True, text=True, check=True)
    expected = bytes.fromhex(result.stdout.strip())[:MAC_BYTES]
    assert Authenticator(TEST_KEY).mac(DATA_ID, PDU, FRESHNESS + 7) == expected


@pytest.mark.parametrize("field", ["data_id", "pdu", "freshness", "key"])
def test_every_input_of_the_mac_matters(field):
    key, data_id, pdu, freshness = TEST_KEY, DATA_ID, PDU, FRESHNESS
    if field == "data_id":
        data_id ^= 1
    elif field == "pdu":
        pdu = bytes([pdu[0] ^ 0x80]) + pdu[1:]
    elif field == "freshness":
        freshness += 1 << 40
    else:
        key = bytes([key[0] ^ 1]) + key[1:]
    assert Authenticator(key).mac(data_id, pdu, freshness) != FRAME[16:]


def verifier() -> Verifier:
    return Verifier(TEST_KEY, max_delta=10, resync_cycles=3.0)


def frame(freshness: int, pdu: bytes = PDU) -> bytes:
    return Authenticator(TEST_KEY).secure(DATA_ID, pdu, freshness)


def synced(start: int = 100) -> tuple[Verifier, float]:
    """A verifier through its start-up resynchronisation; returns it and the time."""
    check = verifier()
    now = 0.0
    for k in range(4):
        verdict = check.verify(DATA_ID, 0.01, frame(start + k), now)
        now += 0.01
    assert verdict is AuthVerdict.AUTHENTIC
    return check, now


def test_at_start_nothing_is_used_for_three_cycles_then_the_highest_value_leads():
    check = verifier()
    assert check.verify(DATA_ID, 0.01, frame(500), 0.00) is AuthVerdict.SYNCING
    # a replay of an older frame inside the observation is stale and lowers nothing
    assert check.verify(DATA_ID, 0.01, frame(450), 0.01) is AuthVerdict.STALE_FRESHNESS
    assert check.verify(DATA_ID, 0.01, frame(501), 0.02) is AuthVerdict.SYNCING
    assert check.verify(DATA_ID, 0.01, frame(460), 0.031) is AuthVerdict.STALE_FRESHNESS
    assert check.verify(DATA_ID, 0.01, frame(502), 0.032) is AuthVerdict.AUTHENTIC


def test_forged_mac_is_refused_and_leaves_the_state_alone():
    check, now = synced()
    forged = bytearray(frame(104))
    forged[-1] ^= 0x01
    assert check.verify(DATA_ID, 0.01, bytes(forged), now) is AuthVerdict.BAD_MAC
    assert check.verify(DATA_ID, 0.01, frame(104), now) is AuthVerdict.AUTHENTIC


@pytest.mark.parametrize("age", [0, 1, 2, 15, 16, 17, 100, 1000])
def test_a_verbatim_replay_of_any_age_is_stale(age):
    check, now = synced(start=2000)
    recorded = [frame(2000 + k) for k in range(4)]
    for k in range(4, 1100):
        assert check.verify(DATA_ID, 0.01, frame(2000 + k), now) is AuthVerdict.AUTHENTIC
        recorded.append(frame(2000 + k))
        now += 0.01
    replay = recorded[-1 - age]
    assert check.verify(DATA_ID, 0.01, replay, now) is AuthVerdict.STALE_FRESHNESS


def test_the_window_takes_losses_up_to_max_delta_and_a_larger_jump_resynchronises():
    check, now = synced()                                    # last accepted: 103
    assert check.verify(DATA_ID, 0.01, frame(113), now) is AuthVerdict.AUTHENTIC  # step 10
    assert check.verify(DATA_ID, 0.01, frame(124), now) is AuthVerdict.COUNTER_JUMP  # step 11
    # resynchronising: three cycles without acceptance, then from the highest value on
    assert check.verify(DATA_ID, 0.01, frame(125), now + 0.01) is AuthVerdict.SYNCING
    assert check.verify(DATA_ID, 0.01, frame(126), now + 0.031) is AuthVerdict.AUTHENTIC
    assert check.verify(DATA_ID, 0.01, frame(113), now + 0.04) is AuthVerdict.STALE_FRESHNESS


def test_window_rules_on_their_own():
    window = FreshnessWindow(max_delta=2, resync_time=0.0)
    assert window.judge(10, 0.0) is AuthVerdict.SYNCING
    assert window.judge(11, 0.0) is AuthVerdict.AUTHENTIC
    assert window.judge(11, 0.0) is AuthVerdict.STALE_FRESHNESS
    assert window.judge(13, 0.0) is AuthVerdict.AUTHENTIC
    assert window.judge(16, 0.0) is AuthVerdict.COUNTER_JUMP
    assert window.syncing


def test_freshness_never_repeats_across_restarts(tmp_path: Path):
    state = tmp_path / "freshness-VEHICLE"
    first = FreshnessCounter(state, block=8)
    used = [first.next(1) for _ in range(20)] + [first.next(2) for _ in range(3)]
    assert used[:20] == list(range(20))                       # per message, one step a frame
    second = FreshnessCounter(state, block=8)                 # a restart (or a crash)
    assert second.start > max(used)
    assert second.next(1) > max(used) and second.next(2) > max(used)
    assert int(state.read_text()) >= second.start + 8          # reserved before use
    assert state.stat().st_mode & 0o077 == 0


def test_a_malformed_freshness_state_refuses_to_start(tmp_path: Path):
    state = tmp_path / "freshness-STAB_CTRL"
    state.write_text("12x\n")
    with pytest.raises(FreshnessError, match="not a freshness bound"):
        FreshnessCounter(state)


def test_an_unwritable_state_directory_refuses_to_start(tmp_path: Path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(FreshnessError, match="cannot write"):
        FreshnessCounter(blocker / "freshness-VEHICLE")
