"""Text and JSON lines: candump-like head, DBC units, enumerations by name, verdicts."""

from __future__ import annotations

import json

from fwid.config.keys import published_key_ring, published_signers
from fwid.dbc.contract import FrameEncoder
from fwid.diagnostics.decode import FastDecoder
from fwid.diagnostics.filters import Selection
from fwid.diagnostics.formatting import LineFormatter
from fwid.diagnostics.frames import Frame


def _frame(contract, name: str, values: dict[str, float], t: float = 12.5) -> Frame:
    frame_id, payload = FrameEncoder(contract, published_signers()).encode(name, values)
    return Frame(t, "vcan0", frame_id, payload)


WHEELS = {"WHEEL_SPEED_FL": 10.0, "WHEEL_SPEED_FR": -3.25, "WHEEL_SPEED_RL": 0.0,
          "WHEEL_SPEED_RR": 154.0}


def test_text_line_is_candump_like_with_units(contract, decoder) -> None:
    frame = _frame(contract, "WHEEL_SPEEDS", WHEELS)
    line = LineFormatter(decoder).text(frame, decoder.decode(frame.arbitration_id, frame.data))
    data = frame.data.hex(" ").upper()
    assert line == (f"(12.500000) vcan0 110 [20] FD {data} WHEEL_SPEEDS unverified ctr=0  "
                    "WHEEL_SPEED_FL=10.00 rad/s WHEEL_SPEED_FR=-3.25 rad/s "
                    "WHEEL_SPEED_RL=0.00 rad/s WHEEL_SPEED_RR=154.00 rad/s")


def test_dbc_units_not_si_and_enumerations_by_name(contract, decoder) -> None:
    import math
    status = {"CTRL_MODE": 3, "SYSTEM_STATE": 2, "LTR_PREDICTED": 0.8,
              "YAW_RATE_REF": math.radians(12.5), "SPEED_REF": 80 / 3.6,
              **{s.name: 0 for s in contract.messages["CTRL_STATUS"].data_signals
                 if s.name.startswith("FAULT_")}, "FAULT_IMU": 1, "OVERRUN_COUNT": 4}
    frame = _frame(contract, "CTRL_STATUS", status)
    decoded = decoder.decode(frame.arbitration_id, frame.data)
    line = LineFormatter(decoder).text(frame, decoded)
    assert "CTRL_MODE=ROLLOVER_PREVENTION SYSTEM_STATE=DEGRADED LTR_PREDICTED=0.800 " in line
    assert "YAW_RATE_REF=12.5 deg/s SPEED_REF=80.00 km/h" in line
    assert "FAULT_IMU=1" in line and line.endswith("OVERRUN_COUNT=4")
    record = json.loads(LineFormatter(decoder).json(frame, decoded))
    assert record["signals"]["CTRL_MODE"] == 3
    assert record["labels"] == {"CTRL_MODE": "ROLLOVER_PREVENTION", "SYSTEM_STATE": "DEGRADED"}
    assert record["units"]["SPEED_REF"] == "km/h"
    assert record["signals"]["SPEED_REF"] == 80.0
    assert record["signals"]["YAW_RATE_REF"] == 12.5


def test_json_has_the_same_information_as_text(contract, decoder) -> None:
    frame = _frame(contract, "WHEEL_SPEEDS", WHEELS)
    decoded = decoder.decode(frame.arbitration_id, frame.data)
    record = json.loads(LineFormatter(decoder).json(frame, decoded))
    assert record == {
        "timestamp": 12.5, "channel": "vcan0", "id": 0x110, "extended": False, "fd": True,
        "dlc": 20,
        "data": frame.data.hex().upper(), "message": "WHEEL_SPEEDS", "verdict": "unverified",
        "counter": 0, "lost_frames": 0, "out_of_range": [],
        "signals": {"WHEEL_SPEED_FL": 10.0, "WHEEL_SPEED_FR": -3.25, "WHEEL_SPEED_RL": 0.0,
                    "WHEEL_SPEED_RR": 154.0},
        "units": dict.fromkeys(WHEELS, "rad/s"), "labels": {}}


TRUTH = {"TRUE_VX": 10.0, "TRUE_VY": 0.0, "TRUE_ROLL": 0.0, "TRUE_SIDESLIP": 0.0}


def test_verdicts_in_text(contract, decoder) -> None:
    formatter = LineFormatter(decoder)
    encoder = FrameEncoder(contract, published_signers())
    frames = [encoder.encode("RIG_TRUTH_MOTION", TRUTH) for _ in range(4)]   # classic frames
    _, first = frames[0]
    assert " first ctr=0" in formatter.text(Frame(0, "c", 0x300, first),
                                            decoder.decode(0x300, first))
    _, skipped = frames[3]
    assert " counter_skipped(lost=2) ctr=3" in formatter.text(
        Frame(0, "c", 0x300, skipped), decoder.decode(0x300, skipped))
    assert " counter_repeated ctr=3" in formatter.text(
        Frame(0, "c", 0x300, skipped), decoder.decode(0x300, skipped))
    bad = bytes([skipped[0] ^ 1]) + skipped[1:]
    assert " bad_crc ctr=3  TRUE_VX=10.00 m/s" in formatter.text(
        Frame(0, "c", 0x300, bad), decoder.decode(0x300, bad))
    short = Frame(0, "c", 0x300, b"\x01\x02")
    assert formatter.text(short, decoder.decode(0x300, short.data)).endswith(
        "[2] 01 02 RIG_TRUTH_MOTION bad_dlc")


def test_authentication_verdicts_in_text_with_the_keys(contract) -> None:
    decoder = FastDecoder(contract, published_key_ring().keys)
    formatter = LineFormatter(decoder)
    encoder = FrameEncoder(contract, published_signers())
    frames = [encoder.encode("WHEEL_SPEEDS", WHEELS)[1] for _ in range(5)]

    def text(t: float, data: bytes) -> str:
        return formatter.text(Frame(t, "c", 0x110, data), decoder.decode(0x110, data,
                                                                          timestamp=t))

    assert [" freshness_sync ctr=" in text(0.01 * k, frames[k]) for k in range(3)] == [True] * 3
    assert " first ctr=3" in text(0.03, frames[3])
    assert " stale_freshness ctr=3" in text(0.04, frames[3])
    forged = frames[4][:-1] + bytes([frames[4][-1] ^ 1])
    assert " bad_mac ctr=4  WHEEL_SPEED_FL=10.00 rad/s" in text(0.05, forged)
    assert " ok ctr=4" in text(0.05, frames[4])


def test_signal_selection_and_e2e_columns(contract, decoder) -> None:
    frame = _frame(contract, "WHEEL_SPEEDS", WHEELS)
    decoded = decoder.decode(frame.arbitration_id, frame.data)
    only = LineFormatter(decoder, Selection(decoder, signals=["_RR$"])).text(frame, decoded)
    assert only.endswith("ctr=0  WHEEL_SPEED_RR=154.00 rad/s")
    e2e = LineFormatter(decoder, show_e2e=True).text(frame, decoded)
    assert f"CRC8={frame.data[0]} ALIVE_COUNTER=0 WHEEL_SPEED_FL" in e2e


def test_unknown_error_remote_and_extended_frames(decoder) -> None:
    formatter = LineFormatter(decoder)
    unknown = Frame(1.0, "vcan0", 0x7FF, b"\x00")
    assert formatter.text(unknown, decoder.decode(0x7FF, b"\x00")) == \
        "(1.000000) vcan0 7FF [1] 00  ? unknown_id"
    error = Frame(2.0, "vcan0", 0x044, bytes([0, 0x10, 0, 0, 0, 0, 0, 0]), is_error=True)
    assert formatter.text(error, None).endswith("ERRORFRAME controller,bus_off (rx_passive)")
    record = json.loads(formatter.json(error, None))
    assert record["error_classes"] == ["controller", "bus_off"]
    assert record["controller"] == ["rx_passive"]
    remote = Frame(3.0, "vcan0", 0x200, b"", is_remote=True, dlc=8)
    assert formatter.text(remote, None) == "(3.000000) vcan0 200 [8] remote request  " \
        "CTRL_STATUS remote"
    ext = Frame(4.0, "vcan0", 0x110, b"\x11", is_extended=True)
    assert formatter.text(ext, decoder.decode(0x110, b"\x11", True)).startswith(
        "(4.000000) vcan0 00000110 [1] EXT 11  ? unknown_id (extended frame, not a contract "
        "frame)")
