"""SocketCAN error frames: the class bits of the identifier (linux/can/error.h)."""

from __future__ import annotations

ERROR_CLASSES = {
    0x001: "tx_timeout",
    0x002: "lost_arbitration",
    0x004: "controller",      # details in data[1]
    0x008: "protocol",        # details in data[2], data[3]
    0x010: "transceiver",
    0x020: "no_ack",
    0x040: "bus_off",
    0x080: "bus_error",
    0x100: "restarted",
}

CONTROLLER_DETAILS = {
    0x01: "rx_overflow",
    0x02: "tx_overflow",
    0x04: "rx_warning",
    0x08: "tx_warning",
    0x10: "rx_passive",
    0x20: "tx_passive",
    0x40: "active",
}


def error_classes(arbitration_id: int) -> tuple[str, ...]:
    """Names of the error classes set in an error frame's identifier."""
    return tuple(name for bit, name in ERROR_CLASSES.items() if arbitration_id & bit)


def controller_details(data: bytes | bytearray) -> tuple[str, ...]:
    if len(data) < 2:
        return ()
    return tuple(name for bit, name in CONTROLLER_DETAILS.items() if data[1] & bit)
