"""The DBC file itself: strict parsing, a second parser, cycle times, units, bus load."""

from __future__ import annotations

import canmatrix.formats
import cantools

from fwid.dbc import DBC_PATH
from fwid.dbc.busload import bus_load, worst_case_frame_bits
from fwid.dbc.contract import Contract

CONTRACT = Contract()
BITRATE = 500_000


def test_loads_strict_with_cantools():
    database = cantools.database.load_file(str(DBC_PATH), strict=True)
    assert database.dbc.attributes["Baudrate"].value == BITRATE
    for message in database.messages:
        assert message.length == 8 and not message.is_extended_frame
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
                 "OVERRUN_TOTAL", "CONES_STRUCK"}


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
    production_load = bus_load(production, BITRATE)
    total_load = bus_load(everything, BITRATE)
    print(f"bus load at 500 kbit/s: production {production_load:.1%}, with rig {total_load:.1%}")
    assert production_load <= 0.30
    assert total_load <= 0.40
