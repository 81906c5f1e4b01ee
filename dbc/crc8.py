"""CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF), as AUTOSAR E2E profile 1 uses it."""

from __future__ import annotations


def _table() -> tuple[int, ...]:
    entries = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) if crc & 0x80 else (crc << 1)
        entries.append(crc & 0xFF)
    return tuple(entries)


CRC8_TABLE = _table()   # shared with fast decoders (diagnostics)


def crc8_sae_j1850(data: bytes | bytearray) -> int:
    """CRC of ``data``; the catalogue check value of b"123456789" is 0x4B."""
    crc = 0xFF
    for byte in data:
        crc = CRC8_TABLE[crc ^ byte]
    return crc ^ 0xFF


def e2e_crc(data_id: int, payload: bytes | bytearray) -> int:
    """CRC over the 16-bit data ID (low byte first) and PDU bytes 1..7 (byte 0 is the CRC; a
    secured message's freshness value and MAC after byte 7 are not part of the E2E PDU)."""
    return crc8_sae_j1850(bytes((data_id & 0xFF, data_id >> 8)) + bytes(payload[1:8]))
