"""Worst-case bus load from the DBC, counted as can-utils' canbusload counts a frame."""

from __future__ import annotations

from fwid.dbc.contract import MessageSpec


def worst_case_frame_bits(data_length: int) -> int:
    """Bits of a classic 11-bit frame with worst-case stuffing (canbusload's -e):
    47 fixed bits plus the data, plus one stuff bit per 4 bits of the 34 + 8n stuffable bits."""
    return 47 + 8 * data_length + (34 + 8 * data_length - 1) // 4


def bus_load(messages: tuple[MessageSpec, ...] | list[MessageSpec], bitrate: int) -> float:
    """Fraction of ``bitrate`` that the periodic ``messages`` occupy."""
    bits_per_second = sum(
        worst_case_frame_bits(m.length) / m.cycle_time for m in messages if m.cycle_time > 0
    )
    return bits_per_second / bitrate
