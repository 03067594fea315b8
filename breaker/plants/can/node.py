"""A simulated boom standing on a CAN bus: any :class:`~breaker.plants.plant.Plant` as the nodes.

:class:`VirtualBoomNode` plays every device of the boom's layout (encoders, analog input node,
valve node) over one python-can bus. On each SYNC it applies the newest valve command to the
plant, advances the plant one control period (not on the very first SYNC, which is answered with
the initial state), reads the plant and answers with every frame due on that SYNC, echoing the
SYNC counter and protected by CRC-8. Like a real valve node it has its own watchdog: a command
frame missing, repeating its alive counter or failing its CRC for more than ``stale_cycles``
SYNCs, or a lost controller heartbeat, drives the spools to neutral and the hammer off,
latches, reports the CiA 301 error code in the status frame and sends one EMCY.

Network management (CiA 301, :mod:`breaker.plants.can.nmt`), where the DBC has the NMT message:
the node boots pre-operational (boot-up heartbeat, state 0), sends process data and obeys
commands only when the controller has started it (operational); stop and pre-operational drive
the valves neutral; a reset clears a latched safe state and boots again. A node standing on a
bus that crosses processes runs on its own clock too (``sync_timeout_cycles``): a timer checks
every SYNC period that SYNC keeps coming (SYNC lost: safe state), and sends the heartbeats at
their period when no SYNC clocks them, so a controller that starts later hears the node.

The NMT state machine is python-canopen's (:class:`~breaker.plants.can.nmt.NmtStateMachine`), and so
is the valve node's EMCY producer where the DBC's EMCY is the CiA 301 frame. Where the DBC names EDS files, the devices are canopen LocalNodes (:attr:`devices`,
:mod:`breaker.plants.can.local_devices`): SDO servers whose object dictionaries set the heartbeat
periods, the heartbeat consumer time, which TPDOs go out and how often, and the resolutions.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

import can
import numpy as np
from canopen.emcy import EmcyProducer

from breaker.errors import InvalidParameter, MalformedFrame
from breaker.plants.can import nmt
from breaker.plants.can.config import CanConfig, open_bus
from breaker.plants.can.database import CanDatabase
from breaker.plants.can.guard import CommandGuard, Verdict
from breaker.plants.can.local_devices import BusNetwork, LocalDevices
from breaker.plants.can.log import TrafficLog
from breaker.plants.plant import Plant
from breaker.signals import Command, SensorSample

log = logging.getLogger(__name__)

#: CiA 301 error codes the valve node reports.
ERROR_RPDO_TIMEOUT = 0x8250
ERROR_HEARTBEAT = 0x8130
ERROR_PROTOCOL = 0x8200
ERROR_DEVICE = 0x5000
#: SYNC lost (no SYNC for ``sync_timeout_cycles`` periods): CiA 301 "communication, generic".
ERROR_SYNC_LOST = 0x8100
#: The node's own clock reports itself (a ``"clock"`` event) every this many of its ticks.
CLOCK_EVENT_TICKS = 100


class VirtualBoomNode:
    """A plant made to answer on a CAN bus exactly as the real boom's nodes do.

    Args:
        plant: The simulated boom (its control period should equal the SYNC period).
        database: The message database; the one the plant's boom names when None.
        config: Bus settings and watchdog limits (``stale_cycles``, ``heartbeat_timeout_s``).
        bus: An already open bus (not shut down by :meth:`close`); opened from ``config``
            when None.
        close_plant: Close the plant in :meth:`close`.
        sync_timeout_cycles: Run the node's own clock (a timer thread at the SYNC period): the
            safe state when this many of its ticks pass without a SYNC, and the heartbeats sent
            by time. None: clocked by SYNC alone (lock-step, in one process).
        log_path: Record the node's side of the traffic (received and sent) to this file.

    Attributes:
        offsets: Added to a signal's physical value before encoding, by ``"Message.Signal"``
            (fault injection: a sensor offset).
        frozen: Messages whose frame is repeated unchanged from now on (a stuck device).
        stuck: Signals (``"Message.Signal"``) holding the value they had when added while their
            frame, alive counter and CRC stay live (a sensor frozen behind a healthy node).
        silent: Messages no longer sent (a dead device).
        fault: The node's latched fault, or None.
        events: What the node did, in order: dicts with ``event`` (``"nmt"``, ``"safe"``,
            ``"boot"``, ``"session"``, ``"refused"``; with its own clock ``"clock"`` every
            :data:`CLOCK_EVENT_TICKS` ticks: its ticks, NMT state, valves enabled, fault), the
            SYNC count and the timer ticks since the last SYNC. ``"safe"`` says whether the
            valves were enabled when the trip disabled them (``enabled``).

    Raises:
        InvalidParameter: ``sync_timeout_cycles`` is not a positive integer.
    """

    def __init__(
        self,
        plant: Plant,
        database: CanDatabase | None = None,
        config: CanConfig | None = None,
        bus: can.BusABC | None = None,
        close_plant: bool = False,
        sync_timeout_cycles: int | None = None,
        log_path: str | None = None,
    ):
        if sync_timeout_cycles is not None and (not isinstance(sync_timeout_cycles, int) or sync_timeout_cycles < 1):
            raise InvalidParameter("sync_timeout_cycles", sync_timeout_cycles, "an integer >= 1 (SYNC periods) or None")
        self.plant = plant
        self.db = database or CanDatabase.for_boom(plant.boom)
        self.config = config or CanConfig()
        self._own_bus = bus is None
        self.bus = bus if bus is not None else open_bus(self.config, self.config.bitrate or self.db.bitrate)
        self._close_plant = close_plant
        self.offsets: dict[str, float] = {}
        self.frozen: set[str] = set()
        self.stuck: set[str] = set()
        self._stuck_values: dict[str, float] = {}
        self.silent: set[str] = set()
        self.fault: str | None = None
        self.error_code = 0
        self.syncs = 0
        self.sample: SensorSample | None = None
        self.applied = Command.neutral(len(plant.boom.actuators))
        self._lock = threading.RLock()
        self._command: Mapping[str, float] | None = None
        self._command_counter: int | None = None
        self._command_counter_since = 0
        self._command_fresh_sync = 1  # no command is due before the first SYNC's answers
        self._command_rx_sync = 1
        self._prev_low = 0
        self._hb_sync = 0
        self._hb_limit = max(1, math.ceil(self.config.heartbeat_timeout_s / self.db.period - 1e-9))
        self._frozen_data: dict[str, bytes] = {}
        self._closed = False
        self._by_name = {m.name: m for m in self.db.db.messages}
        self._tx_names = {m.name for m in self.db.transmitted}
        self._hb_controller = None if self.db.controller_heartbeat is None else self.db.controller_heartbeat.name
        self._emcy_valve = next(
            (m for m in self.db.emergencies if any(b.message == m.name and b.role == "emcy_code" for b in self.db.bindings)
             and "Valve" in m.name),
            self.db.emergencies[0] if self.db.emergencies else None,
        )
        self._status = next(
            (self._by_name[b.message] for b in self.db.bindings if b.role == "valve_fault"), None
        )
        #: The rules for command frames (session handshake, keyed CRC, fresh counter, one sender).
        self.guard = CommandGuard(self.db)
        self.nmt = nmt.NmtStateMachine(nmt.PRE_OPERATIONAL if self.db.nmt is not None else nmt.OPERATIONAL)
        self._own_ids = set(self.db.node_ids.values()) - {self.db.node_ids.get("Controller", -1)}
        self.events: list[dict[str, Any]] = []
        self.on_sample: Callable[[SensorSample], None] | None = None  #: with every sample answered (reception thread)
        self.sync_timeout_cycles = sync_timeout_cycles
        self.ticks = 0
        self._ticks_since_sync = 0
        self._last_sync_wall: float | None = None
        self.traffic = None if log_path is None else TrafficLog(log_path)
        self._stop = threading.Event()
        self._timer: threading.Thread | None = None
        #: The devices' object dictionaries and SDO servers (empty without EDS files).
        self.devices = LocalDevices(self.db, self._send_raw)
        # the valve node's EMCY from python-canopen's producer where the frame is CiA 301's
        # (8 bytes: code, error register, vendor data); a DBC with another one is encoded here
        self._emcy_producer: EmcyProducer | None = None
        if self._emcy_valve is not None and self._emcy_valve.length == 8:
            self._emcy_producer = EmcyProducer(self._emcy_valve.frame_id)
            self._emcy_producer.network = BusNetwork(self._send_raw)
        self._boot()
        self.notifier = can.Notifier(self.bus, [self._on_message], timeout=0.05)
        if sync_timeout_cycles is not None:
            self._timer = threading.Thread(target=self._clock, name="sim-node-clock", daemon=True)
            self._timer.start()

    # ------------------------------------------------------------ reception
    def _on_message(self, msg: can.Message) -> None:
        try:
            with self._lock:
                if self._closed:
                    return
                if self.traffic is not None:
                    self.traffic.on_message_received(msg)
                if self.devices.handles(msg.arbitration_id) and not msg.is_extended_id:
                    if self.nmt.state != nmt.STOPPED:  # no SDO in stopped (CiA 301)
                        self.devices.feed(msg.arbitration_id, bytes(msg.data), msg.timestamp)
                    return
                self._handle(msg)
        except Exception as err:  # a node must never die on a frame
            log.exception("virtual boom node: error handling %s", msg)
            self._trip(f"internal error: {err}", ERROR_DEVICE)

    def _handle(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return
        try:
            d = self.db.decode(msg.arbitration_id, msg.data)
        except MalformedFrame:
            return
        name = d.message.name
        if name not in self._tx_names:
            return  # another node's frame
        if self.db.nmt is not None and name == self.db.nmt.name:
            self._on_nmt(d.values)
        elif name == self.db.sync.name:
            self._on_sync(int(d.values[self.db.sync_counter_signal]))
        elif not self.nmt.operational:
            return  # a node that is not operational takes no process data
        elif self.db.enable_request is not None and name == self.db.enable_request.name:
            v = self.guard.on_request(d.values, d.crc_ok)
            self._verdict(v, name)
            if v.accept:
                self._event("session", session=self.guard.session)
        elif name == self.db.command.name:
            v = self.guard.on_command(msg.data, self._prev_low)
            self._verdict(v, name)
            if v.refused is None or v.refused == "stale_counter":
                self._command_rx_sync = self.syncs
                if v.counter != self._command_counter:
                    self._command_counter = v.counter
                    self._command_counter_since = self.syncs
            if v.accept:
                self._command = v.values
                self._command_fresh_sync = self.syncs
        elif name == self._hb_controller:
            self._hb_sync = self.syncs

    def _verdict(self, v: Verdict, name: str) -> None:
        """Log a refused frame (the first of each kind as an event) and trip where it says."""
        if v.refused is not None and self.guard.refused[v.refused] == 1:
            self._event("refused", message=name, why=v.refused)
        if v.trip is not None:
            self._trip(v.trip, ERROR_PROTOCOL)

    def _event(self, event: str, **info: Any) -> None:
        rec = {"event": event, "sync": self.syncs, "ticks_since_sync": self._ticks_since_sync, **info}
        self.events.append(rec)
        log.info("virtual boom node: %s", rec)

    def _boot(self, communication_only: bool = False) -> None:
        """Boot (at start and after an NMT reset): neutral valves, no session, the devices'
        dictionaries reset, boot-up heartbeat."""
        self.devices.reset(communication_only)
        self.fault = None
        self.error_code = 0
        self.applied = Command.neutral(len(self.plant.boom.actuators))
        self._command = None
        self._command_counter = None
        self.guard.reset()
        self._rearm()
        if self.db.nmt is not None:
            for m in self.db.heartbeats:
                self._transmit(m.name, {s.name: float(nmt.BOOT_UP) for s in m.signals})
        self._event("boot", state=nmt.state_name(self.nmt.state))

    def _rearm(self) -> None:
        """The command and heartbeat watchdogs start afresh from this SYNC."""
        self._command_fresh_sync = self.syncs + 1
        self._command_rx_sync = self.syncs + 1
        self._hb_sync = self.syncs

    def _on_nmt(self, values: Mapping[str, float]) -> None:
        roles = {b.role: b.signal for b in self.db.bindings if b.message == self.db.nmt.name}  # type: ignore[union-attr]
        target = int(values[roles["nmt_node"]])
        if target != 0 and target not in self._own_ids:
            return
        specifier = int(values[roles["nmt_command"]])
        before = self.nmt.state
        reset = self.nmt.command(specifier)
        self._event("nmt", command=nmt.COMMAND_NAMES.get(specifier, f"0x{specifier:02X}"),
                    state=nmt.state_name(self.nmt.state))
        if reset:
            self._boot(communication_only=specifier == nmt.RESET_COMMUNICATION)
        elif not self.nmt.operational:
            self.applied = Command.neutral(len(self.plant.boom.actuators))
        elif before != nmt.OPERATIONAL:
            self._rearm()
            # SYNC is due from the start on: the time spent pre-operational (being configured by
            # SDO, without SYNC) is no SYNC lost
            self._ticks_since_sync = 0

    def _trip(self, reason: str, code: int) -> None:
        with self._lock:
            if self.fault is not None:
                return
            self.fault = reason
            self.error_code = code
            log.warning("virtual boom node: safe state: %s", reason)
            enabled = bool(self.applied.enable)
            self.applied = Command.neutral(len(self.plant.boom.actuators))
            self._event("safe", reason=reason, code=f"0x{code:04X}", enabled=enabled)
            if self._emcy_producer is not None and self._emcy_valve is not None:
                if self._emcy_valve.name not in self.silent:
                    self._emcy_producer.send(code)
            elif self._emcy_valve is not None:
                code_sig = next(
                    b.signal for b in self.db.bindings if b.message == self._emcy_valve.name and b.role == "emcy_code"
                )
                self._transmit(self._emcy_valve.name, {code_sig: code})

    def _check_watchdog(self) -> None:
        limit = self.config.stale_cycles
        if self.syncs <= 1:
            return
        late = self.syncs - 1 - self._command_fresh_sync  # cycles without a fresh command
        if late > limit:
            if self.syncs - 1 - self._command_rx_sync <= limit:
                why = f"alive counter stopped at {self._command_counter}"
            else:
                why = "missing"
            self._trip(f"{self.db.command.name} {why} for {late} SYNCs (limit {limit})", ERROR_RPDO_TIMEOUT)
        hb_limit: int | None = self._hb_limit
        valve = self._status_node()
        if self.devices.has(valve):
            consumer = self.devices.consumer_time_s(valve)
            hb_limit = None if consumer is None else max(1, math.ceil(consumer / self.db.period - 1e-9))
        if self._hb_controller is not None and hb_limit is not None and self.syncs - self._hb_sync > hb_limit:
            self._trip(
                f"controller heartbeat lost for {(self.syncs - self._hb_sync) * self.db.period * 1e3:.0f} ms",
                ERROR_HEARTBEAT,
            )

    def _command_from_frame(self) -> Command:
        n = len(self.plant.boom.actuators)
        if self.fault is not None or self._command is None or not self.nmt.operational:
            return Command.neutral(n)
        v = self.devices.from_wire(self.db.command.frame_id, self._command)
        enable = v[str(self.db.enable_signal)] == 1
        spool = np.array([v[s] for s in self.db.spool_signals]) if enable else np.zeros(n)
        return Command(spool, hammer_on=enable and v[str(self.db.hammer_signal)] == 1, enable=enable)

    def _on_sync(self, counter: int) -> None:
        self.syncs += 1
        self.guard.on_sync()
        self._ticks_since_sync = 0
        self._last_sync_wall = time.monotonic()
        if self.nmt.operational:
            self._check_watchdog()
        first = self.sample is None
        if not first:
            self.applied = self._command_from_frame()
            self.plant.write(self.applied)
            self.plant.advance()
        self.sample = self.plant.read()
        if self.on_sample is not None:
            self.on_sample(self.sample)
        if self.sample.fault is not None:
            self._trip(f"plant fault: {self.sample.fault}", ERROR_DEVICE)
        self._prev_low = counter & 0x0F
        self._answer(self.sample, counter)

    def _clock(self) -> None:
        """The node's own clock: SYNC-lost watchdog and heartbeats by time (a thread)."""
        period = self.db.period
        due = time.monotonic()
        while not self._stop.is_set():
            due += period
            left = due - time.monotonic()
            if left > 0 and self._stop.wait(left):
                return
            if left < 0:  # the thread was late: no burst of ticks to catch up
                due = time.monotonic()
            with self._lock:
                if self._closed:
                    return
                self.ticks += 1
                self._ticks_since_sync += 1
                limit = self.sync_timeout_cycles or 0
                if self.nmt.operational and self.sample is not None and self._ticks_since_sync >= limit:
                    self._trip(f"SYNC lost: none for {self._ticks_since_sync} node cycles (limit {limit})",
                               ERROR_SYNC_LOST)
                self._timed_heartbeats()
                if self.ticks % CLOCK_EVENT_TICKS == 0:
                    self._event("clock", ticks=self.ticks, state=nmt.state_name(self.nmt.state),
                                enabled=bool(self.applied.enable), fault=self.fault)

    def _timed_heartbeats(self) -> None:
        """While SYNC comes, the heartbeats follow it (every so many SYNCs, as in lock-step);
        without SYNC for a heartbeat period they go out by the node's clock."""
        for m in self.db.heartbeats:
            every = self._hb_every(m)
            if every is not None and self._ticks_since_sync >= every and self._ticks_since_sync % every == 0:
                self._transmit(m.name, {s.name: float(self.nmt.state) for s in m.signals})

    # ------------------------------------------------------------ transmission
    def _transmit(self, name: str, values: Mapping[str, float], counter: int | None = None) -> None:
        if name in self.silent:
            return
        m = self._by_name[name]
        if name in self.frozen and name in self._frozen_data:
            data = self._frozen_data[name]
        else:
            vals = {k: v + self.offsets.get(f"{name}.{k}", 0.0) for k, v in values.items()}
            for k in vals:
                if (key := f"{name}.{k}") in self.stuck:
                    vals[k] = self._stuck_values.setdefault(key, vals[k])
            vals = self.devices.to_wire(m.frame_id, vals)
            data = self.db.encode(m, vals, counter, saturate=True)  # a sensor saturates
            self._frozen_data[name] = data
        msg = can.Message(arbitration_id=m.frame_id, data=data, is_extended_id=False, is_rx=False)
        try:
            self.bus.send(msg)
            if self.traffic is not None:
                msg.timestamp = time.time()
                self.traffic.on_message_received(msg)
        except can.CanError as err:
            log.warning("virtual boom node: send of %s failed: %s", name, err)

    def _send_raw(self, can_id: int, data: bytes) -> None:
        """Send one frame of the devices' own (an SDO answer) on the bus, and log it."""
        msg = can.Message(arbitration_id=can_id, data=data, is_extended_id=False, is_rx=False)
        try:
            self.bus.send(msg)
        except can.CanError as err:
            log.warning("virtual boom node: send of 0x%03X failed: %s", can_id, err)
            return
        if self.traffic is not None:
            msg.timestamp = time.time()
            self.traffic.on_message_received(msg)

    def _answer(self, s: SensorSample, counter: int) -> None:
        db = self.db
        values: dict[str, dict[str, float]] = {}
        for (msg, sig), x in zip(db.q_signals, s.q, strict=True):
            values.setdefault(msg, {})[sig] = float(x)
        for (msg, sig), x in zip(db.p1_signals + db.p2_signals, list(s.p1) + list(s.p2), strict=True):
            values.setdefault(msg, {})[sig] = float(x)
        spool_actual = {f"spool_{a}": float(x) for a, x in zip(self.plant.boom.actuator_names, self.applied.spool, strict=True)}
        # what the plant does not report goes out as "not available" (never a made-up constant)
        for msg, sig, key in db.extra_signals:
            x = s.extra.get(key, spool_actual.get(key))
            if x is not None:
                values.setdefault(msg, {})[sig] = float(x)
        for b in db.bindings:
            if b.role == "valve_enabled":
                values.setdefault(b.message, {})[b.signal] = 1.0 if self.applied.enable else 0.0
            elif b.role == "hammer_actual":
                values.setdefault(b.message, {})[b.signal] = 1.0 if self.applied.hammer_on else 0.0
            elif b.role == "valve_fault":
                values.setdefault(b.message, {})[b.signal] = 0.0 if self.fault is None else 1.0
            elif b.role == "error_code":
                values.setdefault(b.message, {})[b.signal] = float(self.error_code)
            elif b.role == "nmt_state":
                values.setdefault(b.message, {})[b.signal] = float(self.nmt.state)
        k = self.syncs - 1
        if self.nmt.operational:
            for m, every in db.periodic:
                due = self.devices.tpdo_every(m.frame_id, every)
                if due is not None and k % due == 0:  # None: a disabled PDO
                    self._transmit(m.name, values.get(m.name, {}), counter & 0x0F)
        for m in db.heartbeats:
            hb_every = self._hb_every(m)
            if hb_every is not None and k % hb_every == 0:
                self._transmit(m.name, values.get(m.name, {}))

    def _hb_every(self, m: Any) -> int | None:
        """SYNC periods between one heartbeat message's frames: the device's 1017h where it
        has an EDS (None: it sends none), else the DBC period."""
        sender = m.senders[0] if m.senders else ""
        if self.devices.has(sender):
            return self.devices.heartbeat_every(sender, self.db.period)
        return max(1, round((m.cycle_time or 100) / 1000.0 / self.db.period))

    def _status_node(self) -> str:
        """The DBC node that consumes the controller's heartbeat (the valve node)."""
        return self._status.senders[0] if self._status is not None and self._status.senders else ""

    # ------------------------------------------------------------ life cycle
    @property
    def closed(self) -> bool:
        """Whether the node has stopped."""
        return self._closed

    def kill(self) -> None:
        """Stop answering at once, as a node that lost power (the bus stays open)."""
        with self._lock:
            self._closed = True
        self._stop.set()

    def close(self) -> None:
        """Stop the node and release the bus. Safe to call twice."""
        with self._lock:
            already = self.notifier is None
            self._closed = True
        self._stop.set()
        if already:
            return
        if self._timer is not None:
            self._timer.join(1.0)
        self.notifier.stop()
        self.notifier = None  # type: ignore[assignment]
        if self._own_bus:
            self.bus.shutdown()
        if self.traffic is not None:
            self.traffic.stop()
        if self._close_plant:
            self.plant.close()

    def __enter__(self) -> VirtualBoomNode:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
