"""Frame selection: candump's id:mask and id~mask semantics, message names, signal regexes."""

from __future__ import annotations

import pytest

from fwid.diagnostics.filters import CAN_INV_FILTER, FilterError, IdFilter, Selection, parse_filter


def test_id_mask_passes_when_masked_bits_equal() -> None:
    f = parse_filter("110:7F0")
    assert f == IdFilter(0x110, 0x7F0, False)
    assert [i for i in range(0x100, 0x130) if f.matches(i)] == list(range(0x110, 0x120))


def test_inverse_filter_passes_the_others() -> None:
    f = parse_filter("200~7FF")
    assert f.inverted
    assert not f.matches(0x200)
    assert f.matches(0x201) and f.matches(0x100)


def test_exact_and_match_all() -> None:
    assert parse_filter("0:0").matches(0x7FF)
    exact = parse_filter("123:7FF")
    assert exact.matches(0x123) and not exact.matches(0x124)
    # candump does not compare the frame format: the mask has no EFF bit
    assert exact.matches(0x123, is_extended=True)


def test_extended_identifier_filter() -> None:
    f = parse_filter("18DAF110:1FFFFFFF")
    assert f.matches(0x18DAF110, is_extended=True)
    assert not f.matches(0x110)


def test_kernel_entries_carry_the_inverse_flag() -> None:
    assert parse_filter("100~700").kernel() == {"can_id": 0x100 | CAN_INV_FILTER,
                                                 "can_mask": 0x700}
    assert parse_filter("100:700").kernel() == {"can_id": 0x100, "can_mask": 0x700}


@pytest.mark.parametrize("text", ["", "110", "110:", "xyz:7FF", "110-7FF", "110:7FF:1",
                                  "123456789:7FF"])
def test_bad_filters_are_rejected_with_a_clear_message(text: str) -> None:
    with pytest.raises(FilterError, match="bad filter"):
        parse_filter(text)


def test_filters_are_ored(decoder) -> None:
    selection = Selection(decoder, ["110:7FF", "200:7FF"])
    assert [i for i in (0x100, 0x110, 0x200, 0x210) if selection.passes_id(i)] == [0x110, 0x200]


def test_no_filter_passes_everything(decoder) -> None:
    selection = Selection(decoder)
    assert selection.passes_id(0x7FF) and selection.passes_id(0x1234567, True)
    assert selection.kernel_filters() is None


def test_message_names_select_their_ids(decoder) -> None:
    selection = Selection(decoder, messages=["IMU", "ctrl_status"])
    assert [i for i in (0x140, 0x200, 0x210) if selection.passes_id(i)] == [0x140, 0x200]
    assert selection.kernel_filters() == [
        {"can_id": 0x140, "can_mask": 0x7FF, "extended": False},
        {"can_id": 0x200, "can_mask": 0x7FF, "extended": False}]


def test_unknown_message_is_an_error(decoder) -> None:
    with pytest.raises(FilterError, match="unknown message 'NOPE'"):
        Selection(decoder, messages=["NOPE"])


def test_signal_regex_selects_signals_and_drops_other_frames(decoder) -> None:
    selection = Selection(decoder, signals=["^wheel_speed_f", "YAW_RATE$"])
    assert selection.shown_signals("WHEEL_SPEEDS") == ("WHEEL_SPEED_FL", "WHEEL_SPEED_FR")
    assert selection.shown_signals("IMU") == ("YAW_RATE",)
    assert selection.shown_signals("DRIVER") == ()
    assert selection.passes_id(0x110) and selection.passes_id(0x140)
    assert not selection.passes_id(0x160) and not selection.passes_id(0x7FF)
    assert sorted(f["can_id"] for f in selection.kernel_filters()) == [0x110, 0x140]


def test_bad_or_unmatched_signal_regex_is_an_error(decoder) -> None:
    with pytest.raises(FilterError, match="bad signal regular expression"):
        Selection(decoder, signals=["(unclosed"])
    with pytest.raises(FilterError, match="no signal"):
        Selection(decoder, signals=["NO_SUCH_SIGNAL"])
