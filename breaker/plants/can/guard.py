"""Who may move the valves: the valve node's guard on its command frames.

CAN frames carry no sender, so the valve node trusts a command only through what the frame
proves (the DBC's ``ValveEnableRequest`` and ``ValveCommand``):

1. The enable handshake: while operational the node opens one session, on a
   ``ValveEnableRequest`` with a good CRC from the controller's node id (the DBC's ``Controller``
   ``NodeId``). Another request with a different session while one is open (a second
   controller, or an old handshake replayed) is refused and latches the safe state.
2. Commands before the handshake, or while not operational, are refused (the valves stay
   neutral).
3. The command's CRC is keyed by the session (:func:`~breaker.plants.can.crc.frame_crc`): a
   frame of another session fails it and latches the safe state.
4. Its alive counter must be the low bits of the newest SYNC: an older frame (replayed, or too
   late) is refused and counted, and the command watchdog then sees no fresh command.
5. A second enabling command within one SYNC cycle means a second sender: the safe state. A
   disabling command (valves neutral) is always taken: it can only make the boom safer.

This stops stale and replayed frames, a second controller and accidental senders. It is not
cryptography: the session goes over the bus in clear, so a node that listens can forge it; that
needs a secret key and a message authentication code (AUTOSAR SecOC; CAN FD has room for one).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass

from breaker.errors import MalformedFrame
from breaker.plants.can.database import CanDatabase


@dataclass(frozen=True)
class Verdict:
    """What the guard makes of one frame.

    Attributes:
        accept: Take the command's values.
        values: The decoded values (empty when refused before decoding).
        counter: The frame's alive counter, or None.
        refused: Why it was refused (a short kind), or None.
        trip: The reason to latch the safe state, or None.
    """

    accept: bool
    values: Mapping[str, float]
    counter: int | None = None
    refused: str | None = None
    trip: str | None = None


class CommandGuard:
    """The valve node's rules for its command frames (see the module docstring).

    Args:
        database: The boom's message database (without ``ValveEnableRequest`` every command
            with a good CRC is taken, as before the handshake existed).
    """

    def __init__(self, database: CanDatabase):
        self.db = database
        self.request = database.enable_request
        self.controller_id = database.node_ids.get("Controller")
        roles = {} if self.request is None else {
            b.role: b.signal for b in database.bindings if b.message == self.request.name
        }
        self._session_sig = roles.get("session")
        self._id_sig = roles.get("controller_id")
        #: The open session, or None.
        self.session: int | None = None
        #: Frames refused, by kind.
        self.refused: Counter[str] = Counter()
        self._enabling_seen = False

    def reset(self) -> None:
        """The node booted: no session."""
        self.session = None
        self._enabling_seen = False

    def on_sync(self) -> None:
        """A new SYNC cycle."""
        self._enabling_seen = False

    def on_request(self, values: Mapping[str, float], crc_ok: bool) -> Verdict:
        """A ``ValveEnableRequest``: open the session, or refuse."""
        if not crc_ok:
            self.refused["request_crc"] += 1
            return Verdict(False, values, refused="request_crc")
        session = int(values[str(self._session_sig)])
        sender = int(values[str(self._id_sig)])
        if sender != self.controller_id:
            self.refused["foreign_controller_id"] += 1
            return Verdict(False, values, refused="foreign_controller_id",
                           trip=f"enable request from node id {sender}, not the controller's {self.controller_id}")
        if self.session is not None and session != self.session:
            self.refused["second_session"] += 1
            return Verdict(False, values, refused="second_session",
                           trip=f"enable request for session {session} while session {self.session} is open")
        self.session = session
        return Verdict(True, values)

    def on_command(self, data: bytes | bytearray, newest_sync_low: int) -> Verdict:
        """A ``ValveCommand`` frame (already known well formed): take it, refuse it, or trip."""
        m = self.db.command
        if self.request is not None and self.session is None:
            self.refused["no_session"] += 1
            return Verdict(False, {}, refused="no_session")
        try:
            d = self.db.decode(m.frame_id, data, key=self.session)
        except MalformedFrame:
            self.refused["malformed"] += 1
            return Verdict(False, {}, refused="malformed")
        if not d.crc_ok:
            self.refused["crc"] += 1
            return Verdict(False, d.values, d.counter, refused="crc",
                           trip=f"{m.name}: bad CRC (a corrupted frame or another session's)")
        if d.counter != newest_sync_low:
            self.refused["stale_counter"] += 1
            return Verdict(False, d.values, d.counter, refused="stale_counter")
        enabling = d.values[str(self.db.enable_signal)] == 1
        if enabling and self._enabling_seen:
            self.refused["second_sender"] += 1
            return Verdict(False, d.values, d.counter, refused="second_sender",
                           trip=f"two enabling {m.name} frames in one SYNC cycle: a second sender")
        self._enabling_seen = self._enabling_seen or enabling
        return Verdict(True, d.values, d.counter)
