"""CRC-8 SAE J1850, the checksum of the boom's safety-relevant CAN frames.

Polynomial 0x1D, initial value 0xFF, final XOR 0xFF (the AUTOSAR ``Crc_CalculateCRC8``
variant, "CRC-8/SAE-J1850" in the Williams/Rocksoft catalogue; check value of ``b"123456789"``
is 0x4B). Each frame's CRC covers its 11-bit identifier (two bytes, little endian) and every
data byte except the CRC byte itself, so a frame delivered under the wrong identifier fails too.
"""

from __future__ import annotations

POLY = 0x1D
INIT = 0xFF
XOR_OUT = 0xFF


def _table() -> tuple[int, ...]:
    out = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        out.append(crc)
    return tuple(out)


_TABLE = _table()


def crc8(data: bytes | bytearray, init: int = INIT) -> int:
    """CRC-8 SAE J1850 of ``data``.

    Args:
        data: The bytes to protect.
        init: The start value (0xFF for a fresh computation).

    Returns:
        The checksum, 0..255.
    """
    crc = init
    for b in data:
        crc = _TABLE[crc ^ b]
    return crc ^ XOR_OUT


def frame_crc(frame_id: int, data: bytes | bytearray, crc_byte: int, key: int | None = None) -> int:
    """The CRC of a frame: identifier (2 bytes LE) then every data byte but ``crc_byte``.

    Args:
        frame_id: The 11-bit CAN identifier.
        data: The frame's data bytes.
        crc_byte: Index of the byte that carries the CRC.
        key: A session number (16 bit) that precedes everything (2 bytes LE): the valve
            command's CRC is keyed by the session the controller opened, so a frame of another
            session (an earlier controller, a recording replayed) fails it.
    """
    crc = INIT
    if key is not None:
        crc = _TABLE[crc ^ (key & 0xFF)]
        crc = _TABLE[crc ^ ((key >> 8) & 0xFF)]
    crc = _TABLE[crc ^ (frame_id & 0xFF)]
    crc = _TABLE[crc ^ ((frame_id >> 8) & 0xFF)]
    for i, b in enumerate(data):
        if i != crc_byte:
            crc = _TABLE[crc ^ b]
    return crc ^ XOR_OUT
