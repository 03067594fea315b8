"""A boom's CAN message database: the DBC file beside its URDF, bound to its joints and actuators.

The DBC is read and frames are encoded and decoded by cantools. A string signal attribute
``BreakerRole`` binds each signal to what it carries:

=========================  ==========================================================
``q:<joint>``              joint angle (rad) of a URDF joint
``p1:<actuator>``          port A (piston side) pressure (Pa)
``p2:<actuator>``          port B (rod side) pressure (Pa)
``spool:<actuator>``       spool set-point, fraction of travel in [-1, 1] (controller)
``enable`` / ``hammer``    valve enable and hammer on bits (controller)
``extra:<key>``            any further value, reported in ``SensorSample.extra[key]``
``valve_enabled``,         valve node state bits
``hammer_actual``,
``valve_fault``
``error_code``             the valve node's latched error code (0 = healthy)
``device_status``          a sensor node's error flags (0 = healthy)
``sync_counter``           the CANopen SYNC counter (1..240)
``counter``                4-bit alive counter: low bits of the SYNC counter answered
``crc``                    CRC-8 SAE J1850 (:mod:`breaker.plants.can.crc`), one whole byte
``nmt_state``              heartbeat (CiA 301), the node's NMT state
``emcy_code``              emergency message (CiA 301) error code
``session``,               the valve enable handshake: the controller's session number (16 bit)
``controller_id``          and its node id; the valve command's CRC is then keyed by the session
``nmt_command``,           the NMT master's command specifier and the node addressed
``nmt_node``               (CiA 301, identifier 0x000; optional: without it nodes start operational)
=========================  ==========================================================

A signal value described in the DBC as ``"not available"`` (``VAL_``) marks a reading the
device does not have: it decodes to NaN, and a value not given (or NaN) is sent as it.

Messages sent by the DBC node ``Controller`` are transmitted by the driver; all others are
received. ``GenMsgCycleTime`` gives each periodic message's period; the SYNC period is the
control period.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import cantools
from cantools.database.can import Database, Message

from breaker.errors import InvalidParameter, MalformedFrame, ModelError
from breaker.model import Boom
from breaker.plants.can.crc import frame_crc
from breaker.plants.can.roles import (  # noqa: F401  (re-exported: the database's public names)
    ROLE_ATTRIBUTE,
    Binding,
    check_bindings,
    physical_range,
    plausible_range,
    raw_range,
    read_bindings,
)

log = logging.getLogger(__name__)

#: The DBC node that the driver (the controller) is.
CONTROLLER = "Controller"

#: CiA 301 NMT state of an operational node.
NMT_OPERATIONAL = 5

@dataclass(frozen=True)
class Decoded:
    """A received frame, decoded.

    Attributes:
        message: The DBC message.
        values: Physical signal values by signal name (SI units as in the DBC).
        crc_ok: Whether the CRC matches (True for messages without a CRC).
        counter: The alive counter, or None for messages without one.
    """

    message: Message
    values: Mapping[str, float]
    crc_ok: bool
    counter: int | None


class CanDatabase:
    """The boom's DBC, checked against the boom and indexed for the driver and the node.

    Args:
        db: The cantools database.
        boom: The boom whose joints and actuators the roles name.
        path: Where the DBC came from (for messages).

    Raises:
        ModelError: A role names an unknown joint or actuator, a joint or actuator has no
            signal, a CRC or counter signal has the wrong shape, or there is no SYNC.
    """

    def __init__(self, db: Database, boom: Boom, path: str | None = None):
        self.db = db
        self.boom = boom
        self.path = path
        self._by_id: dict[int, Message] = {m.frame_id: m for m in db.messages}
        self.bindings: tuple[Binding, ...] = tuple(read_bindings(db, path))
        check_bindings(db, self.bindings, boom, path)
        roles = {(b.role, b.target): b for b in self.bindings}
        self.sync: Message = self._message_with("sync_counter")
        self.command: Message = self._message_with("spool")
        self.sync_counter_signal = roles[("sync_counter", None)].signal
        #: Joint angle signal per joint, URDF joint order: (message, signal).
        self.q_signals = tuple(
            (roles[("q", j)].message, roles[("q", j)].signal) for j in boom.joint_names
        )
        self.p1_signals = tuple(
            (roles[("p1", a)].message, roles[("p1", a)].signal) for a in boom.actuator_names
        )
        self.p2_signals = tuple(
            (roles[("p2", a)].message, roles[("p2", a)].signal) for a in boom.actuator_names
        )
        self.spool_signals = tuple(roles[("spool", a)].signal for a in boom.actuator_names)
        self.enable_signal = self._signal_of(self.command, "enable")
        self.hammer_signal = self._signal_of(self.command, "hammer")
        self.extra_signals = tuple(
            (b.message, b.signal, str(b.target)) for b in self.bindings if b.role == "extra"
        )
        sync_ms = self.sync.cycle_time
        if not sync_ms:
            raise ModelError(f"message '{self.sync.name}'", sync_ms, "the SYNC needs a GenMsgCycleTime (ms)", path)
        #: The control period (s): the SYNC period.
        self.period = sync_ms / 1000.0
        tx = [m for m in db.messages if CONTROLLER in m.senders]
        rx = [m for m in db.messages if CONTROLLER not in m.senders]
        #: Messages the driver sends / receives.
        self.transmitted: tuple[Message, ...] = tuple(tx)
        self.received: tuple[Message, ...] = tuple(rx)
        self.heartbeats: tuple[Message, ...] = tuple(m for m in rx if self._has_role(m, "nmt_state"))
        self.controller_heartbeat: Message | None = next(
            (m for m in tx if self._has_role(m, "nmt_state")), None
        )
        self.controller_emcy: Message | None = next(
            (m for m in tx if self._has_role(m, "emcy_code")), None
        )
        self.emergencies: tuple[Message, ...] = tuple(m for m in rx if self._has_role(m, "emcy_code"))
        #: The NMT master's command message (CiA 301), or None (nodes then start operational).
        self.nmt: Message | None = next((m for m in tx if self._has_role(m, "nmt_command")), None)
        #: The valve enable handshake (the controller opens a session), or None (no handshake).
        self.enable_request: Message | None = next((m for m in tx if self._has_role(m, "session")), None)
        #: CANopen node id of each DBC node (attribute ``NodeId``), by node name.
        self.node_ids: dict[str, int] = {}
        for node in db.nodes:
            attr = node.dbc.attributes.get("NodeId") if node.dbc is not None else None
            if attr is not None and int(attr.value) > 0:
                self.node_ids[node.name] = int(attr.value)
        #: Periodic received messages other than heartbeats, with their period in cycles.
        self.periodic: tuple[tuple[Message, int], ...] = tuple(
            (m, max(1, round(m.cycle_time / sync_ms)))
            for m in rx
            if m.cycle_time and m not in self.heartbeats
        )
        #: Received messages that answer every SYNC (they carry the echoed SYNC counter).
        self.on_sync: tuple[Message, ...] = tuple(
            m for m, n in self.periodic if n == 1 and self._has_role(m, "counter")
        )
        self._crc_byte = {m.frame_id: self._crc_index(m) for m in db.messages}
        self._counter = {m.frame_id: self._signal_of(m, "counter") for m in db.messages}
        self._crc_sig = {m.frame_id: self._signal_of(m, "crc") for m in db.messages}
        #: Raw values meaning "not available", by (frame id, signal name).
        self.not_available: dict[tuple[int, str], int] = {
            (m.frame_id, s.name): int(raw)
            for m in db.messages
            for s in m.signals
            for raw, label in (s.choices or {}).items()
            if str(label).strip().lower() == "not available"
        }
        self._encode_plan = {
            m.frame_id: tuple(
                (
                    s.name,
                    *physical_range(s),
                    float(self.not_available[(m.frame_id, s.name)]) * s.scale + s.offset
                    if (m.frame_id, s.name) in self.not_available
                    else 0.0 if s.is_float else float(s.offset),
                )
                for s in m.signals
            )
            for m in db.messages
        }
        self._na_signals: dict[int, list[str]] = {}
        for fid, name in self.not_available:
            self._na_signals.setdefault(fid, []).append(name)
        #: Times each signal ("Message.Signal") was saturated by :meth:`encode`.
        self.saturated: dict[str, int] = {}
        bitrate = db.dbc.attributes.get("Baudrate") if db.dbc is not None else None
        #: Bit rate (bit/s) from the DBC attribute ``Baudrate`` (250 kbit/s if unset).
        self.bitrate = int(bitrate.value) if bitrate is not None else 250_000

    # ------------------------------------------------------------ construction
    @classmethod
    def from_file(cls, path: str | Path, boom: Boom) -> CanDatabase:
        """Load a DBC file for a boom.

        Raises:
            ModelError: The file is missing, not a valid DBC, or does not fit the boom.
        """
        try:
            db = cantools.database.load_file(str(path), database_format="dbc")
        except FileNotFoundError as err:
            raise ModelError("DBC file", str(path), "no such file") from err
        except Exception as err:  # cantools raises its own ParseError / Error / ValueError
            raise ModelError("DBC file", str(path), f"cantools cannot read it: {err}") from err
        if not isinstance(db, Database):
            raise ModelError("DBC file", str(path), "is not a CAN database")
        return cls(db, boom, str(path))

    @classmethod
    def for_boom(cls, boom: Boom) -> CanDatabase:
        """The DBC the boom's URDF names in ``<breaker:can dbc="..."/>`` (relative to the URDF).

        Raises:
            ModelError: The URDF has no such element, or the DBC is invalid.
        """
        return cls.from_file(dbc_path(boom), boom)

    # ------------------------------------------------------------ checks
    def _role(self, m: Message, signal: str) -> str | None:
        for b in self.bindings:
            if b.message == m.name and b.signal == signal:
                return b.role
        return None

    def _has_role(self, m: Message, role: str) -> bool:
        return any(b.message == m.name and b.role == role for b in self.bindings)

    def _signal_of(self, m: Message, role: str) -> str | None:
        for b in self.bindings:
            if b.message == m.name and b.role == role:
                return b.signal
        return None

    def _message_with(self, role: str) -> Message:
        for b in self.bindings:
            if b.role == role:
                return self.db.get_message_by_name(b.message)
        raise ModelError("DBC", role, f"no message has a signal with this {ROLE_ATTRIBUTE}", self.path)

    def _crc_index(self, m: Message) -> int | None:
        name = self._signal_of(m, "crc")
        return None if name is None else m.get_signal_by_name(name).start // 8

    # ------------------------------------------------------------ lookup
    def message(self, name_or_id: str | int) -> Message:
        """A message by name or frame identifier.

        Raises:
            UnknownName: No such message.
        """
        from breaker.errors import UnknownName

        try:
            if isinstance(name_or_id, int):
                return self._by_id[name_or_id]
            return self.db.get_message_by_name(name_or_id)
        except KeyError as err:
            raise UnknownName("CAN message", str(name_or_id), [m.name for m in self.db.messages]) from err

    def signal_role(self, message: str, signal: str) -> Binding | None:
        """The binding of one signal, if it has a role."""
        for b in self.bindings:
            if b.message == message and b.signal == signal:
                return b
        return None

    def has_counter(self, m: Message) -> bool:
        """Whether a message carries an alive counter."""
        return self._counter[m.frame_id] is not None

    # ------------------------------------------------------------ encode / decode
    def encode(
        self,
        m: Message,
        values: Mapping[str, float],
        counter: int | None = None,
        saturate: bool = False,
        key: int | None = None,
    ) -> bytes:
        """Encode a frame; fills in the alive counter and the CRC where the message has them.

        A value the signal's bits cannot represent is refused (it would otherwise go out as
        the nearest end of the range, a wrong reading nobody sees); with ``saturate`` it is
        clipped as a sensor saturates, counted in :attr:`saturated` and logged once per signal.
        Values inside the representable range but outside the DBC's plausible minimum/maximum
        are sent as they are (implausible readings must reach the watchdog); signals not given
        are sent as 0 (raw) where 0 is representable.

        Args:
            m: The message.
            values: Physical values by signal name.
            counter: The alive counter (0..15), for messages with one.
            saturate: Clip unrepresentable values instead of refusing them.
            key: The session keying the CRC (:func:`~breaker.plants.can.crc.frame_crc`).

        Raises:
            InvalidParameter: A value is outside what its signal can represent (and not
                ``saturate``).
        """
        full: dict[str, Any] = {}
        for name, lo, hi, default in self._encode_plan[m.frame_id]:
            v = values.get(name)
            if v is None or not math.isfinite(v := float(v)):
                full[name] = default
            elif v < lo or v > hi:
                if not saturate:
                    raise InvalidParameter(f"{m.name}.{name}", v, f"a value the signal can represent, [{lo:.6g}, {hi:.6g}]")
                where = f"{m.name}.{name}"
                if where not in self.saturated:
                    log.warning("CAN signal %s saturated: %.6g outside [%.6g, %.6g]", where, v, lo, hi)
                self.saturated[where] = self.saturated.get(where, 0) + 1
                full[name] = lo if v < lo else hi
            else:
                full[name] = v
        cname = self._counter[m.frame_id]
        if cname is not None:
            full[cname] = int(counter or 0) & 0x0F
        crc_name = self._crc_sig[m.frame_id]
        if crc_name is not None:
            full[crc_name] = 0
        data = bytearray(m.encode(full, scaling=True, padding=False, strict=False))
        idx = self._crc_byte[m.frame_id]
        if idx is not None:
            data[idx] = frame_crc(m.frame_id, data, idx, key)
        return bytes(data)

    def decode(
        self, frame_id: int, data: bytes | bytearray, is_extended: bool = False, key: int | None = None
    ) -> Decoded:
        """Decode a received frame (``key``: the session keying its CRC, if any).

        Raises:
            MalformedFrame: Unknown identifier, wrong length, or undecodable content.
        """
        m = None if is_extended else self._by_id.get(frame_id)
        if m is None:
            raise MalformedFrame("unknown_id", f"unknown identifier 0x{frame_id:X}")
        if len(data) != m.length:
            raise MalformedFrame("length", f"{m.name}: {len(data)} bytes, expected {m.length}")
        try:
            values = cast(dict[str, float], m.decode(bytes(data), decode_choices=False, scaling=True))
        except Exception as err:  # cantools DecodeError and friends
            raise MalformedFrame("decode", f"{m.name}: {err}") from err
        idx = self._crc_byte[frame_id]
        crc_ok = True
        if idx is not None:
            crc_ok = data[idx] == frame_crc(frame_id, data, idx, key)
        for sig_name in self._na_signals.get(frame_id, ()):
            s = m.get_signal_by_name(sig_name)
            if round((values[sig_name] - s.offset) / s.scale) == self.not_available[(frame_id, sig_name)]:
                values[sig_name] = math.nan
        cname = self._counter[frame_id]
        counter = None if cname is None else int(values[cname])
        return Decoded(m, values, crc_ok, counter)


def dbc_path(boom: Boom) -> Path:
    """The DBC file named by the boom's ``<breaker:can dbc="..."/>``, relative to its URDF.

    Raises:
        ModelError: The URDF has no ``<breaker:can>`` element with a ``dbc`` attribute.
    """
    elements = boom.description.extension.get("can", ())
    if not elements or "dbc" not in elements[0]:
        raise ModelError(
            "<breaker:can>", None, "the URDF names no CAN database; add <breaker:can dbc=\"FILE.dbc\"/>",
            boom.description.path,
        )
    name = Path(elements[0]["dbc"])
    if name.is_absolute() or boom.description.path is None:
        return name
    return Path(boom.description.path).resolve().parent / name
