"""Worst-case CAN bus load of a message layout, with bit stuffing.

A classical CAN data frame with ``n`` data bytes has, on the wire, at most (Davis, Burns, Bril
and Lukkien 2007, "Controller Area Network (CAN) schedulability analysis: refuted, revisited
and revised", Eq. 2)::

    C = g + 8 n + 13 + floor((g + 8 n - 1) / 4)   bits

with ``g = 34`` for 11-bit identifiers and ``g = 54`` for 29-bit identifiers: ``g + 8 n`` bits
are exposed to stuffing (SOF to the end of the CRC), 13 are not (CRC delimiter, ACK, EOF,
intermission), and stuffing adds at most one bit per four after the first.
"""

from __future__ import annotations

from dataclasses import dataclass

from breaker.errors import InvalidParameter
from breaker.plants.can.database import CanDatabase


def frame_bits(data_bytes: int, extended: bool = False) -> int:
    """Worst-case length of one data frame on the wire (bits), stuff bits and intermission included.

    Args:
        data_bytes: Data length, 0..8 bytes.
        extended: 29-bit identifier.

    Raises:
        InvalidParameter: ``data_bytes`` outside 0..8.
    """
    if not 0 <= data_bytes <= 8:
        raise InvalidParameter("data_bytes", data_bytes, "0..8 (classical CAN)")
    g = 54 if extended else 34
    return g + 8 * data_bytes + 13 + (g + 8 * data_bytes - 1) // 4


@dataclass(frozen=True)
class MessageLoad:
    """One message's share of the bus.

    Attributes:
        name: Message name.
        frame_id: CAN identifier.
        data_bytes: Data length (bytes).
        period_s: Transmission period (s).
        bits: Worst-case frame length (bits).
        load: Fraction of the bit rate it takes.
    """

    name: str
    frame_id: int
    data_bytes: int
    period_s: float
    bits: int
    load: float


@dataclass(frozen=True)
class BusLoad:
    """Worst-case load of a layout.

    Attributes:
        bitrate: Bit rate (bit/s).
        messages: Periodic messages, by identifier.
        event_messages: Event-driven messages (emergencies), not included in ``total``.
        total: Sum of the periodic loads (fraction of the bit rate).
    """

    bitrate: int
    messages: tuple[MessageLoad, ...]
    event_messages: tuple[str, ...]
    total: float

    @property
    def bits_per_second(self) -> float:
        """Worst-case bit rate used by the periodic messages (bit/s)."""
        return self.total * self.bitrate


def bus_load(database: CanDatabase, bitrate: int | None = None) -> BusLoad:
    """Worst-case load of every periodic message in the database (``GenMsgCycleTime``).

    Args:
        database: The boom's database.
        bitrate: Bit rate (bit/s); the DBC's ``Baudrate`` when None.

    Raises:
        InvalidParameter: A non-positive bit rate.
    """
    rate = database.bitrate if bitrate is None else int(bitrate)
    if rate <= 0:
        raise InvalidParameter("bitrate", rate, "a positive bit rate (bit/s)")
    rows = []
    events = []
    for m in sorted(database.db.messages, key=lambda m: m.frame_id):
        if not m.cycle_time:
            events.append(m.name)
            continue
        period = m.cycle_time / 1000.0
        bits = frame_bits(m.length, m.is_extended_frame)
        rows.append(MessageLoad(m.name, m.frame_id, m.length, period, bits, bits / period / rate))
    return BusLoad(rate, tuple(rows), tuple(events), sum(r.load for r in rows))


def format_bus_load(load: BusLoad) -> str:
    """A table of the load, one message per line, then the total."""
    lines = [f"{'id':>6}  {'message':<26}{'bytes':>6}{'period':>9}{'bits':>6}{'load':>8}"]
    for r in load.messages:
        lines.append(
            f"0x{r.frame_id:03X}  {r.name:<26}{r.data_bytes:>6}{r.period_s * 1e3:>7.0f}ms"
            f"{r.bits:>6}{r.load * 100:>7.2f}%"
        )
    if load.event_messages:
        lines.append(f"event-driven, not included: {', '.join(load.event_messages)}")
    lines.append(
        f"worst-case bus load (bit-stuffed): {load.total * 100:.1f} % of {load.bitrate / 1000:.0f} kbit/s "
        f"({load.bits_per_second / 1000:.1f} kbit/s)"
    )
    return "\n".join(lines)
