"""Worst-case bus load from the DBC, counted as can-utils' canbusload and the Linux kernel's
``include/linux/can/length.h`` count a frame (worst-case bit stuffing).

A classic frame is all at the nominal bit rate. A CAN FD frame with bit-rate switch spends its
arbitration phase (SOF, 11-bit ID, RRS, IDE, FDF, res, BRS: 17 bits plus their stuff bits) and
its tail (ACK slot and delimiter, EOF, intermission: 12 bits) at the nominal rate, and the rest
(ESI, DLC, data, the stuff-bit count, the fixed stuff bits and the CRC-17/21 with its
delimiter) at the data rate. Dynamic stuffing: one bit per 4 bits of SOF..data (the kernel's
``can_bitstuffing_len``), shared between the phases by their bit counts.
"""

from __future__ import annotations

from dataclasses import dataclass

from fwid.dbc.contract import MessageSpec

FD_ARBITRATION_BITS = 17      # SOF 1, ID 11, RRS 1, IDE 1, FDF 1, res 1, BRS 1
FD_CONTROL_BITS = 5           # ESI 1, DLC 4 (data phase)
FD_TAIL_BITS = 12             # ACK slot 1, ACK delimiter 1, EOF 7, intermission 3


@dataclass(frozen=True)
class Bitrates:
    nominal: int = 500_000     # bit/s: arbitration (and every classic frame)
    data: int = 2_000_000      # bit/s: the data phase of a CAN FD frame with BRS


def worst_case_frame_bits(data_length: int) -> int:
    """Bits of a classic 11-bit frame with worst-case stuffing (canbusload's -e):
    47 fixed bits plus the data, plus one stuff bit per 4 bits of the 34 + 8n stuffable bits."""
    return 47 + 8 * data_length + (34 + 8 * data_length - 1) // 4


def fd_crc_field_bits(data_length: int) -> int:
    """Stuff-bit count (4), fixed stuff bits, CRC and CRC delimiter: 28 bits with CRC-17 (up
    to 16 bytes), 33 with CRC-21 (the kernel's CANFD_FRAME_CRC17/CRC21_FIELD_BITS)."""
    return 28 if data_length <= 16 else 33


def fd_frame_bits(data_length: int) -> tuple[float, float]:
    """(nominal-rate bits, data-rate bits) of an 11-bit CAN FD frame with BRS, worst case."""
    stuffable = FD_ARBITRATION_BITS + FD_CONTROL_BITS + 8 * data_length
    stuff = (stuffable - 1) // 4
    nominal_stuff = stuff * FD_ARBITRATION_BITS / stuffable
    nominal = FD_ARBITRATION_BITS + nominal_stuff + FD_TAIL_BITS
    data = (FD_CONTROL_BITS + 8 * data_length + stuff - nominal_stuff
            + fd_crc_field_bits(data_length))
    return nominal, data


def frame_time(spec: MessageSpec, rates: Bitrates) -> float:
    """Seconds one frame of ``spec`` occupies the bus, worst case."""
    if spec.is_fd:
        nominal, data = fd_frame_bits(spec.length)
        return nominal / rates.nominal + data / rates.data
    return worst_case_frame_bits(spec.length) / rates.nominal


def bus_load(messages: tuple[MessageSpec, ...] | list[MessageSpec],
             rates: Bitrates | int = Bitrates()) -> float:
    """Fraction of the bus time that the periodic ``messages`` occupy (an int: a classic bus
    at that bit rate)."""
    if isinstance(rates, int):
        rates = Bitrates(rates, rates)
    return sum(frame_time(m, rates) / m.cycle_time for m in messages if m.cycle_time > 0)
