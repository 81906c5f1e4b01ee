"""The DBC file itself: strict parsing, a second parser, cycle times, units, bus load, and the
enumerations and field widths the code takes from it."""

from __future__ import annotations

import math
from dataclasses import replace

import canmatrix.formats
import cantools
import pytest

from fwid.dbc import DBC_PATH, enums
from fwid.dbc.busload import Bitrates, bus_load, fd_frame_bits, frame_time, worst_case_frame_bits
from fwid.dbc.codegen import ENUMS, ENUMS_PATH, generate
from fwid.dbc.contract import COUNTER_MODULO, Contract
from fwid.dbc.units import si_factor

CONTRACT = Contract()
BITRATE = 500_000
DATA_BITRATE = 2_000_000


def test_loads_strict_with_cantools():
    database = cantools.database.load_file(str(DBC_PATH), strict=True)
    assert database.dbc.attributes["Baudrate"].value == BITRATE
    assert database.dbc.attributes["BaudrateCANFD"].value == DATA_BITRATE
    for message in database.messages:
        assert (message.length, message.is_fd) in ((8, False), (20, True)), message.name
        assert not message.is_extended_frame
        assert message.frame_id <= 0x7FF


def test_canmatrix_sees_the_same_messages_and_signals():
    matrix = canmatrix.formats.loadp_flat(str(DBC_PATH))
    theirs = {frame.name: (frame.arbitration_id.id, frame.size,
                           {s.name: (s.start_bit, s.size, s.is_signed, float(s.factor))
                            for s in frame.signals})
              for frame in matrix.frames}
    database = cantools.database.load_file(str(DBC_PATH))
    ours = {m.name: (m.frame_id, m.length,
                     {s.name: (s.start, s.length, s.is_signed, float(s.scale)) for s in m.signals})
            for m in database.messages}
    assert theirs == ours
    cycle_times = {frame.name: int(frame.attributes["GenMsgCycleTime"]) for frame in matrix.frames}
    assert cycle_times == {m.name: m.cycle_time for m in database.messages}


def test_every_message_has_cycle_time_comment_and_e2e():
    for spec in CONTRACT.messages.values():
        assert spec.cycle_time > 0, spec.name
        assert spec.comment, spec.name
        assert spec.data_id > 0, spec.name
    data_ids = [spec.data_id for spec in CONTRACT.messages.values()]
    assert len(set(data_ids)) == len(data_ids)


DIMENSIONLESS = {"LTR_PREDICTED", "TRUE_LTR", "TRUE_MU", "SOLVER_ITERATIONS", "OVERRUN_COUNT",
                 "OVERRUN_TOTAL", "CONES_STRUCK", "TORQUE_CLIPPED_COUNT", "RATE_LIMITED_COUNT",
                 "CMD_TIMEOUT_COUNT", "AUTH_FAIL_COUNT", "LOCKOUT_COUNT", "BAD_MAC_COUNT",
                 "STALE_FRESHNESS_COUNT", "COUNTER_JUMP_COUNT"}


def test_every_physical_signal_has_a_unit_and_a_range():
    database = cantools.database.load_file(str(DBC_PATH))
    for spec in CONTRACT.messages.values():
        message = database.get_message_by_name(spec.name)
        for signal in spec.data_signals:
            flag_or_enum = message.get_signal_by_name(signal.name).length == 1 or signal.choices
            assert signal.unit or flag_or_enum or signal.name in DIMENSIONLESS, signal.name
            assert signal.minimum < signal.maximum


def test_enumerations_have_value_tables():
    for name in ("CMD_STATE", "CTRL_MODE", "SYSTEM_STATE", "SOLVER_STATUS", "MANOEUVRE_PHASE"):
        found = [s for m in CONTRACT.messages.values() for s in m.signals if s.name == name]
        assert found and found[0].choices, name


def test_worst_case_frame_length_matches_canbusload():
    # can-utils canbusload: a standard 8-byte frame is 135 bits worst case; 0 bytes is 55.
    assert worst_case_frame_bits(8) == 135
    assert worst_case_frame_bits(0) == 55


def test_bus_load_within_budget():
    production = [m for m in CONTRACT.messages.values() if m.sender != "TEST_RIG"]
    everything = list(CONTRACT.messages.values())
    rates = Bitrates(BITRATE, DATA_BITRATE)
    production_load = bus_load(production, rates)
    total_load = bus_load(everything, rates)
    print(f"bus load at 500 kbit/s nominal, 2 Mbit/s data: production {production_load:.1%}, "
          f"with rig {total_load:.1%}")
    assert production_load <= 0.30
    assert total_load <= 0.40


def test_fd_frame_bits_match_the_linux_kernel_count():
    # include/linux/can/length.h, can_frame_bits(is_fd, bitstuffing, intermission, len) for
    # an 11-bit FD frame: can_bitstuffing_len(22 + 8n) + 28 (CRC17, n <= 16) or 33 (CRC21)
    # + 9 (ACK, EOF) + 3 (intermission); e.g. 20 bytes: 182 + 45 + 33 + 12 = 272 bits.
    assert sum(fd_frame_bits(20)) == pytest.approx(272)
    assert sum(fd_frame_bits(16)) == pytest.approx(150 + 37 + 28 + 12)
    assert sum(fd_frame_bits(64)) == pytest.approx(534 + 133 + 33 + 12)
    nominal, _ = fd_frame_bits(20)
    assert nominal == pytest.approx(17 + 45 * 17 / 182 + 12)   # arbitration, its stuff, tail


def test_a_secured_fd_frame_costs_less_bus_time_than_a_classic_8_byte_frame():
    rates = Bitrates(BITRATE, DATA_BITRATE)
    secured, classic = CONTRACT.messages["IMU"], CONTRACT.messages["CTRL_STATUS"]
    # 33.2 bits at 2 us + 238.8 bits at 0.5 us = 185.8 us against 135 bits at 2 us = 270 us
    assert frame_time(secured, rates) == pytest.approx(185.8e-6, abs=0.1e-6)
    assert frame_time(classic, rates) == pytest.approx(270e-6)


def test_the_generated_enums_match_the_value_tables():
    """dbc/enums.py is what `python -m fwid.dbc.codegen` writes from the DBC (run it after
    changing a value table)."""
    assert ENUMS_PATH.read_text(encoding="utf-8") == generate()
    for name, (message, signal) in ENUMS.items():
        choices = CONTRACT.messages[message].signal(signal).choices
        assert {m.value: m.name for m in getattr(enums, name)} == choices, name


def test_counter_widths_come_from_the_signal_definitions():
    assert CONTRACT.messages["CTRL_STATUS"].signal("OVERRUN_COUNT").modulo == 16
    assert CONTRACT.messages["CTRL_DIAG"].signal("OVERRUN_TOTAL").modulo == 1024
    for spec in CONTRACT.messages.values():
        assert spec.signal("ALIVE_COUNTER").modulo == COUNTER_MODULO, spec.name


def test_units_convert_to_si():
    assert si_factor("deg") == si_factor("deg/s") == pytest.approx(math.pi / 180)
    assert si_factor("mm") == 1e-3 and si_factor("ms") == 1e-3 and si_factor("%") == 1e-2
    assert si_factor("km/h") == pytest.approx(1 / 3.6)
    for unit in ("m/s", "Nm", "rad/s", "m/s^2", "m", "", None):
        assert si_factor(unit) == 1.0, unit
    used = {s.unit for m in CONTRACT.messages.values() for s in m.signals}
    assert used <= {"", "Nm", "rad/s", "mm", "deg/s", "m/s^2", "deg", "%", "km/h", "ms", "m/s",
                    "m"}, used   # a new unit needs its factor in dbc/units.py


def test_worst_case_frame_bits_for_every_length():
    # can-utils canframelen.c, CFL_WORSTCASE for 11-bit frames: 55, 65, ... 135 bits.
    assert [worst_case_frame_bits(n) for n in range(9)] == [55 + 10 * n for n in range(9)]


def test_bus_load_sums_bits_per_second_of_the_periodic_messages():
    spec = CONTRACT.messages["CTRL_STATUS"]
    fast, slow = replace(spec, cycle_time=0.01), replace(spec, cycle_time=0.5)
    event = replace(spec, cycle_time=0.0)                  # not periodic: not counted
    assert bus_load([fast, slow, event], BITRATE) == pytest.approx(
        (135 / 0.01 + 135 / 0.5) / BITRATE, rel=1e-12)
